"""Conversions between integer nanoseconds and ROS stamps."""

from __future__ import annotations

from builtin_interfaces.msg import Time

__all__ = ["ns_to_stamp", "stamp_to_ns"]


def ns_to_stamp(t_ns: int) -> Time:
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
