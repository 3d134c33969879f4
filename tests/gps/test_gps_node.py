"""gps_node against the simulated receiver on a pty, read through pyserial: in-process (ros
fixture) and one multi-process run of the installed executable (procs fixture)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from harness import ProcessManager, RosHarness
from ins_common.errors import ConfigError
from ins_gps_bridge.sim_receiver import CircleTruth, SimReceiver, SimReceiverConfig
from ins_sim.geodesy import geodetic_to_enu

S = 1_000_000_000
TRUTH = CircleTruth(radius_m=30.0, speed_m_s=3.0)
BAUD = 57600


@pytest.fixture
def receiver(tmp_path: Path) -> Iterator[tuple[SimReceiver, str]]:
    # 5 Hz of u-blox M8 output needs more than 9600 baud (the writer keeps the baud's pace).
    rx = SimReceiver(TRUTH, SimReceiverConfig(rate_hz=5.0, style="ublox_m8", seed=7,
                                              no_fix_periods=((2.0, 3.0),), baud=BAUD))
    try:
        port = rx.open_pty(tmp_path / "ttyGPS")
        rx.start()
        yield rx, port
    finally:
        rx.close()


class Probe:
    """Subscribes to every output of the node."""

    def __init__(self, ros: RosHarness) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistWithCovarianceStamped
        from sensor_msgs.msg import NavSatFix, TimeReference

        from ins_common.ros.qos import reliable

        self.fix: list[Any] = []
        self.vel: list[Any] = []
        self.time: list[Any] = []
        self.diag: list[Any] = []
        n = ros.node("gps_probe")
        q = reliable(50)
        n.create_subscription(NavSatFix, "gps/fix", self.fix.append, q)
        n.create_subscription(TwistWithCovarianceStamped, "gps/vel", self.vel.append, q)
        n.create_subscription(TimeReference, "gps/time_reference", self.time.append, q)
        n.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, q)

    def last_diag(self) -> dict[str, str]:
        st = self.diag[-1].status[0]
        return {"_message": st.message, "_level": str(st.level[0] if isinstance(
            st.level, bytes) else st.level), **{kv.key: kv.value for kv in st.values}}


def make_node(ros: RosHarness, **params: Any) -> Any:
    from rclpy.parameter import Parameter

    from ins_gps_bridge.gps_node import GpsNode

    params.setdefault("baud", BAUD)
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(GpsNode(context=ros.context, parameter_overrides=overrides))


def _check_fix_against_truth(fix: Any, tr: Any, vel_msg: Any, cfg: SimReceiverConfig) -> None:
    t_utc_ns = tr.time_ref.sec * S + tr.time_ref.nanosec
    t = (t_utc_ns - int(cfg.start_utc.timestamp() * S)) / S  # simulated time, from the receiver
    assert abs(t * cfg.rate_hz - round(t * cfg.rate_hz)) < 1e-6
    assert not 2.0 <= t < 3.0
    assert fix.status.status == 0 and fix.status.service == 3  # GPS + GLONASS
    assert fix.position_covariance_type == 2  # GST: DIAGONAL_KNOWN
    enu = geodetic_to_enu(fix.latitude, fix.longitude, fix.altitude, cfg.origin_llh)
    pos, vel = TRUTH(t)
    assert np.hypot(enu[0] - pos[0], enu[1] - pos[1]) < 5 * cfg.horizontal_sigma_m
    assert abs(enu[2] - pos[2]) < 5 * cfg.vertical_sigma_m
    v = vel_msg.twist.twist.linear
    assert np.hypot(v.x - vel[0], v.y - vel[1]) < 0.4


def test_node_publishes_fixes_matching_truth(ros: RosHarness,
                                             receiver: tuple[SimReceiver, str]) -> None:
    rx, port = receiver
    probe = Probe(ros)
    make_node(ros, port=port, diagnostics_period_s=0.2, frame_id="gps_antenna")
    assert ros.spin_until(lambda: len(probe.time) >= 20, timeout_s=15.0)
    times = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in probe.time}
    vels = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in probe.vel}
    assert len({(m.header.stamp.sec, m.header.stamp.nanosec) for m in probe.fix}) == len(
        probe.fix)  # one fix per epoch
    checked = no_fix = 0
    fractions = set()
    for fix in probe.fix:
        key = (fix.header.stamp.sec, fix.header.stamp.nanosec)
        assert fix.header.frame_id == "gps_antenna"
        if fix.status.status == -1:
            assert math.isnan(fix.latitude) and math.isnan(fix.altitude)
            assert key not in vels
            # Issue 13: no time reference from an epoch whose time the receiver does not vouch
            # for (before, every epoch with a date gave one).
            assert key not in times
            no_fix += 1
            continue
        tr = times[key]  # one fix and one time reference per epoch, same stamp
        fractions.add(tr.time_ref.nanosec)
        _check_fix_against_truth(fix, tr, vels[key], rx.config)
        checked += 1
    assert checked >= 10 and no_fix >= 3
    assert fractions == {0, 200_000_000, 400_000_000, 600_000_000, 800_000_000}
    # Receive stamps are recent ROS time, not the receiver's year 2000.
    assert abs(probe.fix[-1].header.stamp.sec - time.time()) < 30
    d = probe.last_diag()
    assert d["connected"] == "True" and int(d["fixes"]) >= 10
    assert int(d["checksum_errors"]) == 0
    assert d["geoid_model"].startswith("EGM2008") and d["epoch_last_sentence"] == "GNZDA"
    assert d["fix_source"] == "nmea" and int(d["late_sentences"]) == 0


def test_node_survives_unplug_and_replug(ros: RosHarness,
                                         receiver: tuple[SimReceiver, str]) -> None:
    rx, port = receiver
    probe = Probe(ros)
    node = make_node(ros, port=port, reconnect_min_s=0.1, reconnect_max_s=0.4,
                     diagnostics_period_s=0.2)
    assert ros.spin_until(lambda: len(probe.fix) >= 3, timeout_s=10.0)
    rx.unplug()
    assert ros.spin_until(lambda: bool(probe.diag) and probe.last_diag()["connected"] == "False",
                          timeout_s=5.0)
    d = probe.last_diag()
    assert d["_level"] == "2" and "not open" in d["_message"]  # ERROR, with the reason
    ros.spin_for(0.6)
    n = len(probe.fix)
    ros.spin_for(0.6)
    assert len(probe.fix) <= n + 1  # nothing new while unplugged (one epoch may close late)
    # The node keeps spinning: its parameters answer.
    assert node.get_parameter("port").value == port
    rx.replug()
    n = len(probe.fix)
    assert ros.spin_until(lambda: len(probe.fix) >= n + 5, timeout_s=10.0)
    assert ros.spin_until(lambda: probe.last_diag()["connected"] == "True", timeout_s=3.0)
    d = probe.last_diag()
    assert d["connects"] == "2" and d["disconnects"] == "1"


def test_node_counts_bad_input_and_keeps_good_sentences(
        ros: RosHarness, receiver: tuple[SimReceiver, str]) -> None:
    rx, port = receiver
    probe = Probe(ros)
    make_node(ros, port=port, diagnostics_period_s=0.2)
    assert ros.spin_until(lambda: len(probe.fix) >= 2, timeout_s=10.0)
    rx.write_raw(b"\xb5\x62\x01\x07\x00\x01\x02\x03\x90\x91"  # UBX-ish binary
                 b"$GPGGA,123519.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*00\r\n"
                 b"$GPGGA,1235$GPXYZ,1,2,3*50\r\n" + b"$GPTXT," + b"A" * 200 + b"\r\n"
                 + "$GPGGA,\u00e9\r\n".encode())
    n = len(probe.fix)

    def counted() -> bool:
        if not probe.diag:
            return False
        d = probe.last_diag()
        return all(int(d[k]) >= 1 for k in ("checksum_errors", "unknown_types", "truncated",
                                            "overlong", "non_ascii", "garbage_bytes"))

    assert ros.spin_until(counted, timeout_s=5.0), probe.last_diag()
    assert ros.spin_until(lambda: len(probe.fix) >= n + 3, timeout_s=5.0)


@pytest.mark.parametrize(("style", "baud", "rate_hz", "epochs"), [
    ("ublox_m8", 115200, 2.0, 8), ("sirf", 4800, 1.0, 5)])
def test_node_one_fix_per_epoch_with_150_ms_stalls_inside_epochs(
        ros: RosHarness, tmp_path: Path, style: str, baud: int, rate_hz: float,
        epochs: int) -> None:
    """The receiver stops for 150 ms inside every epoch (after its third sentence), in real
    time over the pty at 115200 and 4800 baud: still one fix per epoch, with the sentences
    after the stall (GST; SiRF's RMC after GSV)."""
    rx = SimReceiver(TRUTH, SimReceiverConfig(rate_hz=rate_hz, style=style, baud=baud,
                                              stall_s=0.15, stall_every=1, stall_after=2))
    try:
        port = rx.open_pty(tmp_path / "ttyGPS")
        rx.start()
        probe = Probe(ros)
        make_node(ros, port=port, baud=baud, diagnostics_period_s=0.2)
        assert ros.spin_until(lambda: len(probe.time) >= epochs, timeout_s=15.0)
        utc = [(m.time_ref.sec, m.time_ref.nanosec) for m in probe.time]
        assert len(set(utc)) == len(utc)  # one fix per receiver epoch ...
        assert len(utc) <= len(probe.fix) <= len(utc) + 1  # (... the last may be in flight)
        cov_type = 1 if style == "sirf" else 2  # HDOP-based / GST after the stall
        assert all(m.position_covariance_type == cov_type for m in probe.fix)
        assert len(probe.vel) >= len(utc)  # the velocity (RMC) of every epoch
        assert all(m.status.status == 0 for m in probe.fix)
        assert int(probe.last_diag()["late_sentences"]) == 0
    finally:
        rx.close()


def test_ubx_configure_sends_cfg_valset_at_connect(ros: RosHarness) -> None:
    import os
    import select
    import tty

    from pyubx2 import SET, UBXReader

    master, slave = os.openpty()
    try:
        tty.setraw(slave)
        make_node(ros, port=os.ttyname(slave), ubx_configure=True, ubx_rate_hz=5.0)
        got = b""
        deadline = time.monotonic() + 5.0
        while len(got) < 8 and time.monotonic() < deadline:
            ros.spin_for(0.05)
            if select.select([master], [], [], 0.0)[0]:
                got += os.read(master, 4096)
        start = got.find(b"\xb5\x62")
        assert start >= 0, got
        n = got[start + 4] | (got[start + 5] << 8)
        msg = UBXReader.parse(got[start:start + 8 + n], msgmode=SET)
        assert msg.identity == "CFG-VALSET" and msg.CFG_RATE_MEAS == 200
    finally:
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize(("params", "fragment"), [
    ({"baud": 5000}, "'baud' = 5000 is not one of"),
    ({"baud": 1234}, "baud out of range"),
    ({"port": " "}, "'port' is empty"),
    ({"reconnect_min_s": 2.0, "reconnect_max_s": 1.0}, "reconnect_max_s"),
    ({"uere_m": -1.0}, "uere_m"),
    ({"geoid_model": "egm84"}, "'geoid_model' = 'egm84' is not one of"),
])
def test_bad_parameters_stop_the_node_with_one_line(ros: RosHarness, params: dict[str, Any],
                                                    fragment: str) -> None:
    with pytest.raises(ConfigError) as ei:
        make_node(ros, **params)
    assert fragment in str(ei.value) and "\n" not in str(ei.value)


@pytest.mark.parametrize("allow_invalid", [False, True])
def test_receiver_without_fix_for_a_long_time(ros: RosHarness, tmp_path: Path,
                                              allow_invalid: bool) -> None:
    """No fix at all (a cold start: placeholder latitude, battery clock in 1999): every epoch
    is published as NO_FIX with NaN (never 0, 0) and /diagnostics warns. The receiver's time
    is not valid, so gps/time_reference stays silent unless time_ref_allow_invalid is set
    (issue 13 changed this expectation: it used to be published)."""
    rx = SimReceiver(TRUTH, SimReceiverConfig(
        rate_hz=5.0, style="ublox6", baud=BAUD, no_fix_periods=((0.0, 1e9),),
        cold_start_placeholder=True, cold_start_date=datetime(1999, 8, 21, tzinfo=UTC)))
    try:
        port = rx.open_pty(tmp_path / "ttyGPS")
        rx.start()
        probe = Probe(ros)
        make_node(ros, port=port, diagnostics_period_s=0.2, time_ref_allow_invalid=allow_invalid)
        assert ros.spin_until(lambda: len(probe.fix) >= 5 and len(probe.diag) >= 2, 10.0)
        assert all(m.status.status == -1 and math.isnan(m.latitude)
                   and math.isnan(m.longitude) and math.isnan(m.altitude) for m in probe.fix)
        assert probe.vel == []
        d = probe.last_diag()
        assert d["_level"] == "1" and d["_message"].startswith("no fix for")
        assert d["fix_status"] == "NO_FIX" and int(d["no_fix_epochs"]) >= 3
        assert int(d["placeholder_positions"]) >= 3 and int(d["field_errors"]) == 0
        assert d["time_valid"] == "False"
        if allow_invalid:
            assert len(probe.time) >= 4
            assert datetime.fromtimestamp(probe.time[-1].time_ref.sec, UTC).year == 1999
        else:
            assert probe.time == [] and int(d["time_references_held"]) >= 4
    finally:
        rx.close()


@pytest.mark.integration
def test_gps_node_executable_reads_a_port_that_appears_later(
        procs: ProcessManager, ros: RosHarness, tmp_path: Path) -> None:
    """The installed executable starts without its port, keeps running, picks the receiver up
    when it appears, publishes fixes, and exits cleanly on SIGINT."""
    link = tmp_path / "ttyGPS"
    rx = SimReceiver(TRUTH, SimReceiverConfig(rate_hz=5.0, style="ublox_f9", baud=115200,
                                              start_utc=datetime(2026, 12, 12, 12, tzinfo=UTC)))
    try:
        proc = procs.start("ins_gps_bridge", "gps_node", [
            "--ros-args", "-p", f"port:={link}", "-p", "baud:=115200",
            "-p", "reconnect_min_s:=0.1", "-p", "reconnect_max_s:=0.5"])
        probe = Probe(ros)
        assert ros.spin_until(lambda: bool(probe.diag), timeout_s=15.0), proc.output()
        assert probe.last_diag()["connected"] == "False" and proc.running()
        rx.open_pty(link)
        rx.start()
        assert ros.spin_until(lambda: len(probe.fix) >= 5, timeout_s=10.0), proc.output()
        assert probe.fix[-1].status.service == 15
        assert probe.time[-1].time_ref.sec >= int(datetime(2026, 12, 12, 12, tzinfo=UTC)
                                                  .timestamp())
        assert procs.stop(proc) == 0
        out = proc.log_path.read_text(errors="replace")  # output() cannot flush a closed log
        assert "cannot open serial port" in out and "open at 115200 baud" in out
    finally:
        rx.close()
