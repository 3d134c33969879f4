"""strapdown_node in process: the contract's outputs, the services in every state, replay ≡ live.

Each test starts the node in its own rclpy context (localhost discovery and a per-run domain are
set by tests/conftest.py) and shuts it down, even on failure (the rig's context manager)."""

from __future__ import annotations

import argparse
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from navdata import gps_measurements, perfect_imu, sim_board_imu
from rosnav import node_rig

from ins_bag.writer import header_stamp_ns
from ins_nav_core.outputs import RateGate
from ins_sim.trajectory import make_trajectory

pytest.importorskip("rclpy")

G = 9.80665


def _static(seconds: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = perfect_imu(make_trajectory("static_level"), seconds)
    rng = np.random.default_rng(seed)
    return (d.t_ns + 1_000_000_000_000, d.accel + rng.normal(0, 0.03, d.accel.shape),
            d.rate + rng.normal(0, 0.001, d.rate.shape))


class Diagnostics:
    """strapdown_node's ``/diagnostics`` status as the test peer receives it: its public
    counters (``samples`` taken, ``outputs`` published, ``phase``, …), each with the wall time
    it was published at (the header stamp: the node's clock, system time here). The tests wait
    on these instead of sleeping: once ``samples`` counts every sample sent, what the node
    published is final, and ``outputs`` says how much of it must arrive."""

    def __init__(self, rig: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from ins_common.ros.qos import reliable

        self.rig = rig
        self.seen: list[tuple[float, dict[str, str]]] = []
        rig.test.create_subscription(DiagnosticArray, "/diagnostics", self._on, reliable(100))

    def _on(self, msg: Any) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        for st in msg.status:
            if st.name.endswith(": navigation"):
                self.seen.append((stamp, {kv.key: kv.value for kv in st.values}))

    def wait(self, pred: Any, timeout_s: float = 20.0, after: float = 0.0) -> dict[str, str]:
        """The newest status published after ``after`` (time.time()) for which ``pred`` holds
        (AssertionError with the newest status when none came within ``timeout_s``)."""
        def hit() -> dict[str, str] | None:
            for stamp, values in reversed(list(self.seen)):
                if stamp > after and pred(values):
                    return values
            return None

        assert self.rig.wait_for(lambda: hit() is not None, timeout_s), \
            self.seen[-1] if self.seen else "no /diagnostics from strapdown_node"
        found = hit()
        assert found is not None
        return found

    def settled(self, n_samples: int, timeout_s: float = 20.0) -> int:
        """Wait until the node has taken ``n_samples`` samples in all and every ``ins/odom`` it
        sent has reached the peer; the number sent (``odom_sent``; ``outputs`` counts the
        solutions, more with ``odom_rate_hz``)."""
        sent = int(self.wait(lambda v: int(v["samples"]) >= n_samples, timeout_s)["odom_sent"])
        assert self.rig.wait_for(lambda: len(self.rig.odom) >= sent, timeout_s), \
            (len(self.rig.odom), sent)
        return sent


def test_node_publishes_the_contract_outputs() -> None:
    t, a, w = _static(7.0)
    n_init = int(5.0 * 300)
    with node_rig(init_duration_s=5.0, diagnostics_period_s=0.1) as rig:
        diag = Diagnostics(rig)
        rig.publish(t, a, w)
        expected = len(t) - n_init - 1
        # Every sample taken: the node's outputs are final (one solution per sample after the
        # window, imu/data with each) and all of them arrived (none lost, none more); ins/odom
        # at its default 100 Hz and ins/attitude at 50 Hz: the first solution of each 10 and
        # 20 ms of stamps
        sent = np.asarray(t[-expected:], dtype=np.int64)
        odom_stamps = sent[RateGate(100.0).select(sent)].tolist()
        att_stamps = sent[RateGate(50.0).select(sent)].tolist()
        assert abs(len(odom_stamps) - expected / 3) <= 2
        assert abs(len(att_stamps) - expected / 6) <= 2
        assert diag.settled(len(t)) == len(odom_stamps)
        assert int(diag.wait(lambda v: int(v["samples"]) >= len(t))["outputs"]) == expected
        assert rig.wait_for(lambda: len(rig.imu) >= expected
                            and len(rig.att) >= len(att_stamps), 15.0)
        assert len(rig.imu) == expected
        assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in rig.odom] == \
            odom_stamps
        assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in rig.att] == \
            att_stamps
        o = rig.odom[-1]
        assert o.header.frame_id == "odom" and o.child_frame_id == "base_link"
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in rig.imu]
        assert stamps == [int(x) for x in t[-expected:]]  # stamped with the input stamps
        assert any(v != 0 for v in o.pose.covariance) and any(v != 0 for v in o.twist.covariance)
        assert o.pose.covariance[0] > 0 and o.pose.covariance[21] > 0
        q = o.pose.pose.orientation
        assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, rel_tol=1e-9)
        assert abs(o.pose.pose.position.x) < 1.0 and abs(o.pose.pose.position.y) < 1.0
        im = rig.imu[-1]
        assert im.header.frame_id == "imu_link"
        assert im.orientation_covariance[0] > 0  # orientation is estimated here
        assert abs(im.linear_acceleration.z - G) < 0.2
        att = rig.att[-1]
        assert abs(att.vector.x) < 0.05 and abs(att.vector.y) < 0.05


