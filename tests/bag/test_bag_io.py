"""Writer and reader: round trips read by rosbags, mcap_ros2 and rclpy; compression; splitting;
metadata; files cut short; corrupt and unwritable files (pure, no ROS graph)."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from bagdata import T0_NS, fix, imu, odom, temperature
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Imu, Temperature

from ins_bag.errors import BagFormatError, BagWriteError
from ins_bag.info import bag_info, format_info
from ins_bag.qos import OfferedQos, dump_qos, parse_qos
from ins_bag.reader import BagReader
from ins_bag.recover import recover
from ins_bag.rosmsg import read_messages, write_message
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
