"""Running an rclpy program as a process: init, spin, a clean stop on any signal, one-line errors.

Every executable of the project stops the same way (the nodes through :func:`run_node`;
``ins record``, ``ins play``, ``ins bringup`` and ``ins demo`` through :class:`StopSignals` and
:func:`ros_context`):

- SIGINT, SIGTERM and SIGHUP only *request* a stop (:class:`StopSignals`): the handler sets a
  flag, the main loop sees it within one spin period (0.1 s) and the program then shuts down in
  order — executor, the node's ``close()`` (files, devices, threads), ``destroy_node``, the
  context — and exits 0. SIGINT is handled even when it arrived ignored (a script's background
  job inherits SIGINT as ignored), so ``kill -INT`` always works.
- rclpy's own signal handlers are not installed (``SignalHandlerOptions.NO``): they shut the
  context down from the signal handler while timers and threads still publish, which is where
  ``RCLError: ... context is not valid`` tracebacks came from. The context stays valid until
  everything that uses it has stopped.
- A stop that does not finish within ``force_exit_s`` (a stuck thread or device) ends the
  process with exit code 1 and one line, so a signal never leaves a hung process.
- User errors (:class:`ins_common.errors.InsError`) and bad ROS arguments (an unreadable or
  malformed ``--params-file``, an unparsable ``-p`` rule) are one line on stderr with a non-zero
  exit code, never a traceback.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from types import FrameType
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import get_default_context

from ins_common.errors import ConfigError, InsError

__all__ = ["STOP_SIGNALS", "StopSignals", "check_ros_args", "rcl_error_line", "ros_context",
           "run_node", "shutdown_executor", "spin_until_stopped"]

#: The signals that stop every executable of the project cleanly.
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

#: How often the main loop looks at the stop flag (a Python signal handler runs only between
#: bytecodes of the main thread, so the executor waits at most this long), s.
SPIN_PERIOD_S = 0.1


class StopSignals:
    """SIGINT/SIGTERM/SIGHUP as a stop request; a context manager that restores the old handlers.

    ``requested`` turns true at the first signal (``signum`` says which); ``wait(timeout)``
    sleeps until then. ``on_stop`` callbacks run in the main thread from the handler (keep them
    short: set flags, trigger events). With ``force_exit_s`` a watchdog thread ends the process
    with exit code 1 if it is still alive that long after the first signal.
    """

    def __init__(self, prog: str = "", force_exit_s: float | None = None,
                 signals: Sequence[int] = STOP_SIGNALS) -> None:
        self.prog = prog or os.path.basename(sys.argv[0] or "ins")
        self.force_exit_s = force_exit_s
        self.signals = tuple(signals)
        self.signum: int | None = None
        self.count = 0
        self._event = threading.Event()
        self._old: dict[int, Any] = {}
        self._callbacks: list[Callable[[], None]] = []

    @property
    def requested(self) -> bool:
        return self._event.is_set()

    def on_stop(self, callback: Callable[[], None]) -> None:
        self._callbacks.append(callback)
        if self.requested:
            callback()

    def wait(self, timeout_s: float | None = None) -> bool:
        return self._event.wait(timeout_s)

    def request(self, signum: int = 0) -> None:
        """Request the stop as a signal would (also usable from code)."""
        self.count += 1
        if self._event.is_set():
            return
        self.signum = signum
        self._event.set()
        if self.force_exit_s is not None:
            threading.Thread(target=self._watchdog, name="stop-watchdog", daemon=True).start()
        for cb in list(self._callbacks):
            with contextlib.suppress(Exception):
                cb()

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        self.request(signum)

    def _watchdog(self) -> None:  # pragma: no cover - only runs when a shutdown hangs
        assert self.force_exit_s is not None
        time.sleep(self.force_exit_s)
        name = signal.Signals(self.signum).name if self.signum else "stop"
        os.write(2, f"{self.prog}: error: did not stop within {self.force_exit_s:g} s of "
                    f"{name}; exiting\n".encode())
        os._exit(1)

    def install(self) -> StopSignals:
        if threading.current_thread() is not threading.main_thread():
            return self  # signal handlers can only be set from the main thread
        for s in self.signals:
            self._old[s] = signal.signal(s, self._handler)
        return self

    def restore(self) -> None:
        for s, old in self._old.items():
            with contextlib.suppress(Exception):
                signal.signal(s, old if old is not None else signal.SIG_DFL)
        self._old.clear()

    def __enter__(self) -> StopSignals:
        return self.install()

    def __exit__(self, *exc: object) -> None:
        self.restore()



def rcl_error_line(exc: BaseException) -> str:
    """The useful part of an rcl error message, on one line."""
    text = " ".join(str(exc).split())
    text = text.removeprefix("failed to initialize rcl: ")
    text = re.sub(r",? at /\S+:\d+", "", text)
    text = text.replace(" Error: error not set", "").replace(". Error: error not set", "")
    return text.strip().rstrip(",")


def check_ros_args(args: Sequence[str]) -> None:
    """The ``--ros-args`` mistakes rcl reports badly, as one :class:`ConfigError` line: a
    ``--params-file`` that is missing, not YAML or not a mapping, a ``-p`` rule without a value
    (rcl cannot parse ``-p name:=``; an empty string is ``-p "name:=''"``) and a ``-r`` rule
    without both sides."""
    import yaml

    inside = False
    it = iter(args)
    for a in it:
        if a == "--ros-args":
            inside = True
        elif a == "--":
            inside = False
        elif inside and a == "--params-file":
            path = next(it, "")
            try:
                with open(path, encoding="utf-8") as fh:
                    data = yaml.safe_load(fh)
            except OSError as exc:
                raise ConfigError(f"--params-file {path!r}: {exc.strerror or exc}") from None
            except yaml.YAMLError as exc:
                raise ConfigError(f"--params-file {path}: not valid YAML: "
                                  f"{' '.join(str(exc).split())}") from None
            if not isinstance(data, dict):
                raise ConfigError(f"--params-file {path}: expected a mapping of node names to "
                                  "ros__parameters")
        elif inside and a in ("-r", "--remap"):
            rule = next(it, "")
            src, sep, dst = rule.partition(":=")
            if not sep or not src or not dst:
                raise ConfigError(f"{a} {rule!r}: expected FROM:=TO (e.g. imu/data_raw:=imu0)")
        elif inside and a in ("-p", "--param"):
            rule = next(it, "")
            name, sep, value = rule.partition(":=")
            if not sep or not name or not value:
                raise ConfigError(f"{a} {rule!r}: expected NAME:=VALUE (an empty string is "
                                  f"written {name or 'NAME'}:=\'\')")


def _init(args: Sequence[str] | None, context: Context | None) -> None:
    from rclpy._rclpy_pybind11 import RCLError

    if args is not None:
        check_ros_args(args)
    try:
        rclpy.init(args=list(args) if args is not None else None, context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        raise ConfigError(f"bad ROS arguments: {rcl_error_line(exc)}") from None


@contextlib.contextmanager
def ros_context(args: Sequence[str] | None = None) -> Iterator[Context]:
    """A fresh initialised rclpy context (no rclpy signal handlers), shut down on exit.

    Bad ROS arguments raise :class:`ConfigError` with one line."""
    context = Context()
    _init(args, context)
    try:
        yield context
    finally:
        context.try_shutdown()


def spin_until_stopped(executor: Executor, stop: StopSignals,
                       done: Callable[[], bool] = lambda: False) -> None:
    """Spin ``executor`` until a stop is requested, ``done()`` or the context ends."""
    context = executor.context
    try:
        while not stop.requested and not done() and context.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    except ExternalShutdownException:
        pass


def shutdown_executor(executor: Executor, timeout_s: float = 1.0) -> None:
    """Stop ``executor`` and let the callbacks it already handed out finish.

    A MultiThreadedExecutor's pool may still hold handlers taken before the stop; they must run
    (or fail) before the node is destroyed, else they fail later on a destroyed entity."""
    executor.shutdown(timeout_sec=timeout_s)
    pool = getattr(executor, "_executor", None)  # MultiThreadedExecutor's ThreadPoolExecutor
    if pool is not None:
        pool.shutdown(wait=True)
    for task in getattr(executor, "_futures", []):
        if task.done():
            with contextlib.suppress(Exception):
                task.result()  # a failure of a last callback is not a shutdown error


def _quiet(what: str, prog: str, fn: Callable[[], object]) -> None:
    """Run one teardown step; a failure is one line, never a traceback or a skipped step."""
    try:
        fn()
    except Exception as exc:  # a shutdown race must not hide the rest of the teardown
        first = (str(exc).splitlines() or [""])[0]
        print(f"{prog}: warning: {what}: {type(exc).__name__}: {first}", file=sys.stderr)


def run_node(
    factory: Callable[[], Node],
    prog: str,
    args: Sequence[str] | None = None,
    threads: int = 2,
    force_exit_s: float = 5.0,
) -> int:
    """Create the node with ``factory`` and spin it until a stop signal; returns the exit code.

    0 after SIGINT/SIGTERM/SIGHUP, the error's code (one line on stderr) for an
    :class:`InsError` or bad ROS arguments.
    """
    stop = StopSignals(prog, force_exit_s=force_exit_s).install()
    node: Node | None = None
    executor: Executor | None = None
    code = 0
    try:
        _init(list(args) if args is not None else sys.argv, None)
        if stop.requested:
            return 0
        node = factory()
        executor = (SingleThreadedExecutor() if threads <= 1
                    else MultiThreadedExecutor(num_threads=threads))
        executor.add_node(node)
        spin_until_stopped(executor, stop)
    except InsError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except KeyboardInterrupt:  # only before the handlers were installed
        code = 0
    finally:
        if executor is not None:
            _quiet("executor shutdown", prog, lambda: shutdown_executor(executor))
        if node is not None:
            n = node
            close = getattr(n, "close", None)
            if callable(close):
                _quiet("close", prog, close)
            _quiet("destroy_node", prog, n.destroy_node)
        _quiet("rclpy shutdown", prog, lambda: get_default_context().try_shutdown())
        stop.restore()
    return code