def test_services_in_every_state() -> None:
    from std_srvs.srv import SetBool, Trigger

    t, a, w = _static(20.0, seed=1)
    # data_timeout_s leaves room for the publisher thread, which shares this process (and its
    # GIL) with the node under test.
    with node_rig(auto_initialize=False, init_duration_s=2.0, data_timeout_s=1.5,
                  diagnostics_period_s=0.1) as rig:
        diag = Diagnostics(rig)
        # No data at all: the initialisation answers "data stopped".
        r = rig.call(Trigger, "ins/initialize", Trigger.Request())
        assert not r.success and "data stopped" in r.message
        # With data flowing: success once the 2 s window is done; a second call meanwhile is
        # refused with "already running".
        pub = threading.Thread(target=rig.publish, args=(t[:1500], a[:1500], w[:1500]),
                               kwargs={"realtime": True})
        pub.start()
        try:
            sent = time.time()
            fut = rig.call_async(Trigger, "ins/initialize", Trigger.Request())
            diag.wait(lambda v: v["phase"] == "initialising", after=sent)
            r2 = rig.call(Trigger, "ins/initialize", Trigger.Request())
            assert not r2.success and "already running" in r2.message
            assert rig.wait_for(fut.done, 20.0)
            assert fut.result().success, fut.result()
            assert rig.wait_for(lambda: len(rig.odom) > 10, 5.0)
            for on in (False, True):
                r = rig.call(SetBool, "ins/set_righting", SetBool.Request(data=on))
                answered = time.time()
                assert r.success
                diag.wait(lambda v, on=on: v["righting"] == str(on), after=answered)
            r = rig.call(Trigger, "ins/reset", Trigger.Request())
            reset_at = time.time()
            assert r.success
            # The node's output count in a status published after the reset was served.
            n_reset = int(diag.wait(lambda v: True, after=reset_at)["odom_sent"])
        finally:
            pub.join()
        # Nothing more after the reset, for the samples still coming from the publisher and
        # for a further second of them sent now: the node's output count stays, and every
        # solution it published before the reset arrived.
        rig.publish(t[1500:1800], a[1500:1800], w[1500:1800])
        assert diag.settled(1800) == n_reset
        assert len(rig.odom) == n_reset > 10
        # A moving board: refused, and the answer says which sensor moved.
        mv = perfect_imu(make_trajectory("gyrating", rest_s=0.0), 4.0)
        mv_t = mv.t_ns + int(t[1799]) + 10**9
        pub = threading.Thread(target=rig.publish, args=(mv_t, mv.accel, mv.rate),
                               kwargs={"realtime": True})
        pub.start()
        try:
            diag.wait(lambda v: int(v["samples"]) > 1800)  # the moving samples arrive
            r = rig.call(Trigger, "ins/initialize", Trigger.Request())
            assert not r.success and "moved" in r.message, r.message
        finally:
            pub.join()


def test_bad_parameter_stops_the_node_with_one_line() -> None:
    from ins_common.errors import ConfigError

    with pytest.raises(ConfigError, match="mechanisation"), node_rig(mechanisation="matrix"):
        pass


