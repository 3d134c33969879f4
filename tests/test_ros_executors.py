"""ins_common.ros.executors against the installed rclpy: what the EventsExecutor does and does
not do (each limitation its module names is checked here, so an rclpy upgrade that lifts one
shows up), the coroutine-service adapter, the choice and its override, and the input
accounting of a one-argument callback that drains the rest with its info."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest


@contextmanager
def _node(kind: str, name: str) -> Iterator[tuple[Any, Any]]:
    """A node in a context of its own and an executor of ``kind`` for it (not spinning)."""
    import rclpy
    from rclpy.context import Context

    from ins_common.ros.executors import make_executor

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(name, context=ctx)
    ex = make_executor(kind, ctx, threads=1)
    try:
        yield node, ex
    finally:
        ex.shutdown(timeout_sec=2.0)
        node.destroy_node()
        ctx.try_shutdown()


def _wait(pred: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def test_kinds_and_the_environment_override(monkeypatch: pytest.MonkeyPatch) -> None:
    from ins_common.ros.executors import ENV_OVERRIDE, make_executor, resolve_kind

    monkeypatch.delenv(ENV_OVERRIDE, raising=False)
    assert resolve_kind("events") == "events"
    monkeypatch.setenv(ENV_OVERRIDE, "single")
    assert resolve_kind("events") == "single"
    monkeypatch.setenv(ENV_OVERRIDE, "fast")
    with pytest.raises(ValueError, match="INS_ROS_EXECUTOR='fast'"):
        resolve_kind("events")
    with pytest.raises(ValueError, match="expected one of events, single, multi"):
        make_executor("fast")


def test_events_executor_cannot_run_guard_conditions() -> None:
    """The limitation that keeps a node with a guard condition (the cockpit) on the Python
    executor (events_blockers); rclpy 7.1.5 raises on the first spin."""
    from ins_common.ros.executors import events_blockers

    with _node("events", "exec_guard") as (node, ex):
        assert events_blockers(node) == []
        node.create_guard_condition(lambda: None)
        assert events_blockers(node) == ["guard condition"]
        ex.add_node(node)
        with pytest.raises(RuntimeError, match="Guard conditions not supported"):
            ex.spin_once(timeout_sec=0.1)


_SERVER = """
import sys, time
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.context import Context
from rclpy.task import Future
from std_msgs.msg import Int32
from std_srvs.srv import Trigger
from ins_common.ros.executors import make_executor, prepare_node
from ins_common.ros.qos import reliable
ctx = Context(); rclpy.init(context=ctx)
node = rclpy.create_node("exec_server", context=ctx)
got, ticks = [], []
node.create_subscription(Int32, "exec_server/in", got.append, reliable(50), raw=True)
node.create_timer(0.02, lambda: ticks.append(time.monotonic()))
async def handler(req, resp):
    # as strapdown_node._sleep: a one-shot timer completes the future the coroutine awaits
    done = Future()
    def fire():
        timer.cancel()
        if not done.done():
            done.set_result(f"{len(got)} raw messages, {len(ticks)} ticks")
    timer = node.create_timer(0.05, fire, callback_group=group)
    try:
        await done
    finally:
        node.destroy_timer(timer)
    resp.success = all(isinstance(b, bytes) for b in got)
    resp.message = done.result()
    return resp
# reentrant, as strapdown_node's: a mutually exclusive group would keep the timer from firing
# while the service's coroutine is pending (the EventsExecutor ignores groups)
group = ReentrantCallbackGroup()
node.create_service(Trigger, "exec_server/report", handler, callback_group=group)
ex = make_executor(sys.argv[1], ctx, threads=1)
ex.add_node(node)
prepare_node(ex, node)
print("spinning", flush=True)
ex.spin_once(timeout_sec=0.1)
t = time.monotonic()
while time.monotonic() - t < 30:
    ex.spin_once(timeout_sec=0.1)
