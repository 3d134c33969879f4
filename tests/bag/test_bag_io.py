"""Writer and reader: round trips read by rosbags, mcap_ros2 and rclpy; compression; splitting;
metadata; files cut short; corrupt and unwritable files (pure, no ROS graph)."""

from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import numpy as np
import pytest
from bagdata import T0_NS, fix, imu, odom, temperature
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Imu, Temperature

from ins_bag import mcap_records as rec
from ins_bag.errors import BagFormatError, BagWriteError
from ins_bag.info import bag_info, format_info
from ins_bag.qos import OfferedQos, dump_qos, parse_qos
from ins_bag.reader import BagReader
from ins_bag.recover import add_arguments, recover, run
from ins_bag.rosmsg import read_messages, write_message
from ins_bag.schema import message_definition
from ins_bag.writer import BagWriter, header_stamp_ns

N_IMU = 3000


def _write_run(path: Path, compression: str = "zstd", **kw: object) -> list[Imu]:
    rng = np.random.default_rng(6)
    imus = [imu(i, rng) for i in range(N_IMU)]
    with BagWriter(path, compression, **kw) as w:  # type: ignore[arg-type]
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos(depth=2000)])
        w.add_channel("/imu/temperature", "sensor_msgs/Temperature", [OfferedQos(depth=100)])
        w.add_metadata("board_calibration", {"gain.adxl": "2.2", "_file": "board.yaml"})
        for i, m in enumerate(imus):
            w.write("/imu/data_raw", serialize_message(m), T0_NS + i * 500_000 + 123_000)
            if i % 20 == 0:
                w.write("/imu/temperature", serialize_message(temperature(i // 20)),
                        T0_NS + i * 500_000 + 150_000)
        write_message(w, "/gps/fix", fix(0), T0_NS + 1000)
        write_message(w, "/ins/odom", odom(1), T0_NS + 2000)
    return imus


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
def test_round_trip_three_readers(tmp_path: Path, compression: str) -> None:
    path = tmp_path / "run.mcap"
    imus = _write_run(path, compression)
    n_temp = (N_IMU + 19) // 20

    # our reader + rclpy deserialisation
    with BagReader(path) as r:
        assert r.indexed and r.closed_properly and not r.problems
        assert r.profile == "ros2"
        assert r.compressions() == [compression]
        assert r.message_counts() == {"/imu/data_raw": N_IMU, "/imu/temperature": n_temp,
                                      "/gps/fix": 1, "/ins/odom": 1}
        got = [msg for _, msg, _ in read_messages(r, ["imu/data_raw"])]
        assert len(got) == N_IMU
        for a, b in zip(got, imus, strict=True):
            assert a == b
        msgs = list(r.messages(["/imu/data_raw"]))
        # publish_time = header stamp, log_time = receive time
        assert msgs[7].publish_time_ns == T0_NS + 7 * 500_000
        assert msgs[7].log_time_ns == T0_NS + 7 * 500_000 + 123_000
        assert msgs[7].msgtype == "sensor_msgs/msg/Imu"
        assert r.metadata["board_calibration"] == [{"gain.adxl": "2.2", "_file": "board.yaml"}]
        assert "rosbag2" in r.metadata

    # rosbags AnyReader (rosbag2's own reading rules)
    with AnyReader([path]) as ar:
        conns = [c for c in ar.connections if c.topic == "/imu/data_raw"]
        assert conns[0].msgtype == "sensor_msgs/msg/Imu"
        assert conns[0].ext.offered_qos_profiles[0].depth == 2000
        rb = [ar.deserialize(raw, c.msgtype) for c, _, raw in ar.messages(connections=conns)]
        assert ar.message_count == N_IMU + n_temp + 2
    assert len(rb) == N_IMU
    for a, b in zip(rb, imus, strict=True):
        assert a.linear_acceleration.z == b.linear_acceleration.z
        assert a.angular_velocity.y == b.angular_velocity.y
        assert a.header.stamp.nanosec == b.header.stamp.nanosec
        assert a.header.frame_id == b.header.frame_id

    # mcap reader with the ROS 2 decoder
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        mc = [m for _, _, _, m in reader.iter_decoded_messages(topics=["/imu/data_raw"])]
    assert len(mc) == N_IMU
    for a, b in zip(mc, imus, strict=True):
        assert a.linear_acceleration.x == b.linear_acceleration.x
        assert a.orientation_covariance[0] == -1.0


def test_compression_shrinks_the_file(tmp_path: Path) -> None:
    sizes = {}
    for c in ("none", "lz4", "zstd"):
        _write_run(tmp_path / f"{c}.mcap", c)
        sizes[c] = (tmp_path / f"{c}.mcap").stat().st_size
    assert sizes["zstd"] < sizes["none"] and sizes["lz4"] < sizes["none"]


def test_qos_yaml_round_trip_and_rosbag2_spelling() -> None:
    q = [OfferedQos(depth=300, reliability="best_effort", durability="transient_local")]
    text = dump_qos(q)
    assert text.startswith("- history: keep_last\n  depth: 300\n  reliability: best_effort")
    assert "deadline:\n    sec: 9223372036\n    nsec: 854775807" in text
    assert parse_qos(text) == q
    # pre-Jazzy integer spelling (Humble bags)
    old = parse_qos("- history: 1\n  depth: 5\n  reliability: 2\n  durability: 2\n"
                    "  deadline: {sec: 2147483647, nsec: 4294967295}\n"
                    "  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n"
                    "  liveliness_lease_duration: {sec: 0, nsec: 0}\n"
                    "  avoid_ros_namespace_conventions: false")
    assert old[0].reliability == "best_effort" and old[0].deadline_ns == 2**63 - 1
    assert parse_qos("") == [] and parse_qos(": bad: [") == []


def test_header_stamp_both_endiannesses() -> None:
    m = Temperature()
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345
    le = serialize_message(m)
    assert header_stamp_ns(le) == 12_000_000_345
    be = b"\x00\x00\x00\x00" + (12).to_bytes(4, "big") + (345).to_bytes(4, "big")
    assert header_stamp_ns(be) == 12_000_000_345
    assert header_stamp_ns(b"\x00\x01") is None


def test_split_by_duration_and_size(tmp_path: Path) -> None:
    base = tmp_path / "split.mcap"
    with BagWriter(base, "none", split_duration_s=0.5) as w:
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu")
        rng = np.random.default_rng(1)
        for i in range(N_IMU):  # 1.5 s at 2 kHz
            w.write("/imu/data_raw", serialize_message(imu(i, rng)), T0_NS + i * 500_000)
        paths = w.paths
    assert [p.name for p in paths] == ["split_0.mcap", "split_1.mcap", "split_2.mcap"]
    counts = [BagReader(p).message_count for p in paths]
    assert counts == [1000, 1000, 1000]
    for p in paths:
        with BagReader(p) as r:
            assert r.indexed and "rosbag2" in r.metadata

    with BagWriter(tmp_path / "s.mcap", "none", split_size_bytes=200_000,
                   chunk_size=32_000) as w:
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu")
        rng = np.random.default_rng(1)
        for i in range(N_IMU):
            w.write("/imu/data_raw", serialize_message(imu(i, rng)), T0_NS + i * 500_000)
        paths = w.paths
    assert len(paths) >= 4
    assert sum(BagReader(p).message_count for p in paths) == N_IMU
    assert all(p.stat().st_size < 300_000 for p in paths)


def test_file_is_readable_from_the_start_and_after_each_flush(tmp_path: Path) -> None:
    path = tmp_path / "live.mcap"
    w = BagWriter(path, "zstd", flush_period_s=1e9)
    assert BagReader(path).message_count == 0  # header on disk at once
    w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu")
    rng = np.random.default_rng(2)
    for i in range(500):
        w.write("/imu/data_raw", serialize_message(imu(i, rng)), T0_NS + i * 500_000)
    w.flush()
    with BagReader(path) as r:  # a copy of the file as a SIGKILL would leave it
        assert not r.indexed and r.message_count == 500
    w.close()


@pytest.mark.parametrize("cut", [0.3, 0.55, 0.8, 0.97])
def test_truncated_file_info_and_recover(tmp_path: Path, cut: float) -> None:
    path = tmp_path / "full.mcap"
    _write_run(path, "zstd", chunk_size=20_000)
    data = path.read_bytes()
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(data[: int(len(data) * cut)])
    info = bag_info(broken)
    assert not info.indexed and not info.closed_properly
    text = format_info(info)
    assert "NOT CLOSED" in text and "ins recover" in text
    n = info.messages
    assert n > 0
    fixed = tmp_path / "fixed.mcap"
    report = recover(broken, fixed)
    assert report.messages == n and not report.was_closed
    with BagReader(fixed) as r:
        assert r.indexed and r.message_count == n and not r.problems
        msgs = list(r.messages(["/imu/data_raw"]))
    ref = list(BagReader(path).messages(["/imu/data_raw"]))[: len(msgs)]
    assert [m.data for m in msgs] == [m.data for m in ref]
    with AnyReader([fixed]) as ar:
        assert ar.message_count == n
        assert "board_calibration" not in ar.topics


def test_corrupt_and_empty_files_give_one_line_errors(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(np.random.default_rng(3).bytes(5000))
    with pytest.raises(BagFormatError, match="not an MCAP file") as e:
        BagReader(junk)
    assert "\n" not in str(e.value)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(BagFormatError, match="empty"):
        bag_info(empty)
    with pytest.raises(BagFormatError, match="not found"):
        BagReader(tmp_path / "missing.mcap")


def test_damaged_chunk_is_reported_and_the_rest_recovered(tmp_path: Path) -> None:
    path = tmp_path / "ok.mcap"
    _write_run(path, "none", chunk_size=20_000)
    with BagReader(path) as r:
        chunk = r.chunks[3]
        total = r.message_count
    data = bytearray(path.read_bytes())
    data[chunk.offset + chunk.length // 2] ^= 0xFF  # flip a byte inside a chunk
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with BagReader(bad) as r, pytest.raises(BagFormatError, match=r"CRC.*ins recover"):
        list(r.messages())
    fixed = tmp_path / "fixed.mcap"
    report = recover(bad, fixed)
    assert any("CRC" in p for p in report.problems)
    assert 0 < report.messages < total


def test_unwritable_paths_give_one_line_errors(tmp_path: Path) -> None:
    with pytest.raises(BagWriteError, match="does the directory exist"):
        BagWriter(tmp_path / "no" / "such" / "dir" / "x.mcap")
    existing = tmp_path / "exists.mcap"
    existing.write_bytes(b"keep me")
    with pytest.raises(BagWriteError, match="already exists"):
        BagWriter(existing)
    assert existing.read_bytes() == b"keep me"
    with pytest.raises(BagWriteError, match="disk full"):
        BagWriter("/dev/full", overwrite=True)


def test_read_only_directory(tmp_path: Path) -> None:
    """A directory the user cannot write: chmod 0o500 for a normal user; as root (which
    ignores permission bits, as in CI) sysfs, where no one can create a file."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        target = ro if not os.access(ro, os.W_OK) else Path("/sys/kernel")
        assert target.is_dir() and not (target / "x.mcap").exists()
        with pytest.raises(BagWriteError, match=r"cannot create .*Permission denied") as info:
            BagWriter(target / "x.mcap")
        assert "does the directory exist" not in str(info.value)  # that hint is for ENOENT
        assert not (target / "x.mcap").exists()
    finally:
        ro.chmod(0o700)


def test_full_disk_keeps_what_was_flushed(tmp_path: Path) -> None:
    """A file-size limit (RLIMIT_FSIZE) stands in for a full disk: the writer stops with one
    line and the file up to the last flush is recoverable."""
    path = tmp_path / "full.mcap"
    code = textwrap.dedent(f"""
        import signal, sys
        import numpy as np
        from rclpy.serialization import serialize_message
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from bagdata import imu, T0_NS
        from ins_bag.writer import BagWriter
        from ins_bag.errors import BagWriteError
        w = BagWriter({str(path)!r}, "none", flush_period_s=1e9, chunk_size=10_000)
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu")
        rng = np.random.default_rng(4)
        try:
            for i in range(100_000):
                w.write("/imu/data_raw", serialize_message(imu(i, rng)), T0_NS + i)
                if i % 100 == 99:
                    w.flush()
                    print("flushed", i + 1, flush=True)
        except BagWriteError as exc:
            print("ERROR", exc, flush=True)
            try:
                w.close()
            except BagWriteError:
                pass
    """)

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (150_000, 150_000))

    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, preexec_fn=limit, env=dict(os.environ))
    lines = res.stdout.strip().splitlines()
    assert lines[-1].startswith("ERROR cannot write") and "disk full" in lines[-1], res.stderr
    flushed = int([ln for ln in lines if ln.startswith("flushed")][-1].split()[1])
    with BagReader(path) as r:
        assert r.message_count >= flushed
    report = recover(path, tmp_path / "fixed.mcap")
    assert report.messages >= flushed


# -- Reader cases found by the mutation run of ins_bag.reader (docs/mutation.md) ----------------
# Hand-made files (ins_bag.mcap_records), as other writers may lay them out: loose messages,
# chunks out of log-time order or overlapping with equal times, channels sharing a topic.
# Each message's data is its log time, so the order read is the order checked.


def _msg(t: int, cid: int = 1) -> bytes:
    return rec.message(cid, 0, T0_NS + t, T0_NS + t, t.to_bytes(8, "little"))


def _chunk(ts: list[int], cid: int = 1) -> bytes:
    data = b"".join(_msg(t, cid) for t in ts)
    return rec.chunk(T0_NS + min(ts), T0_NS + max(ts), len(data), zlib.crc32(data), "", data)


def _handmade(path: Path, data: list[bytes], channels: list[bytes] | None = None,
              closed: bool = True) -> Path:
    """Header, a Temperature schema, channel 1 (/imu/temperature) or ``channels``, ``data``,
    Data End and a Footer without summary (the reader scans the file); not ``closed``: the
    file ends inside the last record of ``data``, as a recorder killed mid-write leaves it."""
    schema = rec.schema(1, "sensor_msgs/msg/Temperature", "ros2msg",
                        message_definition("sensor_msgs/msg/Temperature").encode())
    chans = channels or [rec.channel(1, 1, "/imu/temperature", "cdr", {})]
    body = rec.MAGIC + rec.header("ros2", "hand-made") + schema + b"".join(chans) + b"".join(data)
    path.write_bytes(body + rec.data_end() + rec.footer(0, 0, 0) + rec.MAGIC if closed
                     else body[:-5])
    return path


def _times(r: BagReader, **kw: int | bool) -> list[int]:
    out = []
    for m in r.messages(**kw):  # type: ignore[arg-type]
        t = int.from_bytes(m.data, "little")
        assert m.log_time_ns == T0_NS + t and m.topic == "/imu/temperature"
        out.append(t)
    return out


@pytest.mark.parametrize("written", [[10, 20, 30, 40, 50], [30, 10, 40, 20, 50]])
def test_unchunked_file_time_window(tmp_path: Path, written: list[int]) -> None:
    """Loose messages (no chunks), in order or not: ``start_ns <= log_time < end_ns``."""
    path = _handmade(tmp_path / "loose.mcap", [_msg(t) for t in written])
    with BagReader(path) as r:
        assert not r.indexed and not r.problems and r.message_count == 5
        assert _times(r) == [10, 20, 30, 40, 50]
        assert _times(r, start_ns=T0_NS + 20, end_ns=T0_NS + 40) == [20, 30]
        assert _times(r, start_ns=T0_NS + 40) == [40, 50]
        assert _times(r, log_time_order=False) == written


def test_chunked_file_time_window(tmp_path: Path) -> None:
    """Messages inside chunks: ``start_ns <= log_time < end_ns``, both ends exact."""
    path = _handmade(tmp_path / "chunks.mcap", [_chunk([10, 20, 30]), _chunk([40, 50])])
    with BagReader(path) as r:
        assert _times(r, start_ns=T0_NS + 20, end_ns=T0_NS + 40) == [20, 30]
        assert _times(r, start_ns=T0_NS + 21, end_ns=T0_NS + 50) == [30, 40]
        assert _times(r, start_ns=T0_NS + 40) == [40, 50]


def test_loose_messages_between_chunks_in_log_time_order(tmp_path: Path) -> None:
    path = _handmade(tmp_path / "mixed.mcap", [_msg(10), _chunk([5, 30]), _msg(20)])
    with BagReader(path) as r:
        assert r.message_count == 4
        assert _times(r) == [5, 10, 20, 30]
        assert _times(r, log_time_order=False) == [10, 5, 30, 20]


def test_a_chunk_out_of_log_time_order_is_sorted(tmp_path: Path) -> None:
    path = _handmade(tmp_path / "unsorted.mcap", [_chunk([30, 10, 20]), _chunk([40, 45])])
    with BagReader(path) as r:
        assert _times(r) == [10, 20, 30, 40, 45]
        assert _times(r, log_time_order=False) == [30, 10, 20, 40, 45]


@pytest.mark.timeout(30)  # a merge that stops making progress at a tie loops forever
def test_overlapping_chunks_with_equal_times_are_merged(tmp_path: Path) -> None:
    """Two chunks overlapping in time with a message at the same log time in each (a bag
    grouped by topic, two topics sampled together): merged in log-time order."""
    path = _handmade(tmp_path / "ties.mcap", [_chunk([0, 10, 20]), _chunk([5, 10, 20])])
    with BagReader(path) as r:
        got = [(m.log_time_ns - T0_NS, m.data) for m in r.messages()]
    assert [t for t, _ in got] == [0, 5, 10, 10, 20, 20]


def test_channels_sharing_a_topic_are_counted_together(tmp_path: Path) -> None:
    chans = [rec.channel(1, 1, "/imu/temperature", "cdr", {}),
             rec.channel(2, 1, "/imu/temperature", "cdr", {})]
    path = _handmade(tmp_path / "two.mcap", [_chunk([1, 2, 3], cid=1),
                                             _chunk([4, 5, 6, 7, 8], cid=2)], chans)
    with BagReader(path) as r:
        assert r.message_counts() == {"/imu/temperature": 8} and r.message_count == 8
        assert _times(r) == [1, 2, 3, 4, 5, 6, 7, 8]


def test_foreign_encodings_name_every_channel_that_is_not_ros2(tmp_path: Path) -> None:
    chans = [rec.channel(1, 1, "/imu/temperature", "cdr", {}),
             rec.channel(2, 0, "/cbor", "cbor", {}),  # sorts before "cdr"
             rec.channel(3, 0, "/json", "json", {}),
             rec.channel(4, 0, "/raw", "cdr", {})]  # CDR without a schema: still ROS 2
    path = _handmade(tmp_path / "enc.mcap", [_msg(1)], chans)
    with BagReader(path) as r:
        assert r.foreign_encodings() == {"/cbor": "cbor / no schema",
                                         "/json": "json / no schema"}
        assert r.foreign_encodings(["cbor", "/imu/temperature"]) == {"/cbor": "cbor / no schema"}
        assert r.foreign_encodings(["/imu/temperature", "raw"]) == {}


def test_qos_and_definition_are_those_of_the_topic_asked(tmp_path: Path) -> None:
    path = tmp_path / "two.mcap"
    with BagWriter(path, "none") as w:  # channels in reverse alphabetical order
        w.add_channel("/imu/temperature", "sensor_msgs/msg/Temperature", [OfferedQos(depth=100)])
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos(depth=2000)])
    with BagReader(path) as r:
        for topic, depth, field in (("/imu/data_raw", 2000, "angular_velocity"),
                                    ("imu/data_raw", 2000, "angular_velocity"),
                                    ("/imu/temperature", 100, "float64 temperature"),
                                    ("imu/temperature", 100, "float64 temperature")):
            assert r.qos(topic)[0].depth == depth
            encoding, text = r.definition(topic)
            assert encoding == "ros2msg" and field in text
        with pytest.raises(BagFormatError, match="no topic '/imu/data'"):
            r.qos("/imu/data")


# -- Recovery cases found by the mutation run of ins_bag.recover (docs/mutation.md) --------------


def test_recover_copies_every_metadata_record_but_the_old_rosbag2(tmp_path: Path) -> None:
    """The old ``rosbag2`` record is replaced by a fresh one; every other record is copied,
    wherever it is in the file (``mcap add metadata`` appends after the rosbag2 record)."""
    src = _handmade(tmp_path / "meta.mcap", [
        _msg(1), rec.metadata("rosbag2", {"serialized_metadata": "old"}),
        rec.metadata("board_calibration", {"gain.adxl": "2.2"}),
        rec.metadata("zz_notes", {"who": "bench"}), _msg(2)])
    recover(src, tmp_path / "fixed.mcap")
    with BagReader(tmp_path / "fixed.mcap") as r:
        assert r.metadata["board_calibration"] == [{"gain.adxl": "2.2"}]
        assert r.metadata["zz_notes"] == [{"who": "bench"}]
        assert len(r.metadata["rosbag2"]) == 1
        assert r.metadata["rosbag2"][0]["serialized_metadata"] != "old"
        assert _times(r) == [1, 2]


def test_recover_refuses_to_write_over_its_source(tmp_path: Path) -> None:
    src = _handmade(tmp_path / "cut.mcap", [_msg(1), _msg(2)], closed=False)
    before = src.read_bytes()
    with pytest.raises(BagWriteError, match="must not overwrite the damaged one"):
        recover(src, tmp_path / "." / "cut.mcap", overwrite=True)
    assert src.read_bytes() == before


@pytest.mark.parametrize(("written", "asked", "out"), [
    ("none", None, "none"), ("lz4", None, "lz4"), ("zstd", "none", "none"),
    (None, None, "zstd")])  # no chunks at all: zstd
def test_recover_keeps_the_input_compression_unless_told(tmp_path: Path, written: str | None,
                                                         asked: str | None, out: str) -> None:
    src = tmp_path / "in.mcap"
    if written is None:
        _handmade(src, [_msg(1), _msg(2)], closed=False)
    else:
        with BagWriter(src, written) as w:
            w.add_channel("/imu/temperature", "sensor_msgs/msg/Temperature")
            for i in range(3):
                w.write("/imu/temperature", serialize_message(temperature(i)), T0_NS + i)
    report = recover(src, tmp_path / "out.mcap", compression=asked)
    with BagReader(tmp_path / "out.mcap") as r:
        assert r.compressions() == [out] and r.message_count == report.messages > 0


@pytest.mark.parametrize(("chunks", "out"), [(["lz4", "zstd", "zstd"], "zstd"),
                                             (["zstd", "lz4", "lz4"], "lz4"),
                                             (["none", "lz4"], "none"),
                                             (["lz4", "none"], "lz4")])
def test_recover_of_mixed_chunks_keeps_the_compression_most_chunks_use(
        tmp_path: Path, chunks: list[str], out: str) -> None:
    """An input whose chunks use several compressions (a file appended to by two tools):
    'as the input' is the one most of its chunks use, a tie goes to the first in the file."""
    import lz4.frame
    import zstandard

    data = []
    for i, comp in enumerate(chunks):
        raw = _msg(i + 1)
        body = {"none": raw, "lz4": lz4.frame.compress(raw),
                "zstd": zstandard.ZstdCompressor().compress(raw)}[comp]
        data.append(rec.chunk(T0_NS + i + 1, T0_NS + i + 1, len(raw), zlib.crc32(raw),
                              "" if comp == "none" else comp, body))
    src = _handmade(tmp_path / "mixed.mcap", data)
    with BagReader(src) as r:
        assert r.compressions() == sorted(set(chunks)) and r.message_count == len(chunks)
    report = recover(src, tmp_path / "out.mcap")
    with BagReader(tmp_path / "out.mcap") as r:
        assert r.compressions() == [out] and r.message_count == report.messages == len(chunks)


def test_recover_refuses_a_topic_that_is_not_ros2(tmp_path: Path) -> None:
    src = _handmade(tmp_path / "json.mcap", [_msg(1)],
                    [rec.channel(1, 0, "/json", "json", {})])
    with pytest.raises(BagFormatError, match=r"1 topic\(s\) are not ROS 2 CDR .*/json: json"):
        recover(src, tmp_path / "out.mcap")
    assert not (tmp_path / "out.mcap").exists()


def test_ins_recover_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    with pytest.raises(SystemExit) as e:
        parser.parse_args([str(tmp_path / "cut.mcap")])  # -o is required
    assert e.value.code == 2
    assert "-o/--output" in capsys.readouterr().err
    src = _handmade(tmp_path / "cut.mcap", [_msg(1), _msg(2), _msg(3)], closed=False)
    args = parser.parse_args([str(src), "-o", str(tmp_path / "fixed.mcap")])
    assert run(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"ins recover: {src}: the file is cut short at byte")
    assert lines[1:] == [f"ins recover: wrote {tmp_path / 'fixed.mcap'}: 2 messages on 1 topics",
                         "  /imu/temperature: 2"]
