"""QoS profiles of the contract: reliable KEEP_LAST with at least one second of data (here
:data:`HISTORY_S`, three)."""

from __future__ import annotations

import math

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["HISTORY_S", "best_effort", "depth_for", "latched", "no_publisher_events",
           "reliable"]

#: Seconds of a stream a publisher keeps for a reliable subscriber that falls behind: more than
#: the longest stall measured on the loaded 2-core machine (ins/odom reception p99 2.0 s in
#: bench/README.md, the cockpit's run B), so a recorder or a navigation node that stalls that
#: long still gets every message. The contract's minimum is one second.
HISTORY_S = 3.0


def depth_for(rate_hz: float, seconds: float = HISTORY_S, minimum: int = 10) -> int:
    """KEEP_LAST depth that holds ``seconds`` of a stream at ``rate_hz``."""
    return max(minimum, math.ceil(rate_hz * seconds))


def reliable(depth: int) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def best_effort(depth: int) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
    )


def latched(depth: int = 1) -> QoSProfile:
    """Reliable, transient local: a late subscriber still gets the last message (a datum)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def no_publisher_events() -> PublisherEventCallbacks:
    """A publisher without rclpy's default QoS event handlers (``create_publisher(...,
    event_callbacks=no_publisher_events())``).

    rclpy gives every publisher two (incompatible QoS, incompatible type), and its executor
    walks every handler of the node on each wake-up: of strapdown_node's 27, 16 were its
    publishers', at about 6 µs each per wake-up, 500–1100 wake-ups a second at 2 kHz
    (bench/README.md, graph.cpu_2khz). A subscriber that asks for an incompatible QoS still
    gets rclpy's or rclcpp's warning in its own process (its subscription keeps the handler);
    only the publisher's copy of it is gone. Our own subscriptions keep theirs."""
    return PublisherEventCallbacks(use_default_callbacks=False)
