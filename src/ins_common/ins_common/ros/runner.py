"""Running a node as a process: init, spin, clean shutdown, one-line errors.

``run_node(factory)`` is what every console script calls. User-facing errors
(:class:`ins_common.errors.InsError`) are printed as one line on stderr and the process exits
with the error's code; SIGINT and SIGTERM shut the node down cleanly with exit code 0.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node

from ins_common.errors import InsError

__all__ = ["run_node"]


def run_node(
    factory: Callable[[], Node],
    prog: str,
    args: Sequence[str] | None = None,
    threads: int = 2,
) -> int:
    """Create the node with ``factory`` and spin it until shutdown; returns the exit code."""
    rclpy.init(args=list(args) if args is not None else sys.argv)
    node: Node | None = None
    code = 0
    try:
        node = factory()
        executor: Executor = (SingleThreadedExecutor() if threads <= 1
                              else MultiThreadedExecutor(num_threads=threads))
        executor.add_node(node)
        try:
            executor.spin()
        finally:
            executor.shutdown(timeout_sec=1.0)
    except InsError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
