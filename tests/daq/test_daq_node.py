"""daq_node: contract messages in-process (frame, covariances, sample-clock stamps, latched
calibration that recovers the raw ticks), one-line errors for bad parameters, and — as a process
— the NI backend without a driver exits non-zero with one clear line and no traceback."""

from __future__ import annotations

import itertools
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
    assert ros.spin_until(lambda: len(imus) > 600 and cals and diags, 15.0)

    m = imus[-1]
    assert m.header.frame_id == "imu_link" and temps[-1].header.frame_id == "imu_link"
    assert m.orientation_covariance[0] == -1.0
    assert m.linear_acceleration_covariance[0] == pytest.approx(0.05**2)
    assert m.angular_velocity_covariance[8] == pytest.approx(0.005**2)
    assert temps[-1].variance == pytest.approx(0.1**2)
    stamps = [x.header.stamp.sec * 10**9 + x.header.stamp.nanosec for x in imus]
    assert all(b - a in (2_000_000,) for a, b in itertools.pairwise(stamps))
    t_stamps = [x.header.stamp.sec * 10**9 + x.header.stamp.nanosec for x in temps]
    assert t_stamps[: len(stamps)] == stamps[: len(t_stamps)]
    # tilted (bank 10°, pitch 5° by default): +y and +x components
    ay = np.mean([x.linear_acceleration.y for x in imus])
    assert ay > 1.0

    # The latched calibration turns the published SI back into exact ADC codes.
    import yaml

    board = parse_board(yaml.safe_load(cals[0].data))
    n = min(len(imus), len(temps))
    acc = np.array([[x.linear_acceleration.x, x.linear_acceleration.y,
                     x.linear_acceleration.z] for x in imus[:n]])
    rate = np.array([[x.angular_velocity.x, x.angular_velocity.y, x.angular_velocity.z]
                     for x in imus[:n]])
    tc = np.array([x.temperature for x in temps[:n]])
    ticks = si_to_ticks(board, acc, rate, tc)
    volts = board.imu_to_volts(acc, rate, tc)
    np.testing.assert_allclose(volts, board.ticks_to_volts(ticks), atol=1e-9)

    status = diags[-1].status[0]
    kv = {k.key: k.value for k in status.values}
    assert kv["backend"] == "sim" and float(kv["rate_hz_actual"]) == 500.0
    assert kv["overruns"] == "0" and kv["dropped_samples"] == "0"
    assert "saturated_wz" in kv
    assert node.source.stats().samples > 0


@pytest.mark.parametrize(("name", "value", "words"), [
    ("rate_hz", 5000.0, "rate_hz"),
    ("backend", "serial", "backend"),
    ("sim_scenario", "moon", "sim_scenario"),
    ("board_file", "/nonexistent/board.yaml", "board_file"),
    ("frame_id", "", "frame_id"),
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
