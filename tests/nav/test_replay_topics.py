"""Topic choice of ``ins replay`` and ``ins report``: a namespaced bag needs no options, two
namespaces ask which, the options pick any topic, a bag with its IMU on ``imu/data`` replays."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from ins_calib.simbag import SimRecording, encode_imu, encode_temperature, simulate, write_bag

from ins_bag.graph_topics import TopicChoiceError, find_topic, namespace_of
from ins_bag.qos import OfferedQos
from ins_bag.reader import BagReader
from ins_bag.writer import BagWriter
from ins_bringup import report
from ins_common.errors import InsError
from ins_nav_core import replay


@pytest.fixture(scope="module")
def sim() -> SimRecording:
    return simulate("static_level", 9.0, 100.0, seed=1)


def _replay(src: Path, out: Path, *extra: str) -> int:
    p = argparse.ArgumentParser()
    replay.add_arguments(p)
    return replay.run(p.parse_args([str(src), "-o", str(out), "--progress", "never",
                                    "--set", "init_duration_s=2.0", *extra]))


def _report(bag: Path, *extra: str) -> int:
    p = argparse.ArgumentParser()
    report.add_arguments(p)
    return report.run(p.parse_args([str(bag), "-o", str(bag.with_suffix(".png")), *extra]))


def test_find_topic_rules() -> None:
    types = {"/robot1/imu/data_raw": "sensor_msgs/msg/Imu",
             "/robot2/imu/data_raw": "sensor_msgs/msg/Imu",
             "/robot2/imu/temperature": "sensor_msgs/msg/Temperature",
             "/imu/temperature": "sensor_msgs/msg/Temperature"}
    with pytest.raises(TopicChoiceError, match=r"several imu/data_raw.*--imu-topic"):
        find_topic(types, "imu/data_raw", option="--imu-topic")
    assert find_topic(types, "imu/data_raw", wanted="robot2/imu/data_raw") == \
        "/robot2/imu/data_raw"
    assert find_topic(types, "imu/temperature", namespace="/robot2") == "/robot2/imu/temperature"
    assert find_topic(types, "imu/temperature", namespace="") == "/imu/temperature"
    assert find_topic(types, "gps/fix") is None
    with pytest.raises(TopicChoiceError, match="not sensor_msgs/msg/Imu"):
        find_topic(types, "imu/data_raw", wanted="/imu/temperature",
                   msgtype="sensor_msgs/msg/Imu")
    with pytest.raises(TopicChoiceError, match="no topic"):
        find_topic(types, "imu/data_raw", wanted="/nope")
    assert namespace_of("/robot1/imu/data_raw", "imu/data_raw") == "/robot1"
    assert namespace_of("/imu/data_raw", "imu/data_raw") == ""


def test_namespaced_bag_replays_and_reports_with_no_options(
        tmp_path: Path, sim: SimRecording, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_bag(tmp_path / "ns.mcap", sim, namespace="/robot1")
    out = tmp_path / "nav.mcap"
    assert _replay(bag, out) == 0
    with BagReader(out) as r:
        counts = r.message_counts()
    assert counts["/robot1/ins/odom"] > 500
    assert not any(t.startswith("/ins") for t in counts)
    line = capsys.readouterr().out
    assert "temperature samples" in line and " 0 temperature" not in line
    assert _report(out) == 0
    assert "Drift of nav.mcap" in capsys.readouterr().out


def test_two_namespaces_ask_which(tmp_path: Path, sim: SimRecording) -> None:
    a = write_bag(tmp_path / "a.mcap", sim, namespace="/robot1")
    both = tmp_path / "both.mcap"
    with BagReader(a) as r, BagWriter(both, fsync=False) as w:
        for ns in ("/robot1", "/robot2"):
            w.add_channel(f"{ns}/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos(depth=300)])
            w.add_channel(f"{ns}/imu/temperature", "sensor_msgs/msg/Temperature",
                          [OfferedQos(depth=300)])
        for m in r.messages(["/robot1/imu/data_raw", "/robot1/imu/temperature"]):
            w.write(m.topic, m.data, m.log_time_ns)
            w.write(m.topic.replace("robot1", "robot2"), m.data, m.log_time_ns)
    with pytest.raises(InsError, match=r"several imu/data_raw topics.*--imu-topic"):
        _replay(both, tmp_path / "x.mcap")
    out = tmp_path / "r2.mcap"
    assert _replay(both, out, "--imu-topic", "robot2/imu/data_raw") == 0
    with BagReader(out) as r:
        assert r.message_counts()["/robot2/ins/odom"] > 500


def test_imu_on_imu_data_and_named_topics(tmp_path: Path, sim: SimRecording,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """Someone else's bag: IMU on /imu/data, temperature on /board/temp."""
    bag = tmp_path / "foreign.mcap"
    with BagWriter(bag, fsync=False) as w:
        w.add_channel("/imu/data", "sensor_msgs/msg/Imu")
        w.add_channel("/board/temp", "sensor_msgs/msg/Temperature")
        imu = encode_imu(sim.t_ns, sim.accel_b_m_s2, sim.rate_b_rad_s)
        tmp = encode_temperature(sim.t_ns, sim.temp_c)
        for i, t in enumerate(sim.t_ns.tolist()):
            w.write("/imu/data", imu[i], t)
            w.write("/board/temp", tmp[i], t)
    out = tmp_path / "o.mcap"
    assert _replay(bag, out) == 0
    err = capsys.readouterr()
    assert "reading /imu/data" in err.err and " 0 temperature samples" in err.out
    assert _replay(bag, out, "--temperature-topic", "/board/temp", "--overwrite") == 0
    assert f"{len(sim.t_ns)} temperature samples" in capsys.readouterr().out
    with pytest.raises(InsError, match="is sensor_msgs/msg/Temperature, not"):
        _replay(bag, tmp_path / "y.mcap", "--imu-topic", "/board/temp")
    with BagReader(out) as r:
        assert np.isclose(r.message_counts()["/ins/odom"], len(sim.t_ns) - 200, atol=5)
    assert _report(out, "--odom-topic", "/ins/odom") == 0
    with pytest.raises(InsError, match="no topic"):
        _report(out, "--odom-topic", "/robot9/ins/odom")


