"""A corpus of MCAP files as other projects write them, made with the ``mcap`` library's own
writer (not ours): indexed, unchunked, without index or summary, lz4, grouped by topic (chunks
of one topic each, overlapping in time), a ROS 1 profile bag (``ros1``/``ros1msg``, ROS 1
serialisation), and a bag with a message type that is not installed. Each holds the same 300 Hz
IMU (sensor_msgs/Imu CDR of a board at rest) and 30 Hz temperature, so ``ins replay`` can
navigate the ROS 2 ones."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ins_calib.simbag import SimRecording, encode_imu, encode_temperature, simulate
from mcap.writer import CompressionType, IndexType, Writer

from ins_bag.schema import message_definition

IMU, TEMP = "/imu/data_raw", "/imu/temperature"
ROS2_OPTIONS: dict[str, dict[str, object]] = {
    "indexed_zstd": {},
    "unchunked": {"use_chunking": False},
    "no_index_no_summary": {"index_types": IndexType.NONE, "repeat_channels": False,
                            "repeat_schemas": False, "use_statistics": False,
                            "use_summary_offsets": False},
    "lz4": {"compression": CompressionType.LZ4},
    "grouped_by_topic": {"chunk_size": 16_384},
    "unknown_type": {},
}


@dataclass(frozen=True)
class Foreign:
    path: Path
    messages: int  # all messages in the file
    ros2: bool  # ROS 2 CDR throughout
    log_times: list[int]  # of every message, sorted


def _ros1_string(text: str) -> bytes:
    raw = text.encode()
    return struct.pack("<I", len(raw)) + raw


def stream(rec: SimRecording) -> list[tuple[str, int, bytes]]:
    """(topic, log time ns, CDR) of the recording's IMU and every 10th sample's temperature,
    in log-time order."""
    imu = encode_imu(rec.t_ns, rec.accel_b_m_s2, rec.rate_b_rad_s)
    sel = np.arange(0, len(rec.t_ns), 10)
    temp = encode_temperature(rec.t_ns[sel], rec.temp_c[sel])
    out = [(IMU, int(t), imu[i]) for i, t in enumerate(rec.t_ns.tolist())]
    out += [(TEMP, int(rec.t_ns[k]) + 50_000, temp[i]) for i, k in enumerate(sel.tolist())]
    return sorted(out, key=lambda m: m[1])


def write_ros2(path: Path, name: str, rec: SimRecording) -> Foreign:
    opts = ROS2_OPTIONS[name]
    msgs = stream(rec)
    if name == "grouped_by_topic":  # all of one topic, then the next (valid MCAP)
        msgs = [m for m in msgs if m[0] == IMU] + [m for m in msgs if m[0] == TEMP]
    extra: list[tuple[str, int, bytes]] = []
    with open(path, "wb") as fh:
        w = Writer(fh, **opts)  # type: ignore[arg-type]
        w.start(profile="ros2", library="mcap python writer (foreign corpus)")
        chans: dict[str, int] = {}
        for topic, msgtype in ((IMU, "sensor_msgs/msg/Imu"),
                               (TEMP, "sensor_msgs/msg/Temperature")):
            sid = w.register_schema(msgtype, "ros2msg", message_definition(msgtype).encode())
            chans[topic] = w.register_channel(topic, "cdr", sid)
        if name == "unknown_type":
            sid = w.register_schema("acme_msgs/msg/Widget", "ros2msg", b"float64 size\n")
            chans["/acme/widget"] = w.register_channel("/acme/widget", "cdr", sid)
            extra = [("/acme/widget", int(t), b"\x00\x01\x00\x00" + struct.pack("<d", 1.5))
                     for t in rec.t_ns[::100].tolist()]
        for seq, (topic, t, data) in enumerate(msgs + extra):
            w.add_message(chans[topic], log_time=t, data=data, publish_time=t, sequence=seq)
        w.finish()
    times = sorted(m[1] for m in msgs + extra)
    return Foreign(path, len(times), True, times)


def write_ros1(path: Path, rec: SimRecording) -> Foreign:
    """A ROS 1 MCAP (what ``rosbag`` conversions and ROS 1 Foxglove recordings give)."""
    times = rec.t_ns[::30].tolist()
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros1", library="mcap python writer (foreign corpus)")
        sid = w.register_schema("std_msgs/String", "ros1msg", b"string data\n")
        cid = w.register_channel("/chatter", "ros1", sid,
                                 {"md5sum": "992ce8a1687cec8c8bd883ec73ca41d1"})
        for i, t in enumerate(times):
            w.add_message(cid, log_time=int(t), data=_ros1_string(f"hello {i}"),
                          publish_time=int(t), sequence=i)
        w.finish()
    return Foreign(path, len(times), False, [int(t) for t in times])


def make_corpus(folder: Path, seconds: float = 6.0) -> dict[str, Foreign]:
    rec = simulate("static_level", seconds, 300.0, seed=4)
    corpus = {name: write_ros2(folder / f"{name}.mcap", name, rec) for name in ROS2_OPTIONS}
    corpus["ros1"] = write_ros1(folder / "ros1.mcap", rec)
    return corpus
