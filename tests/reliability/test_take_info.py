"""ins_common.ros.take.take_waiting_with_info against the installed rclpy: the message info the
recorder counts sequence gaps and receive times from."""

from __future__ import annotations

import time


def test_take_waiting_with_info_gives_sequence_numbers_and_times() -> None:
    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import Int32

    from ins_common.ros.qos import reliable
    from ins_common.ros.take import take_waiting_with_info

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("take_info_test", context=ctx)
    try:
        sub = node.create_subscription(Int32, "take_info_test", lambda _m: None, reliable(50),
                                       raw=True)
        pub = node.create_publisher(Int32, "take_info_test", reliable(50))
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        for i in range(10):
            pub.publish(Int32(data=i))
        got: list[tuple[bytes, dict[str, object]]] = []
        deadline = time.monotonic() + 10.0
        while len(got) < 10 and time.monotonic() < deadline:
            item = take_waiting_with_info(sub)
            if item is None:
                time.sleep(0.01)
                continue
            got.append(item)
        assert len(got) == 10 and all(isinstance(d, bytes) for d, _ in got)
        seqs = [int(info["publication_sequence_number"]) for _, info in got]  # type: ignore[call-overload]
        assert seqs == list(range(seqs[0], seqs[0] + 10))  # one per publish, no gap
        assert all(int(info["received_timestamp"]) > 0 for _, info in got)  # type: ignore[call-overload]
        assert take_waiting_with_info(sub) is None
    finally:
        node.destroy_node()
        ctx.try_shutdown()
