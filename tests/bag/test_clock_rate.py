"""``ins play --clock --rate R``: /clock follows the bag time at R times the wall clock, also
between messages (the ticks the player sends in a long gap between two messages).

A sparse bag (one message per second of log time) played at ``--rate 2``: every gap lasts
0.5 s of wall time, so /clock is ticked inside each gap from the wall time elapsed × rate. An
unscaled tick (elapsed wall time alone) falls behind the messages' log times and makes /clock
go backwards at the next message — what the monotonicity and the in-gap bounds below catch
without depending on timing; the mean /clock rate over the wall time of its arrival is checked
too, with a tolerance wide enough for a loaded machine (2 ± 0.5)."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np
import pytest
from bagdata import imu
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from harness import ProcessManager, RosHarness

S = 1_000_000_000
N_MSG = 7  # log times t0 … t0 + 6 s


@pytest.mark.integration
@pytest.mark.timeout(90)
def test_clock_follows_the_bag_at_the_play_rate_between_messages(
        procs: ProcessManager, ros: RosHarness, tmp_path: Path) -> None:
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu

    from ins_bag.qos import OfferedQos
    from ins_bag.writer import BagWriter

    bag = tmp_path / "sparse.mcap"
    t0 = 1_700_000_000 * S
    rng = np.random.default_rng(7)
    with BagWriter(bag, "zstd") as w:
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos(depth=100)])
        for i in range(N_MSG):
            w.write("/imu/data_raw", serialize_message(imu(i, rng)), t0 + i * S)
    node = ros.node("clock_rate_sink")
    got: list[int] = []  # arrival (monotonic ns) of each message
    clocks: list[tuple[int, int]] = []  # (arrival monotonic ns, /clock ns)
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(Imu, "/imu/data_raw", lambda _m: got.append(time.monotonic_ns()),
                             qos)
    node.create_subscription(
        Clock, "/clock",
        lambda m: clocks.append((time.monotonic_ns(), m.clock.sec * S + m.clock.nanosec)), qos)
    player = procs.start("ins_bringup", "ins", [
        "play", str(bag), "--rate", "2.0", "--clock", "--clock-rate", "50",
        "--wait-for-subscribers", "20"], name="player")
    assert ros.spin_until(lambda: not player.running() and len(got) >= N_MSG, 60.0), \
        player.output()[-2000:]
    ros.spin_for(0.3)
    assert player.popen.returncode == 0, player.output()[-2000:]
    assert len(got) == N_MSG
    values = [c for _, c in clocks]
    assert values[0] == t0 and values[-1] <= t0 + (N_MSG - 1) * S
    # never backwards: the ticks between messages are scaled like the messages' schedule
    assert all(b >= a for a, b in itertools.pairwise(values))
    # ticks inside the gaps (not only at the messages), in most of the six gaps
    inside = {int((c - t0) // S) for c in values if (c - t0) % S != 0}
    assert len(inside) >= 4, sorted(inside)
    # mean /clock rate against the wall time of arrival: 2 (the --rate), not 1
    wall = np.array([a for a, _ in clocks], dtype=np.float64) * 1e-9
    bag_s = (np.array(values, dtype=np.float64) - t0) * 1e-9
    slope = float(np.polyfit(wall - wall[0], bag_s, 1)[0])
    assert 1.5 <= slope <= 2.5, f"/clock ran at {slope:.2f} x the wall clock"
