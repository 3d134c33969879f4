"""The recorder against a graph that starts after it (multi-process, bounded in time).

- Pre-declared topics (``--type``): the subscription exists before any publisher, so a publisher
  started later has its very first message recorded.
- Self-description: the parameters of the running nodes (asked through ``rcl_interfaces``
  services) and the latched board calibration of ``daq_node`` end up as MCAP metadata, with the
  calibration topic recorded through a transient-local subscription.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from harness import ProcessManager, RosHarness, repo_root
from ins_bag.reader import BagReader

T0_NS = 1_700_000_000_000_000_000
DT_NS = 3_333_333  # 300 Hz


def _imu(seq: int) -> Imu:
    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(T0_NS + seq * DT_NS, 1_000_000_000)
    m.header.frame_id = "imu_link"
    m.linear_acceleration.z = 9.81
    m.orientation_covariance[0] = -1.0
    return m


def _seq(m: Imu) -> int:
    t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
    return (t - T0_NS) // DT_NS


def _subscribed_by(ros: RosHarness, probe: Any, topic: str, node: str) -> bool:
    ros.executor.spin_once(timeout_sec=0.05)
    return any(i.node_name == node for i in probe.get_subscriptions_info_by_topic(topic))


@pytest.mark.integration
@pytest.mark.timeout(60)
def test_predeclared_topic_records_the_first_message_of_a_later_publisher(
        procs: ProcessManager, ros: RosHarness, tmp_path: Path) -> None:
    out = tmp_path / "first.mcap"
    rec = procs.start("ins_bringup", "ins", [
        "record", "-o", str(out), "/imu/data_raw", "--no-node-parameters",
        "--type", "/imu/data_raw=sensor_msgs/msg/Imu"], name="recorder")
    probe = ros.node("bag_test_probe")
    # The recorder subscribes at start, while no publisher exists anywhere in the graph (a
    # recorder that only discovers topics never does: this step would time out).
    assert ros.spin_until(lambda: _subscribed_by(ros, probe, "/imu/data_raw", "ins_recorder"),
                          20.0), rec.output()[-2000:]
    assert probe.get_publishers_info_by_topic("/imu/data_raw") == []

    # A publisher "process" starting now: its own context (DDS participant), publishing 300 Hz
    # in 20 ms batches like daq_node. It waits only for the DDS match with the subscription
    # that is already there (a volatile writer delivers to matched readers only), never for
    # the recorder to discover it.
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node("late_source", context=ctx)
    ex.add_node(node)
    try:
        from ins_common.ros.qos import reliable

        pub = node.create_publisher(Imu, "/imu/data_raw", reliable(300))
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.001)
        assert pub.get_subscription_count() > 0
        n = 600
        t0 = time.monotonic()
        for k in range(0, n, 6):
            while time.monotonic() < t0 + k / 300:
                ex.spin_once(timeout_sec=0.002)
            for seq in range(k, k + 6):
                pub.publish(_imu(seq))
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
        ctx.try_shutdown()
    assert procs.stop(rec) == 0, rec.output()[-2000:]
    with BagReader(out) as r:
        seqs = [_seq(deserialize_message(m.data, Imu)) for m in r.messages(["/imu/data_raw"])]
        qos = r.qos("/imu/data_raw")
    assert seqs[:3] == [0, 1, 2], "the first messages of the late publisher were lost"
    assert seqs == list(range(n))
    # the channel carries the QoS the (late) publisher offered, learnt at its first message
    assert len(qos) == 1 and qos[0].reliability == "reliable"


def _metadata(path: Path) -> dict[str, list[dict[str, str]]]:
    with BagReader(path) as r:
        return r.metadata


@pytest.mark.integration
@pytest.mark.timeout(90)
def test_node_parameters_and_latched_board_calibration_as_metadata(
        procs: ProcessManager, ros: RosHarness, tmp_path: Path) -> None:
    # Two recorders: the bring-up's pre-declared flags, and plain discovery (--all).
    pre = tmp_path / "pre.mcap"
    disc = tmp_path / "disc.mcap"
    rec_pre = procs.start("ins_bringup", "ins", [
        "record", "-o", str(pre), "/imu/data_raw", "/imu/board_calibration",
        "--type", "/imu/data_raw=sensor_msgs/msg/Imu",
        "--type", "/imu/board_calibration=std_msgs/msg/String",
        "--latched", "/imu/board_calibration"], name="recorder_pre")
    rec_disc = procs.start("ins_bringup", "ins", ["record", "-o", str(disc), "--all"],
                           name="recorder_disc")
    probe = ros.node("bag_test_probe")
    probe.declare_parameter("probe_gain", 42)
    probe.declare_parameter("probe_axes", ["x", "y"])
    assert ros.spin_until(lambda: _subscribed_by(ros, probe, "/imu/board_calibration",
                                                 "ins_recorder"), 20.0), rec_pre.output()
    # The DAQ node publishes its calibration once, latched, right at start.
    daq = procs.start("ins_daq_driver", "daq_node", [
        "--ros-args", "-p", "rate_hz:=100.0", "-p", "sim_seed:=3"], name="daq")

    def stored(rec: Any) -> bool:
        text = rec.output()
        return ("parameters of /daq_node" in text and "parameters of /bag_test_probe" in text
                and "as metadata 'board_calibration'" in text)

    ok = ros.spin_until(lambda: stored(rec_pre) and stored(rec_disc), 30.0)
    assert ok, rec_pre.output()[-2000:] + rec_disc.output()[-2000:] + daq.output()[-1000:]
    assert procs.stop(daq) == 0, daq.output()[-2000:]
    assert procs.stop(rec_pre) == 0 and procs.stop(rec_disc) == 0

    board_file = repo_root() / "config" / "board_eth2000.yaml"
    board_text = board_file.read_text(encoding="utf-8")
    for path in (pre, disc):
        md = _metadata(path)
        daq_params = md["node_parameters:/daq_node"][-1]
        assert daq_params["_node"] == "/daq_node"
        assert daq_params["rate_hz"] == "100.0"  # the value given on the command line
        assert daq_params["sim_seed"] == "3"
        assert daq_params["backend"] == "sim"
        assert daq_params["board_file"] == "board_eth2000.yaml"
        assert daq_params["use_sim_time"] == "false"
        probe_params = md["node_parameters:/bag_test_probe"][-1]
        assert probe_params["probe_gain"] == "42"
        assert probe_params["probe_axes"] == "[x, y]"
        assert not any(k.startswith("node_parameters:/ins_recorder") for k in md)
        cal = md["board_calibration"]
        assert len(cal) == 1, "the calibration is stored once"
        assert cal[0]["_yaml"] == board_text
        assert cal[0]["_topic"] == "/imu/board_calibration"
        with BagReader(path) as r:
            msgs = list(r.messages(["/imu/board_calibration"]))
            qos = r.qos("/imu/board_calibration")
        # the latched message itself is in the bag (transient-local subscription) ...
        assert len(msgs) == 1
        assert deserialize_message(msgs[0].data, String).data == board_text
        # ... with the publisher's offered QoS, which ins play offers again
        assert qos and qos[0].durability == "transient_local"
