"""Other people's bags (the corpus of ``foreign.py``, made with the mcap library's writer):
every tool works on each, or says in one line why not; no traceback anywhere."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import pytest
from foreign import IMU, TEMP, Foreign, make_corpus

from ins_bag import info, recover
from ins_bag.reader import BagReader
from ins_common.errors import InsError
from ins_nav_core import replay


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Foreign]:
    return make_corpus(tmp_path_factory.mktemp("foreign"))


def _run(module: Any, argv: list[str]) -> tuple[int, str]:
    """(exit code, error line) of an ``ins`` subcommand, as ``ins_bringup.cli`` runs it."""
    p = argparse.ArgumentParser()
    module.add_arguments(p)
    try:
        return module.run(p.parse_args(argv)), ""
    except InsError as exc:
        return exc.exit_code, str(exc)


NAMES = ["indexed_zstd", "unchunked", "no_index_no_summary", "lz4", "grouped_by_topic",
         "unknown_type", "ros1"]


@pytest.mark.parametrize("name", NAMES)
def test_reader_gives_every_message_in_log_time_order(corpus: dict[str, Foreign],
                                                      name: str) -> None:
    bag = corpus[name]
    with BagReader(bag.path) as r:
        times = [m.log_time_ns for m in r.messages()]
        assert sum(r.message_counts().values()) == bag.messages
        assert not r.problems
    assert times == bag.log_times  # all of them, sorted (ties keep file order)


def test_grouped_file_order_is_not_log_time_order(corpus: dict[str, Foreign]) -> None:
    """The corpus is what it claims: file order of the grouped bag is by topic."""
    with BagReader(corpus["grouped_by_topic"].path) as r:
        file_order = [m.topic for m in r.messages(log_time_order=False)]
        assert len(r.chunks) > 10
    first_temp = file_order.index(TEMP)
    assert set(file_order[:first_temp]) == {IMU} and set(file_order[first_temp:]) == {TEMP}


def test_grouped_merge_holds_only_overlapping_chunks(corpus: dict[str, Foreign]) -> None:
    """Bounded memory: a chunk is read when the merge reaches its start, so at any message
    only the chunks spanning its time (one per topic, two at a boundary) have been read and
    not finished — never the whole bag."""
    with BagReader(corpus["grouped_by_topic"].path) as r:
        by_start = sorted(r.chunks, key=lambda c: c.start_ns)
        peak = 0
        for m in r.messages():
            t = m.log_time_ns
            opened = by_start[:r.chunks_read]
            peak = max(peak, sum(1 for c in opened if c.end_ns >= t))
            assert all(c.start_ns <= t for c in opened[:-1])
        n_chunks = len(r.chunks)
        n_read = r.chunks_read
    assert n_read == n_chunks > 10
    assert peak <= 4


@pytest.mark.parametrize("name", NAMES)
def test_info_and_recover(corpus: dict[str, Foreign], name: str, tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    bag = corpus[name]
    assert _run(info, [str(bag.path)]) == (0, "")
    shown = capsys.readouterr().out
    assert ("not ROS 2 CDR" in shown) is (not bag.ros2)
    out = tmp_path / "fixed.mcap"
    code, err = _run(recover, [str(bag.path), "-o", str(out)])
    if bag.ros2:
        assert code == 0, err
        with BagReader(out) as r:
            assert r.message_count == bag.messages
            assert [m.log_time_ns for m in r.messages()] == bag.log_times
    else:  # never relabelled as cdr/ros2msg: refused, nothing written
        assert code != 0 and "not ROS 2 CDR" in err and "\n" not in err
        assert "ros1" in err and not out.exists()


@pytest.mark.parametrize("name", NAMES)
def test_replay_navigates_or_says_why(corpus: dict[str, Foreign], name: str,
                                      tmp_path: Path) -> None:
    bag = corpus[name]
    out = tmp_path / "nav.mcap"
    code, err = _run(replay, [str(bag.path), "-o", str(out), "--progress", "never",
                              "--set", "init_duration_s=2.0"])
    if not bag.ros2:
        assert code != 0 and "not a ROS 2 bag" in err and "\n" not in err
        return
    assert code == 0, err
    with BagReader(out) as r:
        counts = r.message_counts()
        # 4 s navigated: imu/data at every sample, ins/odom at its default 100 Hz
        assert counts["/imu/data"] > 1000 and 350 < counts["/ins/odom"] < 0.4 * counts["/imu/data"]


def _spin_while_playing(ros: Any, proc: Any, done: Any) -> None:
    """Take messages until ``done`` (also after the player ended: the subscriber's queue keeps
    what arrived), then let the player finish."""
    ros.spin_until(done, 40.0)
    deadline = time.monotonic() + 10.0
    while proc.running() and time.monotonic() < deadline:
        ros.spin_for(0.1)


@pytest.mark.integration
def test_play_grouped_unknown_and_ros1(corpus: dict[str, Foreign], procs: Any,
                                       ros: Any) -> None:
    """``ins play``: a topic-grouped bag arrives complete and in log-time order at a reliable
    subscriber; a topic of an uninstalled type is skipped with a warning and counted; a ROS 1
    bag is one error line."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu, Temperature

    got: list[tuple[str, int]] = []
    node = ros.node("foreign_sink")
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)

    def on(topic: str) -> Any:
        return lambda m: got.append((topic, m.header.stamp.sec * 10**9
                                     + m.header.stamp.nanosec))

    node.create_subscription(Imu, IMU, on(IMU), qos)
    node.create_subscription(Temperature, TEMP, on(TEMP), qos)
    for name in ("grouped_by_topic", "unknown_type"):
        got.clear()
        bag = corpus[name]
        p = procs.start("ins_bringup", "ins", ["play", str(bag.path), "--rate", "1.5",
                                               "--wait-for-subscribers", "10"])
        with BagReader(bag.path) as r:
            want = sum(1 for _ in r.messages([IMU, TEMP]))
        _spin_while_playing(ros, p, lambda n=want: len(got) >= n)
        assert procs.stop(p) == 0, p.output()
        assert len(got) == want, (name, len(got), want)
        imu_t = [t for tp, t in got if tp == IMU]
        assert imu_t == sorted(imu_t)
        # interleaved as recorded: a temperature arrives among the IMU samples of its time
        first_temp = next(i for i, (tp, _) in enumerate(got) if tp == TEMP)
        assert first_temp < 50
        assert "Traceback" not in p.output()
        if name == "unknown_type":
            assert "skipping /acme/widget: message type acme_msgs/msg/Widget is not installed" \
                in p.output()
            assert "skipped 1 topic(s)" in p.output()
    p = procs.start("ins_bringup", "ins", ["play", str(corpus["ros1"].path)])
    deadline = time.monotonic() + 20.0
    while p.running() and time.monotonic() < deadline:
        time.sleep(0.05)
    code = procs.stop(p)
    lines = [ln for ln in p.output().splitlines() if ln.strip()]
    assert code != 0 and "Traceback" not in p.output()
    assert any("nothing to play" in ln and "ros1" in ln for ln in lines), p.output()
