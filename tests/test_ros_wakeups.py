"""What the nodes do to wake up less often (issue 19, bench/README.md graph.cpu_2khz):
``spin_until_stopped(min_period_s=…)`` (the recorder's 5 ms) bounds the callbacks per second,
and a publisher made with ``no_publisher_events()`` has no QoS event handlers of its own while
a subscriber with an incompatible QoS is still told, in its own process."""

from __future__ import annotations

import time
from typing import Any

from test_ros_executors import _node, _wait


def _ticks_in(window_s: float, min_period_s: float) -> int:
    """Callbacks of a 1 ms timer spun for ``window_s`` with ``min_period_s``."""
    from ins_common.ros.runner import spin_until_stopped
    from ins_common.ros.signals import StopSignals

    with _node("single", "wakeups") as (node, ex):
        ticks: list[float] = []
        node.create_timer(0.001, lambda: ticks.append(time.monotonic()))
        ex.add_node(node)
        end = time.monotonic() + window_s
        spin_until_stopped(ex, StopSignals("t"), lambda: time.monotonic() >= end, min_period_s)
        return len(ticks)


def test_min_period_bounds_the_callbacks_per_second() -> None:
    window, period = 0.6, 0.02
    paced = _ticks_in(window, period)
    free = _ticks_in(window, 0.0)
    # each loop turn runs at most one callback and then sleeps out the period
    assert 1 <= paced <= window / period + 2, paced
    assert free >= 3 * (window / period + 2), free  # the timer alone would run far more often


def test_publisher_without_event_handlers_still_warns_the_subscriber() -> None:
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from ins_common.ros.qos import no_publisher_events, reliable

    events: list[Any] = []
    with _node("single", "quiet_pub") as (node, ex):
        pub = node.create_publisher(String, "quiet_topic", reliable(10),
                                    event_callbacks=no_publisher_events())
        default = node.create_publisher(String, "other_topic", reliable(10))
        assert list(pub.event_handlers) == []
        assert len(list(default.event_handlers)) >= 1  # rclpy's defaults, for comparison
        wants_latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                   reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(String, "quiet_topic", lambda m: None, wants_latched,
                                 event_callbacks=SubscriptionEventCallbacks(
                                     incompatible_qos=events.append))
        ex.add_node(node)

        def spun() -> bool:
            ex.spin_once(timeout_sec=0.05)
            return bool(events)

        assert _wait(spun, 15.0), "the subscriber was never told of the incompatible QoS"
    assert events[0].total_count >= 1
