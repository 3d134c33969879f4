"""``ins recover BROKEN.mcap -o FIXED.mcap``: rewrite a bag cut short as a clean, indexed file.

A recorder killed with SIGKILL, or a power loss, leaves a file without summary and footer and
possibly with a half-written chunk at the end. :class:`ins_bag.reader.BagReader` scans such a
file and keeps every complete record (damaged chunks are skipped and reported); this module
writes those messages, schemas, channels (with their QoS metadata) and metadata records into a
new file with :class:`ins_bag.writer.BagWriter`, which adds indexes, statistics and the ``rosbag2``
record. The original file is never modified (pure; no rclpy). Channels that are not ROS 2 CDR
(a ROS 1 bag) are refused in one line: the writer would relabel them.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from pathlib import Path

from ins_bag.errors import BagFormatError, BagWriteError
from ins_bag.reader import BagReader
from ins_bag.writer import COMPRESSIONS, BagWriter

__all__ = ["RecoverReport", "add_arguments", "recover", "run"]


@dataclass(frozen=True)
class RecoverReport:
    messages: int
    topics: dict[str, int]
    problems: list[str]
    was_closed: bool


def recover(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    compression: str | None = None,
    overwrite: bool = False,
) -> RecoverReport:
    """Copy every readable message of ``src`` into a new indexed bag ``dst``."""
    if Path(src).resolve() == Path(dst).resolve():
        raise BagWriteError("the recovered file must not overwrite the damaged one")
    with BagReader(src, scan=True) as reader:
        if not reader.channels:
            raise BagFormatError(
                f"{src}: no channel records survived: there is nothing to recover")
        foreign = reader.foreign_encodings()
        if foreign:  # the writer writes ROS 2 CDR: never relabel other encodings as that
            topic = sorted(foreign)[0]
            raise BagFormatError(
                f"{src}: {len(foreign)} topic(s) are not ROS 2 CDR (profile "
                f"{reader.profile!r}; {topic}: {foreign[topic]}): ins recover rewrites ROS 2 "
                "bags only (the mcap CLI's 'mcap recover' keeps any encoding); nothing written")
        comp = compression or _input_compression(reader)
        if comp not in COMPRESSIONS:
            comp = "zstd"
        with BagWriter(dst, compression=comp, fsync=False, overwrite=overwrite) as writer:
            for ch in reader.channels.values():
                schema = reader.schemas.get(ch.schema_id)
                writer.add_channel(ch.topic, schema.name if schema else "",
                                   ch.qos, definition=schema.data.decode("utf-8")
                                   if schema else "")
            for name, records in reader.metadata.items():
                if name == "rosbag2":
                    continue  # the writer writes a fresh one for the recovered content
                for data in records:
                    writer.add_metadata(name, data)
            for m in reader.messages():
                writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
            topics = writer.topic_counts()
            n = writer.message_count
        return RecoverReport(n, topics, list(reader.problems), reader.closed_properly)


def _input_compression(reader: BagReader) -> str:
    """'As the input': the compression most of its chunks use (a tie: the one that comes first
    in the file); zstd for an input without chunks."""
    names = [c.compression or "none" for c in reader.chunks]
    if not names:
        return "zstd"
    return max(dict.fromkeys(names), key=names.count)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="the damaged or cut-short .mcap file (left unchanged)")
    parser.add_argument("-o", "--output", required=True, help="the new, indexed .mcap file")
    parser.add_argument("--compression", choices=sorted(COMPRESSIONS),
                        help="chunk compression of the output (default: as the input: the one "
                             "most of its chunks use)")
    parser.add_argument("--overwrite", action="store_true", help="replace OUTPUT if it exists")


def run(args: argparse.Namespace) -> int:
    report = recover(args.bag, args.output, args.compression, args.overwrite)
    for p in report.problems:
        print(f"ins recover: {args.bag}: {p}")
    print(f"ins recover: wrote {args.output}: {report.messages} messages on "
          f"{len(report.topics)} topics")
    for topic, n in sorted(report.topics.items()):
        print(f"  {topic}: {n}")
    return 0
