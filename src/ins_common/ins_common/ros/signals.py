"""Stop signals of every executable (pure: no rclpy, importable first thing in an entry point).

Two phases:

1. **Start-up** (:func:`exit_on_signals_while_starting`, the first call of every entry point,
   :mod:`ins_common.ros.entry`): while the program imports its modules (rclpy, numpy, numba:
   one to several seconds on a loaded machine) nothing is open yet, so SIGINT, SIGTERM or SIGHUP
   end the process at once with exit code 0 and no output — instead of Python's defaults (a
   ``KeyboardInterrupt`` traceback, or death by SIGTERM/SIGHUP). SIGINT counts also when it
   arrived ignored (a script's background job).
2. **Running** (:class:`StopSignals`, installed by :func:`ins_common.ros.runner.run_node` and by
   the ``ins`` subcommands that start rclpy or processes): a signal only *requests* a stop; the
   program then shuts down in order and exits 0. Installing it takes over from the start-up
   handler, so there is no moment without one.

Only a signal before the interpreter has run the entry point (its first few tens of ms) still
gets the default behaviour.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from types import FrameType
from typing import Any

__all__ = ["STOP_SIGNALS", "StartupSignals", "StopSignals", "end_startup_phase",
           "exit_on_signals_while_starting"]

#: The signals that stop every executable of the project cleanly.
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StartupSignals:
    """The start-up phase: a stop signal ends the process with exit code 0 (see the module)."""

    def __init__(self, signals: Sequence[int] = STOP_SIGNALS) -> None:
        self.signals = tuple(signals)
        self.original: dict[int, Any] = {}
        self.active = False

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        if self.active:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
            os._exit(0)  # nothing is open yet: no cleanup to do, nothing to print

    def install(self) -> StartupSignals:
        if threading.current_thread() is threading.main_thread():
            for s in self.signals:
                self.original[s] = signal.signal(s, self._handler)
            self.active = True
        return self

    def end(self) -> None:
        """Back to the dispositions the process started with (for a program that does not
        install :class:`StopSignals`)."""
        if not self.active:
            return
        self.active = False
        for s, old in self.original.items():
            if signal.getsignal(s) == self._handler:
                with contextlib.suppress(Exception):
                    signal.signal(s, old if old is not None else signal.SIG_DFL)


_startup: StartupSignals | None = None


def exit_on_signals_while_starting() -> StartupSignals:
    """Start the start-up phase (idempotent); call it before any heavy import."""
    global _startup
    if _startup is None or not _startup.active:
        _startup = StartupSignals().install()
    return _startup


def end_startup_phase() -> None:
    """End the start-up phase: the process's original dispositions come back."""
    if _startup is not None:
        _startup.end()


class StopSignals:
    """SIGINT/SIGTERM/SIGHUP as a stop request; a context manager that restores the old handlers.

    ``requested`` turns true at the first signal (``signum`` says which); ``wait(timeout)``
    sleeps until then. ``on_stop`` callbacks run in the main thread from the handler (keep them
    short: set flags, trigger events). With ``force_exit_s`` a watchdog thread ends the process
    with exit code 1 if it is still alive that long after the first signal. Installing it ends
    the start-up phase; :meth:`restore` then brings back the dispositions from before it.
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
        startup = _startup if _startup is not None and _startup.active else None
        for s in self.signals:
            old = signal.signal(s, self._handler)
            if startup is not None and s in startup.original:
                old = startup.original[s]  # restore() goes back to what the process had
            self._old[s] = old
        if startup is not None:
            startup.active = False  # its handler is replaced: the start-up phase is over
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
