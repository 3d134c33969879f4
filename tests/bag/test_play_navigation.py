"""Playback through the navigation: ``ins play --clock --loop`` into a ``strapdown_node`` running
with ``use_sim_time`` gives the solution of ``ins replay`` on the same bag, in every pass.

The bag holds ``imu/data_raw`` and ``imu/temperature`` of the simulated board (the DAQ driver's
board model and signal chain, ``gyrating`` scenario: 2.5 s at rest, then gyrating), converted to
SI exactly as ``daq_node`` does and written as sensor_msgs messages. The node and the replay
share one core and take the same IMU samples in the same order, so with the temperature
compensation off the solutions are the same to rounding; the second pass (stamps jump back 8 s)
must reset the node, initialise it again and give the same solution again.

The live test runs with the temperature compensation on (the default): the core applies each
temperature by its stamp and the node holds an IMU sample until the temperature of its stamp
has arrived (``temperature_sync_wait_s``), so the interleaving of the two topics does not
matter; after the loop the core restarts its temperature history with the navigation, so pass 2
repeats pass 1. The core alone, without ROS, is checked for the loop by the last test here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, Temperature

from harness import ProcessManager, RosHarness
from ins_bag.qos import OfferedQos
from ins_bag.reader import BagReader
from ins_bag.rosmsg import read_messages, write_message
from ins_bag.writer import BagWriter
from ins_common.config import config_path
from ins_daq_driver.board import load_board
from ins_daq_driver.sim_source import SimBoard
from ins_sim.trajectory import make_trajectory

RATE_HZ = 200.0
DURATION_S = 8.0
T0_NS = 1_700_000_000_000_000_000
INIT_S = 2.0
# Tolerances: the two paths run the same float64 code on the same samples with the same
# temperatures applied at the same stamps, and the messages carry float64: the same solution.
POS_TOL_M = 1e-9
VEL_TOL_M_S = 1e-9
QUAT_TOL = 1e-12


def _write_bag(path: Path) -> int:
    board = load_board(config_path("ins_daq_driver", "board_eth2000.yaml"))
    traj = make_trajectory("gyrating", duration_s=DURATION_S + 1.0, rest_s=2.5)
    sim = SimBoard(board, traj.sample, RATE_HZ, seed=7)
    n = int(DURATION_S * RATE_HZ)
    t_s, volts = sim.generate(n)
    accel, rate, temp = board.volts_to_imu(volts)
    qos = [OfferedQos(depth=300)]
    with BagWriter(path, "zstd") as w:
        for i in range(n):
            t_ns = T0_NS + round(float(t_s[i]) * 1e9)
            sec, nsec = divmod(t_ns, 1_000_000_000)
            m = Imu()
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
            m.header.frame_id = "imu_link"
            m.orientation.w = 1.0
            m.orientation_covariance[0] = -1.0
            m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (
                float(v) for v in accel[i])
            m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (
                float(v) for v in rate[i])
            tm = Temperature()
            tm.header = m.header
            tm.temperature = float(temp[i])
            log = t_ns + 200_000  # received 0.2 ms after the sample, as a recording has it
            write_message(w, "/imu/data_raw", m, log, qos=qos)
            write_message(w, "/imu/temperature", tm, log + 10_000, qos=qos)
    return n


def _state(m: Odometry) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    st = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
    p, q, v = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist.linear
    return (st, np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z]),
            np.array([v.x, v.y, v.z]))


def _quat_diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(min(np.linalg.norm(a - b), np.linalg.norm(a + b)))


def _compare(live: list[Odometry], ref: dict[int, Odometry], what: str) -> None:
    assert len(live) == len(ref), f"{what}: {len(live)} solutions, replay has {len(ref)}"
    worst = [0.0, 0.0, 0.0]
    for m in live:
        st, p, q, v = _state(m)
        assert st in ref, f"{what}: solution stamped {st} is not in the replay"
        _, p2, q2, v2 = _state(ref[st])
        worst = [max(worst[0], float(np.linalg.norm(p - p2))),
                 max(worst[1], float(np.linalg.norm(v - v2))),
                 max(worst[2], _quat_diff(q, q2))]
    print(f"{what}: max |dp| {worst[0]:.3g} m, |dv| {worst[1]:.3g} m/s, "
          f"|dq| {worst[2]:.3g} over {len(live)} solutions")
    assert worst[0] <= POS_TOL_M and worst[1] <= VEL_TOL_M_S and worst[2] <= QUAT_TOL, worst


@pytest.mark.integration
@pytest.mark.timeout(120)
def test_play_clock_loop_through_strapdown_node_matches_replay(
        procs: ProcessManager, ros: RosHarness, tmp_path: Path) -> None:
    bag = tmp_path / "in.mcap"
    n = _write_bag(bag)

    out = tmp_path / "replay.mcap"
    # ins/odom at every solution (default 100 Hz): live and replay compared sample by sample
    rep = procs.start("ins_bringup", "ins", ["replay", str(bag), "-o", str(out),
                                             "--set", f"init_duration_s={INIT_S}",
                                             "--set", "odom_rate_hz=0.0"],
                      name="replay")
    node_proc = procs.start("ins_nav_core", "strapdown_node", [
        "--ros-args", "-p", "use_sim_time:=true", "-p", f"init_duration_s:={INIT_S}",
        "-p", "odom_rate_hz:=0.0"],
        name="strapdown")
    probe = ros.node("bag_test_nav_sink")
    passes: list[list[Odometry]] = []  # the node's ins/odom, split where the stamps go back
    diags: list[int] = []
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)

    def on_odom(m: Odometry) -> None:  # cheap: the probe must keep up with 400 messages/s
        st = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        if not passes or st < passes[-1][-1].header.stamp.sec * 1_000_000_000 + \
                passes[-1][-1].header.stamp.nanosec:
            passes.append([])
        passes[-1].append(m)

    probe.create_subscription(Odometry, "/ins/odom", on_odom, qos)

    def on_diag(m: DiagnosticArray) -> None:
        if any("strapdown" in s.name for s in m.status):
            diags.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)

    probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos)
    assert ros.spin_until(lambda: not rep.running(), 60.0), rep.output()
    assert rep.popen.returncode == 0, rep.output()
    with BagReader(out) as r:
        ref = {_state(m)[0]: m for _, m, _ in read_messages(r, ["/ins/odom"])}
    assert len(ref) >= n - int(INIT_S * RATE_HZ) - 2, len(ref)  # navigating after INIT_S

    def subscribed() -> bool:
        subs = {i.node_name for i in probe.get_subscriptions_info_by_topic("/imu/data_raw")}
        clock = {i.node_name for i in probe.get_subscriptions_info_by_topic("/clock")}
        return "strapdown_node" in subs and "strapdown_node" in clock

    assert ros.spin_until(subscribed, 30.0), node_proc.output()[-2000:]
    player = procs.start("ins_bringup", "ins", ["play", str(bag), "--clock", "--loop",
                                                "--rate", "2.0", "--delay", "1.0",
                                                "--wait-for-subscribers", "20"],
                         name="player")

    def two_passes() -> bool:
        return len(passes) >= 3 or (len(passes) == 2 and len(passes[1]) >= len(ref))

    ok = ros.spin_until(two_passes, 60.0, step_s=0.01)
    procs.stop(player)
    ros.spin_for(0.5)
    log = node_proc.output()
    assert ok, f"{[len(p) for p in passes]} solutions per pass\n{log[-3000:]}"
    first, second = passes[0], passes[1]
    # the node initialised on the first INIT_S of pass 1 (it received the bag from its start)
    late = (_state(first[0])[0] - min(ref)) * RATE_HZ / 1e9
    assert late == 0, f"pass 1 starts {late:g} samples late ({len(first)} solutions)\n" + log
    assert node_proc.running(), log[-3000:]
    assert "time jumped backwards" in log, log[-3000:]  # the loop reset the node
    _compare(first, ref, "pass 1")
    _compare(second[:len(ref)], ref, "pass 2 (after the jump back)")
    # use_sim_time took effect: the node's diagnostics are stamped with the bag's /clock
    assert diags, "no diagnostics from strapdown_node"
    assert all(T0_NS <= d <= T0_NS + int((DURATION_S + 1) * 1e9) for d in diags), diags[:5]


def test_bag_round_trips_the_board_samples(tmp_path: Path) -> None:
    """The input bag holds what daq_node would publish (SI, imu_link, sample-clock stamps)."""
    bag = tmp_path / "in.mcap"
    n = _write_bag(bag)
    with BagReader(bag) as r:
        imus: list[Any] = [m for _, m, _ in read_messages(r, ["/imu/data_raw"])]
        assert r.message_counts() == {"/imu/data_raw": n, "/imu/temperature": n}
    st = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in imus]
    assert np.allclose(np.diff(st), 1e9 / RATE_HZ, atol=2)
    az = np.array([m.linear_acceleration.z for m in imus[: int(2 * RATE_HZ)]])
    assert abs(float(az.mean()) - 9.81) < 0.2  # level and at rest: about +g on z


def _core_solutions(msgs: list[tuple[str, Any, int]], core: Any) -> list[Any]:
    outs = []
    for topic, m, _ in msgs:
        st = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        if topic == "/imu/data_raw":
            a, w = m.linear_acceleration, m.angular_velocity
            o = core.add_imu(st, a.x, a.y, a.z, w.x, w.y, w.z)
            if o is not None:
                outs.append(o)
        else:
            core.add_temperature(st, float(m.temperature))
    return outs


def test_looped_pass_with_temperature_compensation_repeats_the_solution(tmp_path: Path) -> None:
    """The core fed the bag twice in log-time order (what ``ins play --loop`` delivers)."""
    from ins_nav_core.replay import load_params
    from ins_nav_core.strapdown_node import build_core

    bag = tmp_path / "in.mcap"
    _write_bag(bag)
    with BagReader(bag) as r:
        msgs = list(read_messages(r, ["/imu/data_raw", "/imu/temperature"]))
    core = build_core(load_params(None, [f"init_duration_s={INIT_S}"]))
    first = _core_solutions(msgs, core)
    second = _core_solutions(msgs, core)
    assert core.counters.resets_backwards == 1
    assert len(first) == len(second) > 0
    worst = max(float(np.linalg.norm(np.subtract(a.pos_n_m, b.pos_n_m)))
                for a, b in zip(first, second, strict=True))
    assert core.counters.temperature_rejected == 0
    assert worst <= POS_TOL_M, worst
