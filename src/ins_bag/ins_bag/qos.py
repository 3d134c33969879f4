"""Offered QoS profiles as rosbag2 stores them (channel metadata ``offered_qos_profiles``; pure).

rosbag2 (Jazzy, bag format version 9) writes, per channel, the QoS profiles the publishers offered
as a YAML sequence of mappings, policies as rmw strings (``keep_last``, ``reliable``,
``volatile``, ``automatic``) and durations as ``{sec, nsec}``::

    - history: keep_last
      depth: 1000
      reliability: reliable
      durability: volatile
      deadline:
        sec: 9223372036
        nsec: 854775807
      ...
      avoid_ros_namespace_conventions: false

``ros2 bag play`` reads it back to offer the same QoS; the player here does the same.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import yaml

__all__ = ["INFINITE_NS", "OfferedQos", "dump_qos", "parse_qos"]

INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE

_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown",
               "best_available")


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's offered QoS (rmw policy names, durations in ns)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def as_dict(self) -> dict[str, object]:
        def dur(ns: int) -> dict[str, int]:
            sec, nsec = divmod(int(ns), 1_000_000_000)
            return {"sec": sec, "nsec": nsec}

        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dur(self.deadline_ns),
            "lifespan": dur(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": dur(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


def dump_qos(profiles: Sequence[OfferedQos]) -> str:
    """The ``offered_qos_profiles`` YAML text (``""`` for no profiles, as rosbag2 writes)."""
    if not profiles:
        return ""
    text: str = yaml.safe_dump([p.as_dict() for p in profiles], sort_keys=False,
                               default_flow_style=False)
    return text.rstrip("\n")


def _policy(value: object, names: tuple[str, ...]) -> str:
    if isinstance(value, int) and not isinstance(value, bool):
        return names[value] if 0 <= value < len(names) else "unknown"
    s = str(value).lower()
    return s if s in names else "unknown"


def _duration(value: object) -> int:
    if isinstance(value, dict):
        ns = int(value.get("sec", 0)) * 1_000_000_000 + int(value.get("nsec", 0))
        # Pre-Jazzy "infinite" spellings (Fast DDS Foxy: 2147483647 s + 4294967295 ns).
        return INFINITE_NS if ns >= 2147483647 * 1_000_000_000 else ns
    return INFINITE_NS


def parse_qos(text: str) -> list[OfferedQos]:
    """Parse ``offered_qos_profiles`` (v9 strings or pre-v9 integers); bad text gives ``[]``."""
    if not text.strip():
        return []
    try:
        items = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    if not isinstance(items, list):
        return []
    out: list[OfferedQos] = []
    for item in items:
        if not isinstance(item, dict):
            continue
        out.append(OfferedQos(
            history=_policy(item.get("history", 1), _HISTORY),
            depth=int(item.get("depth", 10) or 0),
            reliability=_policy(item.get("reliability", 1), _RELIABILITY),
            durability=_policy(item.get("durability", 2), _DURABILITY),
            deadline_ns=_duration(item.get("deadline")),
            lifespan_ns=_duration(item.get("lifespan")),
            liveliness=_policy(item.get("liveliness", 1), _LIVELINESS),
            liveliness_lease_duration_ns=_duration(item.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions=bool(item.get("avoid_ros_namespace_conventions",
                                                          False)),
        ))
    return out
