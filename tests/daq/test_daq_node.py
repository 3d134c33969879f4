"""daq_node: contract messages in-process (frame, covariances, sample-clock stamps, latched
calibration that recovers the raw ticks), ``sim/truth`` (at rest, moving, on the IMU sample
clock), ``sim_start_time_s`` (sample 0 at that time, not before; a late start is caught up, see
tests/reliability), one-line errors for bad parameters, and — as a process — the NI backend
without a driver exits non-zero with one clear line and no traceback."""

from __future__ import annotations

import itertools
import math
import threading
import time
from typing import Any

import numpy as np
import pytest

from harness import ProcessManager, RosHarness
from ins_common.errors import ConfigError, SourceUnavailableError


def _node(ros: RosHarness, **params: Any) -> Any:
    from rclpy.parameter import Parameter

    from ins_daq_driver.daq_node import DaqNode

    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return DaqNode(context=ros.context, parameter_overrides=overrides)


def test_node_publishes_the_contract(ros: RosHarness) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu, Temperature
    from std_msgs.msg import String

    from ins_common.ros.qos import reliable
    from ins_daq_driver.board import parse_board, si_to_ticks

    node = ros.add(_node(ros, rate_hz=500.0, sim_scenario="static_tilted", sim_seed=3))
    obs = ros.node("daq_observer")
    imus: list[Imu] = []
    temps: list[Temperature] = []
    cals: list[String] = []
    diags: list[DiagnosticArray] = []
    obs.create_subscription(Imu, "imu/data_raw", imus.append, reliable(2000))
    obs.create_subscription(Temperature, "imu/temperature", temps.append, reliable(2000))
    obs.create_subscription(DiagnosticArray, "/diagnostics", diags.append, reliable(10))
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    obs.create_subscription(String, "imu/board_calibration", cals.append, latched)
    assert ros.spin_until(lambda: len(imus) > 600 and len(temps) >= 4 and cals and diags, 15.0)

    m = imus[-1]
    assert m.header.frame_id == "imu_link" and temps[-1].header.frame_id == "imu_link"
    assert m.orientation_covariance[0] == -1.0
    assert m.linear_acceleration_covariance[0] == pytest.approx(0.05**2)
    assert m.angular_velocity_covariance[8] == pytest.approx(0.005**2)
    assert temps[-1].variance == pytest.approx(0.1**2)
    stamps = [x.header.stamp.sec * 10**9 + x.header.stamp.nanosec for x in imus]
    assert all(b - a in (2_000_000,) for a, b in itertools.pairwise(stamps))
    t_stamps = [x.header.stamp.sec * 10**9 + x.header.stamp.nanosec for x in temps]
    # temperature_rate_hz 5 at 500 Hz: the temperature of every 100th sample, at its stamp
    assert len(t_stamps) >= 3
    assert all(b - a == 200_000_000 for a, b in itertools.pairwise(t_stamps))
    at = {s: k for k, s in enumerate(stamps)}
    pairs = [(at[s], k) for k, s in enumerate(t_stamps) if s in at]
    assert len(pairs) >= len(t_stamps) - 1
    # tilted (bank 10°, pitch 5° by default): +y and +x components
    ay = np.mean([x.linear_acceleration.y for x in imus])
    assert ay > 1.0

    # The latched calibration turns the published SI back into exact ADC codes.
    import yaml

    board = parse_board(yaml.safe_load(cals[0].data))
    sel = [imus[i] for i, _ in pairs]
    acc = np.array([[x.linear_acceleration.x, x.linear_acceleration.y,
                     x.linear_acceleration.z] for x in sel])
    rate = np.array([[x.angular_velocity.x, x.angular_velocity.y, x.angular_velocity.z]
                     for x in sel])
    tc = np.array([temps[k].temperature for _, k in pairs])
    ticks = si_to_ticks(board, acc, rate, tc)
    volts = board.imu_to_volts(acc, rate, tc)
    np.testing.assert_allclose(volts, board.ticks_to_volts(ticks), atol=1e-9)

    status = diags[-1].status[0]
    kv = {k.key: k.value for k in status.values}
    assert kv["backend"] == "sim" and float(kv["rate_hz_actual"]) == 500.0
    assert kv["overruns"] == "0" and kv["dropped_samples"] == "0"
    assert "saturated_wz" in kv
    assert kv["batch_samples"] == "1" and float(kv["temperature_rate_hz"]) == 5.0
    assert int(kv["temperatures_published"]) >= len(temps)
    assert node.source.stats().samples > 0


