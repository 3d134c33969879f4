"""ins_common.ros.take against the installed rclpy: a raw and a deserialising subscription give
every queued message, in order, then None."""

from __future__ import annotations

import time

import pytest


@pytest.mark.parametrize("raw", [True, False])
def test_take_waiting_drains_the_queue_in_order(raw: bool) -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Int32

    from ins_common.ros.qos import reliable
    from ins_common.ros.take import take_waiting

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("take_test", context=ctx)
    try:
        sub = node.create_subscription(Int32, "take_test", lambda _m: None, reliable(50),
                                       raw=raw)
        pub = node.create_publisher(Int32, "take_test", reliable(50))
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        for i in range(20):
            pub.publish(Int32(data=i))
        got: list[int] = []
        deadline = time.monotonic() + 10.0
        while len(got) < 20 and time.monotonic() < deadline:
            m = take_waiting(sub)
            if m is None:
                time.sleep(0.01)
                continue
            got.append(deserialize_message(m, Int32).data if raw else m.data)
        assert got == list(range(20))
        assert take_waiting(sub) is None
    finally:
        node.destroy_node()
        ctx.try_shutdown()