def test_calibration_reads_named_topics(tmp_path: Path, sim: SimRecording) -> None:
    from ins_calib.recording import load_recording

    bag = tmp_path / "c.mcap"
    with BagWriter(bag, fsync=False) as w:
        w.add_channel("/robot7/imu/data_raw", "sensor_msgs/msg/Imu")
        w.add_channel("/board/temp", "sensor_msgs/msg/Temperature")
        imu = encode_imu(sim.t_ns, sim.accel_b_m_s2, sim.rate_b_rad_s)
        tmp = encode_temperature(sim.t_ns, sim.temp_c)
        for i, t in enumerate(sim.t_ns.tolist()):
            w.write("/robot7/imu/data_raw", imu[i], t)
            w.write("/board/temp", tmp[i], t)
    assert len(load_recording(bag).temp_c) == 0  # found the IMU; no imu/temperature beside it
    rec = load_recording(bag, None, "board/temp")
    assert rec.imu_topic == "/robot7/imu/data_raw" and len(rec.temp_c) == len(sim.t_ns)
    with pytest.raises(InsError, match="not sensor_msgs/msg/Temperature"):
        load_recording(bag, None, "/robot7/imu/data_raw")


def test_replay_writes_the_nodes_diagnostics(tmp_path: Path, sim: SimRecording,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    """``ins replay`` writes strapdown_node's /diagnostics status every diagnostics_period_s
    of the bag's time, stamped then, with the node's name, level and key values."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    bag = write_bag(tmp_path / "ns.mcap", sim, namespace="/robot1")
    out = tmp_path / "nav.mcap"
    assert _replay(bag, out, "--set", "diagnostics_period_s=0.5") == 0
    assert "/diagnostics statuses" in capsys.readouterr().out
    with BagReader(out) as r:
        assert r.topic_types()["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"
        msgs = [(m.log_time_ns, deserialize_message(m.data, DiagnosticArray))
                for m in r.messages(["/diagnostics"])]
    span_s = (int(sim.t_ns[-1]) - int(sim.t_ns[0])) * 1e-9
    assert abs(len(msgs) - (span_s / 0.5 + 1)) <= 2  # one per 0.5 s of the bag, and the last
    for lt, arr in msgs:
        assert arr.header.stamp.sec * 10**9 + arr.header.stamp.nanosec == lt
        (st,) = arr.status
        assert st.name == "robot1/strapdown_node: navigation"
    values = [{kv.key: kv.value for kv in arr.status[0].values} for _, arr in msgs]
    first, last = msgs[0][1].status[0], msgs[-1][1].status[0]
    assert first.level == b"\x01" and values[0]["phase"] == "initialising"  # 2 s window
    assert last.level == b"\x00" and values[-1]["phase"] == "navigating"
    assert int(values[-1]["samples"]) == len(sim.t_ns)
    assert [int(v["samples"]) for v in values] == sorted(int(v["samples"]) for v in values)
    assert values[-1]["temperature_stream"] == "True"