def _write_bag(path: Path, t: np.ndarray, a: np.ndarray, w: np.ndarray, temp: np.ndarray,
               temp_every: int = 30, extra: list[tuple[int, str, str, bytes]] | None = None
               ) -> None:
    """IMU and temperature at their stamps; ``extra`` (log time, topic, type, CDR) in between,
    in log-time order."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, Temperature

    from ins_bag.writer import BagWriter
    from ins_common.ros.stamps import ns_to_stamp

    with BagWriter(path, compression="none", fsync=False) as bag:
        bag.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu")
        bag.add_channel("/imu/temperature", "sensor_msgs/msg/Temperature")
        more = sorted(extra or [], key=lambda e: e[0])
        for topic, msgtype in sorted({(e[1], e[2]) for e in more}):
            bag.add_channel(topic, msgtype)
        for i in range(len(t)):
            while more and more[0][0] < int(t[i]):
                lt, topic, _, data = more.pop(0)
                bag.write(topic, data, lt)
            if i % temp_every == 0:
                tm = Temperature()
                tm.header.stamp = ns_to_stamp(int(t[i]))
                tm.temperature = float(temp[i])
                bag.write("/imu/temperature", serialize_message(tm), int(t[i]))
            m = Imu()
            m.header.stamp = ns_to_stamp(int(t[i]))
            m.header.frame_id = "imu_link"
            m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (
                float(v) for v in a[i])
            m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (
                float(v) for v in w[i])
            bag.write("/imu/data_raw", serialize_message(m), int(t[i]))
        for lt, topic, _, data in more:
            bag.write(topic, data, lt)


def test_replay_gives_the_live_solution(tmp_path: Path) -> None:
    """The simulated board (quantised, temperature drift) through the live node and through
    ``ins replay``: the same odometry for every sample."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message

    from ins_bag.reader import BagReader
    from ins_nav_core import replay

    d = sim_board_imu("gyrating", 9.0, seed=2, rest_s=5.5)
    assert d.temp_c is not None
    t = d.t_ns + 10**12
    bag_in, bag_out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    _write_bag(bag_in, t, d.accel, d.rate, d.temp_c)
    ap = argparse.ArgumentParser()
    replay.add_arguments(ap)
    args = ap.parse_args([str(bag_in), "-o", str(bag_out), "--set", "mechanisation=quaternion",
                          "--progress", "never"])
    assert replay.run(args) == 0
    with BagReader(bag_out) as r:
        counts = r.message_counts()
        offline = [deserialize_message(m.data, Odometry) for m in r.messages(["/ins/odom"])]
        sent = np.array([header_stamp_ns(m.data) for m in r.messages(["/imu/data"])])
    # the default rates: imu/data at every solution, ins/odom at 100 Hz, ins/attitude at 50 Hz
    assert counts["/imu/data"] == len(sent) > 900
    assert counts["/ins/odom"] == len(RateGate(100.0).select(sent)) == len(offline)
    assert counts["/ins/attitude"] == len(RateGate(50.0).select(sent))
    with node_rig(mechanisation="quaternion", diagnostics_period_s=0.1) as rig:
        diag = Diagnostics(rig)
        # At the board's own rate, as daq_node publishes (a burst faster than the node can
        # integrate would overflow the KEEP_LAST queue, and the two topics would drift apart).
        rig.publish(t, d.accel, d.rate, d.temp_c, realtime=True)
        assert diag.settled(len(t)) == len(offline)
        live = list(rig.odom)
        assert diag.wait(lambda v: int(v["samples"]) >= len(t))["temperature_compensation"] \
            == "True"
    assert len(live) == len(offline) > 300
    lp = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                   for m in live])
    op = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                   for m in offline])
    assert [m.header.stamp.nanosec for m in live] == [m.header.stamp.nanosec for m in offline]
    # Temperature and IMU come on two topics: live, a temperature sample may be applied one IMU
    # sample earlier or later than in the bag's order; the compensation changes by µ-units then.
    assert np.abs(lp - op).max() < 1e-4
    assert np.ptp(op, axis=0).max() > 0.01  # the solution moved (gyrating board, drift)


def test_replay_rejects_bad_input(tmp_path: Path) -> None:
    from ins_common.errors import ConfigError, InsError
    from ins_nav_core import replay

    ap = argparse.ArgumentParser()
    replay.add_arguments(ap)
    with pytest.raises(ConfigError, match="unknown strapdown_node parameter 'nope'"):
        replay.run(ap.parse_args(["x.mcap", "-o", str(tmp_path / "o.mcap"), "--set", "nope=1"]))
    with pytest.raises(ConfigError, match="init_duration_s"):
        replay.run(ap.parse_args(["x.mcap", "-o", str(tmp_path / "o.mcap"),
                                  "--set", "init_duration_s=-3"]))
    with pytest.raises(InsError, match="not found"):
        replay.run(ap.parse_args([str(tmp_path / "missing.mcap"), "-o",
                                  str(tmp_path / "o.mcap")]))
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag at all")
    with pytest.raises(InsError):
        replay.run(ap.parse_args([str(junk), "-o", str(tmp_path / "o.mcap")]))
    assert junk.read_bytes() == b"not a bag at all"  # the input is untouched


