"""Per-topic output rates (issue 19): ``odom_rate_hz``, ``imu_data_rate_hz``, ``attitude_rate_hz``
thin each output to at most its rate on the stamp grid, whatever blocks the samples came in, and
``ins replay`` writes what the node would publish: the same solutions, only fewer of them."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from ins_calib.simbag import SimRecording, simulate, write_bag

from ins_bag.reader import BagReader
from ins_bag.writer import header_stamp_ns
from ins_nav_core import replay
from ins_nav_core.outputs import RateGate


def _picked(gate: RateGate, t_ns: np.ndarray, cuts: list[int]) -> np.ndarray:
    out = []
    for a, b in zip([0, *cuts], [*cuts, len(t_ns)], strict=True):
        out.append(t_ns[a:b][gate.select(t_ns[a:b])])
    return np.concatenate(out)


@pytest.mark.parametrize("rate_hz", [0.0, 7.0, 50.0, 299.0, 1000.0])
def test_the_gate_picks_the_same_samples_whatever_the_blocks(rate_hz: float) -> None:
    rng = np.random.default_rng(3)
    t_ns = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(3_000_000, 3_700_000, 3000))
    whole = _picked(RateGate(rate_hz), t_ns, [])
    cuts = sorted(rng.choice(np.arange(1, len(t_ns)), 40, replace=False).tolist())
    assert np.array_equal(_picked(RateGate(rate_hz), t_ns, cuts), whole)
    assert np.array_equal(_picked(RateGate(rate_hz), t_ns, list(range(1, len(t_ns)))), whole)
    span_s = (t_ns[-1] - t_ns[0]) / 1e9
    if rate_hz == 0.0 or rate_hz >= 1000.0:  # at or above the input rate: every sample
        assert len(whole) == len(t_ns)
        return
    period = round(1e9 / rate_hz)
    slots = whole // period
    assert len(np.unique(slots)) == len(whole)  # never two in one period
    assert len(whole) <= span_s * rate_hz + 2
    if rate_hz < 100.0:  # well below the input's ~300 Hz: one in every period, none skipped
        assert np.all(np.diff(slots) == 1)
        assert abs(len(whole) - span_s * rate_hz) <= 2


def test_a_stamp_that_jumps_back_is_sent() -> None:
    gate = RateGate(10.0)
    t = np.array([1_000_000_000, 1_050_000_000, 1_100_000_000], dtype=np.int64)
    assert gate.select(t).tolist() == [0, 2]
    assert gate.select(t).tolist() == [0, 2]  # a looped bag starts again


@pytest.fixture(scope="module")
def sim() -> SimRecording:
    return simulate("static_level", 8.0, 300.0, seed=2)


def _replay(src: Path, out: Path, *sets: str) -> None:
    p = argparse.ArgumentParser()
    replay.add_arguments(p)
    args = [str(src), "-o", str(out), "--progress", "never", "--set", "init_duration_s=2.0"]
    for s in sets:
        args += ["--set", s]
    assert replay.run(p.parse_args(args)) == 0


def _topics(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    with BagReader(bag) as r:
        for m in r.messages(["/ins/odom", "/imu/data", "/ins/attitude"]):
            stamp = header_stamp_ns(m.data)
            assert stamp is not None
            out.setdefault(m.topic, []).append((stamp, bytes(m.data)))
    return out


def test_replay_thins_each_topic_to_its_rate_and_keeps_the_solutions(
        tmp_path: Path, sim: SimRecording) -> None:
    bag = write_bag(tmp_path / "in.mcap", sim)
    _replay(bag, tmp_path / "full.mcap", "odom_rate_hz=0.0", "attitude_rate_hz=0.0")
    _replay(bag, tmp_path / "thin.mcap", "odom_rate_hz=100.0", "imu_data_rate_hz=30.0",
            "attitude_rate_hz=20.0")
    full, thin = _topics(tmp_path / "full.mcap"), _topics(tmp_path / "thin.mcap")
    n = len(full["/ins/odom"])
    assert n > 1500 and len(full["/ins/attitude"]) == n == len(full["/imu/data"])
    span_s = (full["/ins/odom"][-1][0] - full["/ins/odom"][0][0]) / 1e9
    for topic, rate in (("/ins/odom", 100.0), ("/imu/data", 30.0), ("/ins/attitude", 20.0)):
        got = thin[topic]
        assert abs(len(got) - span_s * rate) <= 2, (topic, len(got), span_s * rate)
        stamps = np.array([t for t, _ in got])
        assert np.all(np.diff(stamps) > 0.5e9 / rate), topic  # never two in one period
        same = dict(full[topic])
        assert all(same[t] == data for t, data in got), topic  # the very messages of full rate


def test_the_default_sends_odom_at_100_hz_attitude_at_50_hz_and_imu_data_at_every_sample(
        tmp_path: Path, sim: SimRecording) -> None:
    bag = write_bag(tmp_path / "in.mcap", sim)
    _replay(bag, tmp_path / "nav.mcap")
    got = _topics(tmp_path / "nav.mcap")
    n = len(got["/imu/data"])  # every solution, at 300 Hz
    assert n > 1500
    assert abs(len(got["/ins/odom"]) - n / 300.0 * 100.0) <= 2
    assert abs(len(got["/ins/attitude"]) - n / 300.0 * 50.0) <= 2


def test_diagnostics_count_the_messages_sent_of_each_topic(tmp_path: Path,
                                                           sim: SimRecording) -> None:
    """``outputs`` counts the solutions; ``odom_sent``, ``imu_data_sent`` and
    ``attitude_sent`` the messages each topic got (the node's status, written by replay)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    bag = write_bag(tmp_path / "in.mcap", sim)
    _replay(bag, tmp_path / "nav.mcap", "imu_data_rate_hz=30.0")
    got = _topics(tmp_path / "nav.mcap")
    with BagReader(tmp_path / "nav.mcap") as r:
        last = [m.data for m in r.messages(["/diagnostics"])][-1]
    values = {kv.key: kv.value for st in deserialize_message(last, DiagnosticArray).status
              for kv in st.values}
    assert int(values["odom_sent"]) == len(got["/ins/odom"]) > 500
    assert int(values["imu_data_sent"]) == len(got["/imu/data"])
    assert int(values["attitude_sent"]) == len(got["/ins/attitude"])
    # the solutions: more than ins/odom's 100 Hz, as many as the 300 Hz samples navigated
    assert int(values["outputs"]) > 2.5 * len(got["/ins/odom"])
