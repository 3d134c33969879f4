"""Taking the messages already queued for a subscription, outside the executor (one adapter).

An executor hands a callback one message per dispatch; at 2 kHz its per-dispatch overhead is what
limits a node. A callback that drains what is already waiting (and handles it as one batch)
avoids that. rclpy has no public call for it: :func:`take_waiting` uses what rclpy's own
executor calls (``Subscription.handle.take_message(msg_type, raw)`` under the handle's context
manager, rclpy 7 / Jazzy), here only, so a change of rclpy breaks one place, loudly:
``tests/test_ros_take.py`` checks it against the installed rclpy (raw and deserialised).
"""

from __future__ import annotations

from typing import Any

__all__ = ["take_waiting", "take_waiting_with_info"]


def take_waiting(sub: Any) -> Any | None:
    """The next message already queued for ``sub`` (bytes for a raw subscription), or None."""
    got = take_waiting_with_info(sub)
    return None if got is None else got[0]


def take_waiting_with_info(sub: Any) -> tuple[Any, dict[str, Any]] | None:
    """The next queued message with its message info (``received_timestamp``,
    ``publication_sequence_number``, … as rclpy passes to a two-argument callback), or None."""
    with sub.handle:
        got = sub.handle.take_message(sub.msg_type, sub.raw)
    return None if got is None else (got[0], got[1])
