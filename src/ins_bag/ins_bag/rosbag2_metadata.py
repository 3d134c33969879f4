"""rosbag2's bag metadata (``BagMetadata`` version 9) for the ``rosbag2`` MCAP metadata record
(pure; no rclpy).

``ros2 bag`` with the MCAP storage plugin writes a ``rosbag2`` metadata record holding
``serialized_metadata``: the YAML of ``metadata.yaml`` for the file being closed (topics with
types, QoS, type hashes and counts, the time range, the files). :func:`rosbag2_metadata_yaml`
writes the same from a :class:`ins_bag.writer.BagWriter`'s accounting.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ins_bag.qos import OfferedQos
from ins_bag.schema import type_hash

__all__ = ["ROS_DISTRO", "FileStats", "TopicInfo", "rosbag2_metadata_yaml"]

ROS_DISTRO = "jazzy"


@dataclass
class TopicInfo:
    """A declared topic of a bag (what its channel and the metadata say about it)."""

    topic: str
    msgtype: str  # pkg/msg/Type
    qos: list[OfferedQos]
    definition: str
    count: int = 0
    header: bool = False


@dataclass
class FileStats:
    """What one file of a bag holds: log-time range and message counts."""

    path: Path
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)


def rosbag2_metadata_yaml(
    files: Sequence[FileStats], topics: Mapping[str, TopicInfo], compression: str
) -> str:
    """rosbag2's ``BagMetadata`` (version 9) as YAML, for the ``rosbag2`` metadata record."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    duration = (max(ends) - start) if ends else 0
    counts: dict[str, int] = {}
    for f in files:
        for t, n in f.per_topic.items():
            counts[t] = counts.get(t, 0) + n
    doc: dict[str, Any] = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration)},
        "starting_time": {"nanoseconds_since_epoch": int(start)},
        "message_count": int(sum(f.count for f in files)),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": info.topic,
                    "type": info.msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": [q.as_dict() for q in info.qos],
                    "type_description_hash": type_hash(info.msgtype),
                },
                "message_count": int(counts.get(info.topic, 0)),
            }
            for info in topics.values()
        ],
        # Chunk compression is a storage setting in rosbag2's MCAP plugin, not bag compression.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path.name for f in files],
        "files": [
            {
                "path": f.path.name,
                "starting_time": {"nanoseconds_since_epoch": int(f.start_ns or 0)},
                "duration": {"nanoseconds": int((f.end_ns or 0) - (f.start_ns or 0))},
                "message_count": int(f.count),
            }
            for f in files
        ],
        "custom_data": {"ins_bag.chunk_compression": compression},
        "ros_distro": ROS_DISTRO,
    }
    text: str = yaml.safe_dump(doc, sort_keys=False, default_flow_style=False)
    return text