def test_full_rate_temperature_and_fixed_batches(ros: RosHarness) -> None:
    """temperature_rate_hz >= rate_hz: a temperature with every sample (the former behaviour);
    latency_budget_s 0.02 at 300 Hz: batches of 6 (the former fixed 20 ms)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Imu, Temperature

    from ins_common.ros.qos import reliable

    obs = ros.node("full_rate_observer")
    imus: list[Imu] = []
    temps: list[Temperature] = []
    diags: list[DiagnosticArray] = []
    obs.create_subscription(Imu, "imu/data_raw", imus.append, reliable(2000))
    obs.create_subscription(Temperature, "imu/temperature", temps.append, reliable(2000))
    obs.create_subscription(DiagnosticArray, "/diagnostics", diags.append, reliable(10))
    ros.add(_node(ros, rate_hz=300.0, temperature_rate_hz=300.0, latency_budget_s=0.02))
    assert ros.spin_until(lambda: len(imus) > 400 and len(temps) > 400 and diags, 15.0)
    n = min(len(imus), len(temps)) - 10
    assert [_ns(m) for m in temps[:n]] == [_ns(m) for m in imus[:n]]
    kv = {k.key: k.value for k in diags[-1].status[0].values}
    assert kv["batch_samples"] == "6" and float(kv["publish_period_ms"]) == pytest.approx(20.0)


def test_a_source_failure_in_the_publisher_thread_stops_the_node(
        ros: RosHarness, monkeypatch: pytest.MonkeyPatch) -> None:
    """A read error in the publisher thread reaches the executor (and so run_node's one-line
    exit) as the same SourceUnavailableError."""
    from ins_daq_driver import daq_node

    orig = daq_node.make_source
    reads = [0]

    def failing(values: dict[str, Any], board: Any) -> Any:
        src = orig(values, board)
        real = src.read

        def read() -> Any:
            reads[0] += 1
            if reads[0] > 20:
                raise SourceUnavailableError("the card went away")
            return real()

        src.read = read  # type: ignore[method-assign]
        return src

    monkeypatch.setattr(daq_node, "make_source", failing)
    ros.add(_node(ros, rate_hz=300.0))
    with pytest.raises(SourceUnavailableError, match="went away"):
        ros.spin_until(lambda: False, 10.0)
    # the node's pacing thread has ended (seen from outside: the process's threads)
    assert not any(t.name == "daq_pacer" and t.is_alive() for t in threading.enumerate())


def _ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


def test_sim_truth_at_rest_level_on_the_imu_sample_clock(ros: RosHarness) -> None:
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    from ins_common.ros.qos import reliable

    obs = ros.node("truth_observer")
    imus: list[Imu] = []
    truth: list[Odometry] = []
    obs.create_subscription(Imu, "imu/data_raw", imus.append, reliable(2000))
    obs.create_subscription(Odometry, "sim/truth", truth.append, reliable(100))
    ros.add(_node(ros, rate_hz=300.0, sim_scenario="static_level"))  # truth at the default 50 Hz
    assert ros.spin_until(lambda: len(truth) > 30 and len(imus) > 300, 15.0)

    h = math.sqrt(0.5)
    for m in truth:
        assert m.header.frame_id == "odom" and m.child_frame_id == "base_link"
        p, o = m.pose.pose.position, m.pose.pose.orientation
        assert (p.x, p.y, p.z) == (0.0, 0.0, 0.0)
        # identity attitude with the forward axis north: +90° yaw, geometry_msgs (x, y, z, w)
        assert (o.x, o.y, o.z, o.w) == pytest.approx((0.0, 0.0, h, h), abs=1e-15)
        tw = m.twist.twist
        assert [tw.linear.x, tw.linear.y, tw.linear.z] == [0.0, 0.0, 0.0]
        assert [tw.angular.x, tw.angular.y, tw.angular.z] == [0.0, 0.0, 0.0]
    t_stamps = [_ns(m) for m in truth]
    i_stamps = {_ns(m) for m in imus}
    # 50 Hz at 300 Hz: every 6th IMU sample, exactly 20 ms apart on the sample clock
    assert all(b - a == 20_000_000 for a, b in itertools.pairwise(t_stamps))
    lo, hi = min(i_stamps), max(i_stamps)
    inside = [t for t in t_stamps if lo <= t <= hi]
    assert len(inside) > 20 and all(t in i_stamps for t in inside)


def test_sim_truth_of_a_moving_scenario_is_the_trajectory(ros: RosHarness,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """The drive, on a source clock running 10x faster than real time (so the car moves within
    a few seconds); truth at stamp s is make_trajectory('drive').sample(s - t0)."""
    from nav_msgs.msg import Odometry

    from ins_common.ros.qos import reliable
    from ins_daq_driver import daq_node
    from ins_daq_driver.sim_source import SimSource
    from ins_sim.trajectory import make_trajectory

    real0 = time.monotonic_ns()
    orig = daq_node.make_source

    def fast_source(values: dict[str, Any], board: Any) -> Any:
        src = orig(values, board)
        assert isinstance(src, SimSource)
        return SimSource(src.sim, monotonic_ns=lambda: real0 + 10 * (time.monotonic_ns() - real0))

    monkeypatch.setattr(daq_node, "make_source", fast_source)
    truth: list[Odometry] = []
    obs = ros.node("truth_observer")
    obs.create_subscription(Odometry, "sim/truth", truth.append, reliable(1000))
    start_s = time.time() + 1.0  # 1 s of ROS time = 0.1 s on the fast source clock
    t0_ns = round(start_s * 1e9)
    ros.add(_node(ros, rate_hz=200.0, sim_scenario="drive", sim_truth_rate_hz=25.0,
                  sim_start_time_s=start_s))
    assert ros.spin_until(lambda: bool(truth) and _ns(truth[-1]) - t0_ns > 22 * 10**9, 20.0)

    stamps = np.array([_ns(m) for m in truth], dtype=np.int64)
    assert np.all(stamps >= t0_ns)
    n = (stamps - t0_ns) * 200 / 1e9  # sample numbers: every 8th sample (200 Hz / 25 Hz)
    np.testing.assert_allclose(n, np.rint(n), atol=1e-6)
    assert np.all(np.rint(n).astype(np.int64) % 8 == 0)
    ref = make_trajectory("drive").sample((stamps - t0_ns) / 1e9)
    pos = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                    for m in truth])
    quat = np.array([[m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                      m.pose.pose.orientation.z, m.pose.pose.orientation.w] for m in truth])
    lin = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z]
                    for m in truth])
    ang = np.array([[m.twist.twist.angular.x, m.twist.twist.angular.y, m.twist.twist.angular.z]
                    for m in truth])
    # stamps are whole ns, simulated times n / rate: the difference is < 1 ns of motion
    np.testing.assert_allclose(pos, ref.pos_n_m, atol=1e-6)
    np.testing.assert_allclose(quat, ref.quat_nb[:, [1, 2, 3, 0]], atol=1e-9)
    np.testing.assert_allclose(ang, ref.rate_b_rad_s, atol=1e-9)
    # twist in base_link: a car drives forward (body +x), no sideways or vertical speed
    speed = np.linalg.norm(ref.vel_n_m_s, axis=1)
    np.testing.assert_allclose(lin[:, 0], speed, atol=1e-6)
    np.testing.assert_allclose(lin[:, 1:], 0.0, atol=1e-6)
    assert speed.max() > 10.0 and np.ptp(pos[:, 1]) > 50.0  # it did drive


def test_sim_start_time_in_the_future_starts_sample_0_then(ros: RosHarness) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Imu

    from ins_common.ros.qos import reliable

    obs = ros.node("start_observer")
    got: list[tuple[int, int]] = []  # (stamp, arrival) in ns
    obs.create_subscription(Imu, "imu/data_raw", lambda m: got.append((_ns(m), time.time_ns())),
                            reliable(1000))
    waiting: list[bool] = []  # per diagnostics message before the first sample: waiting?
    obs.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: None if got else waiting.append(
            m.status[0].message == "waiting for sim_start_time_s"), reliable(10))
    start_s = time.time() + 1.5
    t0_ns = round(start_s * 1e9)
    ros.add(_node(ros, rate_hz=300.0, sim_start_time_s=start_s, diagnostics_period_s=0.2))
    assert ros.spin_until(lambda: len(got) > 300, 15.0)
    assert waiting and all(waiting)
    stamps = [s for s, _ in got]
    assert stamps[0] == t0_ns  # sample 0 is stamped sim_start_time_s
    assert stamps == [t0_ns + round(k * 1e9 / 300.0) for k in range(len(stamps))]
    # published once due, never ahead of its stamp (ROS time = system time here)
    assert all(arrival >= stamp - 1_000_000 for stamp, arrival in got)


def test_wait_for_subscribers_holds_sample_0_for_a_late_subscriber(ros: RosHarness) -> None:
    """``wait_for_subscribers: 1``: a subscriber that matches 1.5 s after sample 0 was due still
    gets sample 0 and every sample after it (without the wait, what was published before the
    match is gone: volatile QoS), and the diagnostics say what the node is waiting for."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Imu

    from ins_common.ros.qos import reliable

    obs = ros.node("late_observer")
    says: list[str] = []
    obs.create_subscription(DiagnosticArray, "/diagnostics",
                            lambda m: says.append(m.status[0].message), reliable(10))
    start_s = time.time() + 0.3
    t0_ns = round(start_s * 1e9)
    ros.add(_node(ros, rate_hz=300.0, sim_start_time_s=start_s, wait_for_subscribers=1,
                  diagnostics_period_s=0.2))
    ros.spin_for(1.8)
    assert "waiting for 1 subscriber(s) of imu/data_raw" in says
    got: list[int] = []
    obs.create_subscription(Imu, "imu/data_raw", lambda m: got.append(_ns(m)), reliable(5000))
    assert ros.spin_until(lambda: len(got) > 900, 20.0), len(got)
    assert got[0] == t0_ns
    assert got == [t0_ns + round(k * 1e9 / 300.0) for k in range(len(got))]