"""


@pytest.mark.parametrize("kind", ["events", "single"])
def test_one_argument_raw_callbacks_timers_and_a_coroutine_service(kind: str,
                                                                  tmp_path: Any) -> None:
    """A node on the executor in a process of its own (an in-process publisher deadlocks the
    EventsExecutor: the next test) gets raw messages through a one-argument callback, runs its
    timer, and answers a service whose callback is ``async def`` (strapdown_node's
    ins/initialize waits for the data as a coroutine) once its coroutine returns, after
    prepare_node."""
    import subprocess
    import sys

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Int32
    from std_srvs.srv import Trigger

    from harness import workspace_env
    from ins_common.ros.qos import reliable

    script = tmp_path / "server.py"
    script.write_text(_SERVER)
    proc = subprocess.Popen([sys.executable, str(script), kind], env=workspace_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    rclpy.init(context=ctx)
    peer = rclpy.create_node(f"exec_client_{kind}", context=ctx)
    try:
        pub = peer.create_publisher(Int32, "exec_server/in", reliable(50))
        cli = peer.create_client(Trigger, "exec_server/report")
        assert cli.wait_for_service(timeout_sec=20.0), "the server never came up"
        assert _wait(lambda: pub.get_subscription_count() == 1)
        for i in range(10):
            pub.publish(Int32(data=i))
        time.sleep(0.5)
        fut = cli.call_async(Trigger.Request())
        pex = SingleThreadedExecutor(context=ctx)
        pex.add_node(peer)
        pex.spin_until_future_complete(fut, timeout_sec=10.0)
        assert fut.done(), "the coroutine service never answered"
        res = fut.result()
        assert res.success, res.message
        assert res.message.startswith("10 raw messages, "), res.message
        assert int(res.message.split(", ")[1].split()[0]) >= 5, res.message
    finally:
        peer.destroy_node()
        ctx.try_shutdown()
        proc.kill()
        proc.communicate()


_DEADLOCK = """
import sys, threading, time
import rclpy
from rclpy.context import Context
from std_msgs.msg import Int32
from ins_common.ros.executors import make_executor
from ins_common.ros.qos import reliable
ctx = Context(); rclpy.init(context=ctx)
node = rclpy.create_node("exec_deadlock_sub", context=ctx)
got = []
node.create_subscription(Int32, "exec_deadlock", got.append, reliable(10), raw=True)
ex = make_executor(sys.argv[1], ctx, threads=1); ex.add_node(node)
threading.Thread(target=ex.spin, daemon=True).start()
ctx2 = Context(); rclpy.init(context=ctx2)
peer = rclpy.create_node("exec_deadlock_pub", context=ctx2)
pub = peer.create_publisher(Int32, "exec_deadlock", reliable(10))
while pub.get_subscription_count() < 1:
    time.sleep(0.01)
pub.publish(Int32(data=1))
t = time.monotonic()
while not got and time.monotonic() - t < 5:
    time.sleep(0.01)
print("delivered" if got else "lost", flush=True)
import os; os._exit(0)
"""


@pytest.mark.parametrize("kind", ["single", "events"])
def test_a_publish_from_another_thread_deadlocks_only_the_events_executor(
        kind: str, tmp_path: Any) -> None:
    """Why no shipped node defaults to the EventsExecutor (the module's list): a publisher on
    the main thread, a subscriber in the same process spun by the executor on a thread
    (from the executor's own timer it hangs too). rclpy
    7.1.5: the SingleThreadedExecutor delivers; with the EventsExecutor ``publish`` usually
    never returns (killed after 20 s), and when it does (seen once in a CI run under load) the
    message is not delivered within 5 s ("lost"). If this starts to deliver, the limitation is
    gone."""
    import subprocess
    import sys

    from harness import workspace_env

    script = tmp_path / "deadlock.py"
    script.write_text(_DEADLOCK)
    proc = subprocess.Popen([sys.executable, str(script), kind], env=workspace_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=20.0)
        hung = False
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        hung = True
    if kind == "single":
        assert not hung and "delivered" in out, out
    else:
        assert (hung or "lost" in out) and "delivered" not in out, out


def test_input_loss_counts_exactly_with_bare_first_messages() -> None:
    """One message per batch comes without its info (the one-argument callback), the rest with
    their sequence numbers: only the really missing numbers count as lost."""
    from ins_common.ros.take import InputLoss

    loss = InputLoss()
    # 5, 6, 10, 11 and 14..19 lost (10); each batch starts with the message the callback got
    batches = [[1, 2, 3], [4], [7, 8], [9, 12], [13], [20, 21], [22]]
    for batch in batches:
        loss.seen(None)  # the first of each batch: bare
        for seq in batch[1:]:
            loss.seen({"publication_sequence_number": seq})
    assert loss.gaps == 10
    # a bare message never invents a loss, however many come between numbered ones
    loss2 = InputLoss()
    for seq in range(1, 1001):
        loss2.seen({"publication_sequence_number": seq} if seq % 100 == 0 else None)
    assert loss2.gaps == 0
    # a gap whose next numbered message has not come yet is counted when it comes
    loss3 = InputLoss()
    for info in [{"publication_sequence_number": 1}, None, None]:  # 2, 3 bare; 4..9 lost
        loss3.seen(info)
    assert loss3.gaps == 0
    loss3.seen({"publication_sequence_number": 10})
    assert loss3.gaps == 6
