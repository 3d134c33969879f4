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
import re
import sys
import time
from collections.abc import Callable, Iterator, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import get_default_context

from ins_common.errors import ConfigError, InsError
from ins_common.ros.executors import events_blockers, make_executor, prepare_node, resolve_kind
from ins_common.ros.signals import STOP_SIGNALS, StopSignals

__all__ = ["STOP_SIGNALS", "StopSignals", "check_ros_args", "rcl_error_line", "ros_context",
           "run_node", "shutdown_executor", "spin_until_stopped"]

#: How often the main loop looks at the stop flag (a Python signal handler runs only between
#: bytecodes of the main thread, so the executor waits at most this long), s.
SPIN_PERIOD_S = 0.1


def rcl_error_line(exc: BaseException) -> str:
    """The useful part of an rcl error message, on one line."""
    text = " ".join(str(exc).split())
    text = text.removeprefix("failed to initialize rcl: ")
    text = re.sub(r",? at /\S+:\d+", "", text)
    text = text.replace(" Error: error not set", "").replace(". Error: error not set", "")
    return text.strip().rstrip(",")


def _check_params_file(path: str) -> None:
    import yaml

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


def _check_remap(flag: str, rule: str) -> None:
    src, sep, dst = rule.partition(":=")
    if not sep or not src or not dst:
        raise ConfigError(f"{flag} {rule!r}: expected FROM:=TO (e.g. imu/data_raw:=imu0)")


def _check_param(flag: str, rule: str) -> None:
    name, sep, value = rule.partition(":=")
    if not sep or not name or not value:
        raise ConfigError(f"{flag} {rule!r}: expected NAME:=VALUE (an empty string is "
                          f"written {name or 'NAME'}:=\'\')")


#: The ``--ros-args`` flags :func:`check_ros_args` looks at, with the check of their argument.
_ARG_CHECKS: dict[str, Callable[[str, str], None]] = {
    "--params-file": lambda _flag, path: _check_params_file(path),
    "-r": _check_remap, "--remap": _check_remap,
    "-p": _check_param, "--param": _check_param,
}


def check_ros_args(args: Sequence[str]) -> None:
    """The ``--ros-args`` mistakes rcl reports badly, as one :class:`ConfigError` line: a
    ``--params-file`` that is missing, not YAML or not a mapping, a ``-p`` rule without a value
    (rcl cannot parse ``-p name:=``; an empty string is ``-p "name:=''"``) and a ``-r`` rule
    without both sides."""
    inside = False
    it = iter(args)
    for a in it:
        if a in ("--ros-args", "--"):
            inside = a == "--ros-args"
        elif inside and a in _ARG_CHECKS:
            _ARG_CHECKS[a](a, next(it, ""))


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
                       done: Callable[[], bool] = lambda: False,
                       min_period_s: float = 0.0) -> None:
    """Spin ``executor`` until a stop is requested, ``done()`` or the context ends.

    ``min_period_s`` > 0: at most one callback per that period. For a node whose callbacks
    drain their subscription (the recorder), a message then no longer costs a wake-up of its
    own: what arrived meanwhile waits in the DDS queue and is taken in one go."""
    context = executor.context
    try:
        while not stop.requested and not done() and context.ok():
            t0 = time.monotonic()
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
            if min_period_s > 0.0 and (rest := min_period_s - (time.monotonic() - t0)) > 0:
                time.sleep(rest)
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


class _StopWhileStarting(BaseException):
    """Raised from the stop handler into a node's construction (not an error)."""


def _node_executor(node: Node, prog: str, kind: str | None, threads: int) -> Executor:
    python_kind = "single" if threads <= 1 else "multi"
    try:
        chosen = resolve_kind(kind or python_kind)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    if chosen == "events" and (blockers := events_blockers(node)):
        print(f"{prog}: warning: the EventsExecutor cannot run this node "
              f"({', '.join(blockers)}); using the {python_kind}-threaded executor",
              file=sys.stderr)
        chosen = python_kind
    return make_executor(chosen, threads=threads)


def run_node(
    factory: Callable[[], Node],
    prog: str,
    args: Sequence[str] | None = None,
    threads: int = 2,
    force_exit_s: float = 5.0,
    executor_kind: str | None = None,
) -> int:
    """Create the node with ``factory`` and spin it until a stop signal; returns the exit code.

    0 after SIGINT/SIGTERM/SIGHUP, the error's code (one line on stderr) for an
    :class:`InsError` or bad ROS arguments. A stop signal while ``factory`` still builds the node
    (loading a compiled loop, a geoid grid: seconds on a loaded machine) interrupts the
    construction (:class:`_StopWhileStarting`; the nodes' threads are daemons, the context is
    shut down), so the process does not wait for it to finish.

    ``executor_kind`` (:mod:`ins_common.ros.executors`; None: ``single`` for ``threads <= 1``,
    else ``multi`` with ``threads``): a node the EventsExecutor cannot run
    (:func:`~ins_common.ros.executors.events_blockers`) gets the Python executor instead, with
    one warning line.
    """
    stop = StopSignals(prog, force_exit_s=force_exit_s).install()
    node: Node | None = None
    executor: Executor | None = None
    code = 0
    building = [False]

    def interrupt_construction() -> None:
        if building[0]:
            building[0] = False
            raise _StopWhileStarting

    stop.on_stop(interrupt_construction)
    try:
        _init(list(args) if args is not None else sys.argv, None)
        if stop.requested:
            return 0
        building[0] = True
        try:
            node = factory()
        finally:
            building[0] = False
        executor = _node_executor(node, prog, executor_kind, threads)
        executor.add_node(node)
        prepare_node(executor, node)
        spin_until_stopped(executor, stop)
    except InsError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except (KeyboardInterrupt, _StopWhileStarting):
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
