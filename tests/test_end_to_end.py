"""Issue 2's end-to-end slice: daq_node (sim) and strapdown_node as separate processes from the
built workspace, observed from this test process."""

from __future__ import annotations

import itertools
import math
import time

import pytest

from harness import ProcessManager, RosHarness

pytestmark = pytest.mark.integration

RATE_HZ = 300.0


def test_daq_and_strapdown_processes(procs: ProcessManager, ros: RosHarness) -> None:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu, Temperature

    from ins_common.ros.qos import reliable

    node = ros.node("e2e_observer")
    imu_wall: list[float] = []
    imu_raw: list[bytes] = []
    temps: list[Temperature] = []
    odoms: list[Odometry] = []

    def on_imu(data: bytes) -> None:
        # Raw bytes: this process only counts and keeps them while it measures the rate, so
        # its own deserialisation load does not bias the measurement.
        imu_wall.append(time.monotonic())
        imu_raw.append(data)

    node.create_subscription(Imu, "imu/data_raw", on_imu, reliable(1000), raw=True)
    node.create_subscription(Temperature, "imu/temperature", temps.append, reliable(1000))

    daq = procs.start("ins_daq_driver", "daq_node", [
        "--ros-args", "-p", "backend:=sim", "-p", f"rate_hz:={RATE_HZ}",
        "-p", "sim_scenario:=static_level"])
    nav = procs.start("ins_nav_core", "strapdown_node", [
        "--ros-args", "-p", "init_duration_s:=3.0"])

    assert ros.spin_until(lambda: len(imu_raw) > 300, 30.0), daq.output()[-2000:]
    # Measure the rate over a 10 s wall-clock window once the stream runs.
    t_start = time.monotonic()
    n_start = len(imu_raw)
    ros.spin_until(lambda: time.monotonic() - t_start > 10.0, 15.0)
    window = [t for t in imu_wall[n_start:] if t - t_start <= 10.0]
    measured = len(window) / 10.0
    assert abs(measured - RATE_HZ) <= 0.01 * RATE_HZ, f"IMU rate {measured:.1f} Hz"
    imu_msgs = [deserialize_message(d, Imu) for d in imu_raw]
    node.create_subscription(Odometry, "ins/odom", odoms.append, reliable(1000))

    # Stamps on the sample clock: spacing exactly 1/rate (no publish-time jitter).
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in imu_msgs]
    spacing = [b - a for a, b in itertools.pairwise(stamps)]
    assert max(abs(s - 1.0 / RATE_HZ) for s in spacing) < 1e-6
    # Frames and covariance conventions of the contract.
    m = imu_msgs[-1]
    assert m.header.frame_id == "imu_link"
    assert m.orientation_covariance[0] == -1.0
    for cov in (m.angular_velocity_covariance, m.linear_acceleration_covariance):
        assert cov[0] > 0 and cov[4] > 0 and cov[8] > 0
        assert all(cov[i] == 0.0 for i in (1, 2, 3, 5, 6, 7))
    mean_az = sum(x.linear_acceleration.z for x in imu_msgs) / len(imu_msgs)
    assert mean_az == pytest.approx(9.81, abs=0.2)
    assert temps and temps[-1].header.frame_id == "imu_link"
    assert temps[-1].variance > 0.0 and math.isfinite(temps[-1].temperature)

    # Navigation flows after the 3 s initialisation, per the contract.
    assert ros.spin_until(lambda: len(odoms) > 100, 20.0), nav.output()[-2000:]
    o = odoms[-1]
    assert o.header.frame_id == "odom"
    assert o.child_frame_id == "base_link"
    assert any(v != 0.0 for v in o.pose.covariance)
    assert any(v != 0.0 for v in o.twist.covariance)
    p = o.pose.pose.position
    # At rest the solution stays bounded (paper Table 5: about 8 m after 30 s, regulated).
    assert math.hypot(p.x, p.y) < 50.0 and abs(p.z) < 50.0
    q = o.pose.pose.orientation
    assert math.isclose(q.w**2 + q.x**2 + q.y**2 + q.z**2, 1.0, rel_tol=1e-6)
    assert daq.running() and nav.running()
    assert procs.stop(daq) == 0 and procs.stop(nav) == 0