@pytest.mark.parametrize(("name", "value", "words"), [
    ("rate_hz", 5000.0, "rate_hz"),
    ("backend", "serial", "backend"),
    ("sim_scenario", "moon", "sim_scenario"),
    ("board_file", "/nonexistent/board.yaml", "board_file"),
    ("frame_id", "", "frame_id"),
    ("sim_truth_rate_hz", -1.0, "sim_truth_rate_hz"),
])
def test_bad_parameters_are_one_line_config_errors(ros: RosHarness, name: str, value: Any,
                                                   words: str) -> None:
    with pytest.raises(ConfigError) as info:
        _node(ros, **{name: value})
    assert words in str(info.value) and "\n" not in str(info.value)


def test_nidaqmx_backend_without_driver_in_process(ros: RosHarness) -> None:
    with pytest.raises(SourceUnavailableError) as info:
        _node(ros, backend="nidaqmx")
    assert "NI-DAQmx driver not found" in str(info.value)


@pytest.mark.integration
def test_nidaqmx_backend_without_driver_exits_with_one_line(procs: ProcessManager) -> None:
    proc = procs.start("ins_daq_driver", "daq_node", ["--ros-args", "-p", "backend:=nidaqmx"])
    rc = proc.popen.wait(timeout=30)
    out = proc.output()
    assert rc != 0
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert lines == ["daq_node: error: NI-DAQmx driver not found: install NI-DAQmx "
                     "(or use backend:=sim)"], out
    assert "Traceback" not in out


@pytest.mark.integration
def test_integer_rate_is_a_one_line_error(procs: ProcessManager) -> None:
    proc = procs.start("ins_daq_driver", "daq_node", ["--ros-args", "-p", "rate_hz:=300"])
    rc = proc.popen.wait(timeout=30)
    out = proc.output()
    assert rc == 2 and "Traceback" not in out and "rate_hz" in out
