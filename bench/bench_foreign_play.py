"""``ins play`` of someone else's bag: an MCAP written grouped by topic (all IMU chunks, then all
temperature chunks, by the mcap library's writer), against the same messages in log-time order
(our writer) in the same run.

Run: ``source scripts/env.sh && python bench/run.py -k 'bag.play_grouped*'``. Lateness is the
player's own figure (publish time minus the message's deadline, p99 over the pass, its final
line); "received" counts what a reliable subscriber (depth 10000) in this process got.
"""

from __future__ import annotations

import os
import random
import re
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))

from benchcase import Figure, case
from harness import ProcessManager, RosHarness, repo_root

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "bag"))

import foreign
from foreign import IMU, TEMP

SECONDS = 20.0


def _messages() -> list[tuple[str, int, bytes]]:
    from ins_calib.simbag import simulate

    return foreign.stream(simulate("static_level", SECONDS, 300.0, seed=5))


def _write_grouped(path: Path, msgs: list[tuple[str, int, bytes]]) -> None:
    from mcap.writer import Writer

    from ins_bag.schema import message_definition

    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=65_536)
        w.start(profile="ros2", library="mcap python writer")
        chans = {}
        for topic, msgtype in ((IMU, "sensor_msgs/msg/Imu"), (TEMP, "sensor_msgs/msg/Temperature")):
            sid = w.register_schema(msgtype, "ros2msg", message_definition(msgtype).encode())
            chans[topic] = w.register_channel(topic, "cdr", sid)
        grouped = [m for m in msgs if m[0] == IMU] + [m for m in msgs if m[0] == TEMP]
        for seq, (topic, t, data) in enumerate(grouped):
            w.add_message(chans[topic], log_time=t, data=data, publish_time=t, sequence=seq)
        w.finish()


def _write_ordered(path: Path, msgs: list[tuple[str, int, bytes]]) -> None:
    from ins_bag.writer import BagWriter

    with BagWriter(path, "zstd", fsync=False) as w:
        w.add_channel(IMU, "sensor_msgs/msg/Imu")
        w.add_channel(TEMP, "sensor_msgs/msg/Temperature")
        for topic, t, data in msgs:
            w.write(topic, data, t)


def _play(bag: Path, tmp: Path, n: int) -> tuple[float, int]:
    """(publish lateness p99 in ms from the player's final line, messages received)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu, Temperature

    procs = ProcessManager(repo_root() / "ros2_ws" / "install", tmp / f"logs_{bag.stem}")
    ros = RosHarness()
    got = [0]
    try:
        node = ros.node("bench_foreign_sink")
        qos = QoSProfile(depth=10_000, reliability=ReliabilityPolicy.RELIABLE)

        def count(_m: object) -> None:
            got[0] += 1

        node.create_subscription(Imu, IMU, count, qos)
        node.create_subscription(Temperature, TEMP, count, qos)
        player = procs.start("ins_bringup", "ins", ["play", str(bag),
                                                    "--wait-for-subscribers", "10"])
        ros.spin_until(lambda: got[0] >= n, SECONDS + 30.0, step_s=0.0)
        ros.spin_until(lambda: not player.running(), 10.0)
        procs.stop(player)
        out = player.output()
    finally:
        procs.stop_all()
        ros.close()
    m = re.search(r"publish lateness p50 [0-9.]+ ms, publish lateness p99 ([0-9.]+) ms", out)
    if m is None:
        raise RuntimeError(f"no lateness in the player's output: {out[-500:]}")
    return float(m.group(1)), got[0]


@case("bag.play_grouped_by_topic")
def play_grouped_by_topic() -> Iterator[Figure]:
    """`ins play` of a topic-grouped MCAP (300 Hz IMU + 30 Hz temperature, 20 s)."""
    msgs = _messages()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        grouped, ordered = tmp / "grouped.mcap", tmp / "ordered.mcap"
        _write_grouped(grouped, msgs)
        _write_ordered(ordered, msgs)
        late_g, got_g = _play(grouped, tmp, len(msgs))
        late_o, got_o = _play(ordered, tmp, len(msgs))
    yield Figure("publish lateness p99, grouped by topic", late_g, "ms", baseline=late_o,
                 baseline_name="same messages in log-time order", goal="< 5")
    yield Figure("received by a reliable subscriber, grouped by topic", got_g, "messages",
                 baseline=len(msgs), baseline_name="messages in the bag", goal="all")
    yield Figure("received by a reliable subscriber, log-time ordered", got_o, "messages",
                 baseline=len(msgs), baseline_name="messages in the bag", goal="all")