def _gps_messages(fixes: list[Any], vels: list[Any], offset_ns: int
                  ) -> tuple[list[Any], list[Any]]:
    from geometry_msgs.msg import TwistWithCovarianceStamped
    from sensor_msgs.msg import NavSatFix

    from ins_common.ros.stamps import ns_to_stamp

    fm, vm = [], []
    for f, v in zip(fixes, vels, strict=True):
        m = NavSatFix()
        m.header.stamp = ns_to_stamp(f.t_ns + offset_ns)
        m.header.frame_id = "gps"
        m.status.status = f.status
        m.latitude, m.longitude, m.altitude = f.lat_deg, f.lon_deg, f.alt_m
        m.position_covariance = list(f.cov_enu_m2)
        m.position_covariance_type = f.cov_type
        fm.append(m)
        t = TwistWithCovarianceStamped()
        t.header = m.header
        t.twist.twist.linear.x, t.twist.twist.linear.y, t.twist.twist.linear.z = v.vel_enu_m_s
        c = [0.0] * 36
        c[0], c[7], c[14] = v.cov_m2_s2[0], v.cov_m2_s2[4], v.cov_m2_s2[8]
        t.twist.covariance = c
        vm.append(t)
    return fm, vm


def test_replay_fuses_the_gps_as_the_live_node_does(tmp_path: Path) -> None:
    """A drive with a 1 Hz GPS whose messages arrive 0.1 s after their stamps: the live node
    (roll-back and re-navigation on each late fix) and ins replay of the same messages give
    the same fused solution once each fix has arrived; both publish ins/fix and ins/datum."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import NavSatFix

    from ins_bag.reader import BagReader
    from ins_nav_core import replay

    d = sim_board_imu("drive", 24.0, seed=7, rest_s=6.0)
    assert d.temp_c is not None
    off = 10**12
    t = d.t_ns + off
    fixes, vels = gps_measurements(d.truth, d.t_ns, seed=7, start_s=6.5)  # type: ignore[arg-type]
    fm, vm = _gps_messages(fixes, vels, off)
    late = [int(np.searchsorted(t, f.t_ns + off + 100_000_000)) for f in fixes]
    bag_in, bag_out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    _write_bag(bag_in, t, d.accel, d.rate, d.temp_c,
               extra=[(t[min(k, len(t) - 1)] + 1, "/gps/fix", "sensor_msgs/msg/NavSatFix",
                       serialize_message(f)) for k, f in zip(late, fm, strict=True)]
               + [(t[min(k, len(t) - 1)] + 2, "/gps/vel",
                   "geometry_msgs/msg/TwistWithCovarianceStamped", serialize_message(v))
                  for k, v in zip(late, vm, strict=True)])
    ap = argparse.ArgumentParser()
    replay.add_arguments(ap)
    # Compensation off: live, a temperature may apply a sample earlier or later than in the
    # bag (two topics), and the filter's discrete decisions (gate, rest detector) can turn such
    # µ-differences into centimetres; with it on, the arrival independence is shown in the core
    # (test_aiding). Here the GPS messages are what arrives late.
    assert replay.run(ap.parse_args([str(bag_in), "-o", str(bag_out), "--progress",
                                     "never", "--set", "compensation=false"])) == 0
    with BagReader(bag_out) as r:
        offline = [deserialize_message(m.data, Odometry) for m in r.messages(["/ins/odom"])]
        off_fix = [deserialize_message(m.data, NavSatFix) for m in r.messages(["/ins/fix"])]
        off_datum = [deserialize_message(m.data, NavSatFix) for m in r.messages(["/ins/datum"])]
    assert len(off_fix) > 100 and len(off_datum) == 1
    with node_rig(compensation=False, diagnostics_period_s=0.1) as rig:
        diag = Diagnostics(rig)
        rig.publish(t, d.accel, d.rate, d.temp_c, realtime=True,
                    gps=[(k, f, v) for k, f, v in zip(late, fm, vm, strict=True)])
        assert diag.settled(len(t)) == len(offline)
        live = list(rig.odom)
        st = diag.wait(lambda v: int(v["samples"]) >= len(t))
        assert rig.wait_for(lambda: len(rig.datum) == 1 and len(rig.fused) > 100, 15.0)
        datum = rig.datum[0]
    # late fixes were rolled back
    assert int(st["gps_fixes_used"]) > 10 and int(st["gps_rollbacks"]) > 0, st
    assert datum.latitude == pytest.approx(off_datum[0].latitude, abs=1e-11)
    assert datum.longitude == pytest.approx(off_datum[0].longitude, abs=1e-11)
    assert len(live) == len(offline)
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in live]) - off
    phase = np.mod(stamps * 1e-9, 1.0)  # the fixes are stamped on whole seconds
    sel = (stamps * 1e-9 > 7.0) & (phase > 0.4) & (phase < 0.95)
    lp = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in live])[sel]
    op = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in offline])[sel]
    assert sel.sum() > 600  # ins/odom at its default 100 Hz
    assert np.abs(lp - op).max() < 1e-6
