"""ins_common.ros.take against the installed rclpy: a raw and a deserialising subscription give
every queued message, in order, then None; with the message info the recorder counts sequence
gaps and receive times from."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest


@contextmanager
def _pubsub(topic: str, raw: bool) -> Iterator[tuple[Any, Any]]:
    """A matched publisher and subscription of std_msgs/Int32 in a context of their own."""
    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import Int32

    from ins_common.ros.qos import reliable

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(topic, context=ctx)
    try:
        sub = node.create_subscription(Int32, topic, lambda _m: None, reliable(50), raw=raw)
        pub = node.create_publisher(Int32, topic, reliable(50))
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        yield pub, sub
    finally:
        node.destroy_node()
        ctx.try_shutdown()


def _drain(take: Callable[[Any], Any], sub: Any, n: int) -> list[Any]:
    got: list[Any] = []
    deadline = time.monotonic() + 10.0
    while len(got) < n and time.monotonic() < deadline:
        item = take(sub)
        if item is None:
            time.sleep(0.01)
            continue
        got.append(item)
    return got


@pytest.mark.parametrize("raw", [True, False])
def test_take_waiting_drains_the_queue_in_order(raw: bool) -> None:
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Int32

    from ins_common.ros.take import take_waiting

    with _pubsub("take_test", raw) as (pub, sub):
        for i in range(20):
            pub.publish(Int32(data=i))
        got = [deserialize_message(m, Int32).data if raw else m.data
               for m in _drain(take_waiting, sub, 20)]
        assert got == list(range(20))
        assert take_waiting(sub) is None


def test_take_waiting_with_info_gives_sequence_numbers_and_times() -> None:
    from std_msgs.msg import Int32

    from ins_common.ros.take import take_waiting_with_info

    with _pubsub("take_info_test", True) as (pub, sub):
        for i in range(10):
            pub.publish(Int32(data=i))
        got = _drain(take_waiting_with_info, sub, 10)
        assert len(got) == 10 and all(isinstance(d, bytes) for d, _ in got)
        seqs = [int(info["publication_sequence_number"]) for _, info in got]
        assert seqs == list(range(seqs[0], seqs[0] + 10))  # one per publish, no gap
        assert all(int(info["received_timestamp"]) > 0 for _, info in got)
        assert take_waiting_with_info(sub) is None
