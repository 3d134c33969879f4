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
    imu_raw: list[bytes] = []
    temps: list[Temperature] = []
    odoms: list[Odometry] = []

    def on_imu(data: bytes) -> None:
        # Raw bytes: this process only keeps them while it observes, so its own
        # deserialisation load does not slow the observation down.
        imu_raw.append(data)

    node.create_subscription(Imu, "imu/data_raw", on_imu, reliable(1000), raw=True)
    node.create_subscription(Temperature, "imu/temperature", temps.append, reliable(1000))

    daq = procs.start("ins_daq_driver", "daq_node", [
        "--ros-args", "-p", "backend:=sim", "-p", f"rate_hz:={RATE_HZ}",
        "-p", "sim_scenario:=static_level"])
    nav = procs.start("ins_nav_core", "strapdown_node", [
        "--ros-args", "-p", "init_duration_s:=3.0"])

    assert ros.spin_until(lambda: len(imu_raw) > 300, 30.0), daq.output()[-2000:]
    # Observe 10 s of the stream (the navigation initialises meanwhile). The rate over wall-clock
    # time is a benchmark's figure (bench: daq_node_2khz_60s), not asserted here; that no sample
    # is lost or late on the sample clock is (the stamps below).
    t_start = time.monotonic()
    ros.spin_until(lambda: time.monotonic() - t_start > 10.0, 15.0)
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
    v = o.twist.twist.linear
    nav_s = (o.header.stamp.sec + 1e-9 * o.header.stamp.nanosec) - stamps[0] - 3.0
    assert nav_s >= 5.0, f"only {nav_s:.1f} s of navigation observed"
    # At rest with the shipped defaults the zero-velocity updates hold the velocity to about
    # zupt_sigma_m_s (0.02 m/s): 3 sigma for the speed, and at most that 1-sigma velocity for
    # the whole run for the position (0.02 m/s x 10 s = 0.2 m). Offline the same core keeps a
    # resting board within 1 m over 300 s (tests/nav/test_aiding.py); seen here: a few mm.
    # (Without aiding the paper's Table 5 gives about 8 m after 30 s, regulated.)
    assert math.sqrt(v.x**2 + v.y**2 + v.z**2) < 0.06, (v.x, v.y, v.z)
    assert math.sqrt(p.x**2 + p.y**2 + p.z**2) < 0.02 * max(nav_s, 10.0), (p.x, p.y, p.z)
    q = o.pose.pose.orientation
    assert math.isclose(q.w**2 + q.x**2 + q.y**2 + q.z**2, 1.0, rel_tol=1e-6)
    assert daq.running() and nav.running()
    assert procs.stop(daq) == 0 and procs.stop(nav) == 0
