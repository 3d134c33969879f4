"""Helpers of the reliability tests (and of bench/bench_recorder.py): starting a program in one
of the ways an operator does, knowing when it is ready for a signal, and signalling it.

Modes:

- ``foreground``: a direct child; the signal goes to its PID.
- ``background``: started as ``CMD &`` by a non-interactive bash script, which starts it with
  SIGINT (and SIGQUIT) *ignored*; the signal goes to its PID, the script waits for it and exits
  with its code.
- ``group``: the signal goes to the whole process group (``kill -SIG -PGID``, what a terminal's
  Ctrl-C, ``timeout --foreground`` or a supervisor killing a group do).
"""

from __future__ import annotations

import os
import shlex
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from harness import ManagedProcess, ProcessManager

__all__ = ["MODES", "Launched", "handles_stop_signals", "launch", "marked_processes",
           "sigmask", "wait_until"]

MODES = ("foreground", "background", "group")


def sigmask(pid: int, field: str) -> int:
    """A signal mask of /proc/PID/status (``SigIgn``, ``SigCgt``, ``SigBlk``); 0 if gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1], 16)
    except (OSError, ValueError):
        pass
    return 0


def handles_stop_signals(pid: int) -> bool:
    """Whether the process catches SIGINT, SIGTERM and SIGHUP (our StopSignals are in place;
    Python alone catches only SIGINT, and only when it did not start ignored)."""
    mask = sigmask(pid, "SigCgt")
    return all(mask & (1 << (s - 1)) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))


def wait_until(pred: Callable[[], bool], timeout_s: float, step_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step_s)
    return pred()


@dataclass
class Launched:
    """A started program: ``proc`` is what the manager reaps (the program, or its script)."""

    mode: str
    proc: ManagedProcess
    pid: int  # the program itself

    def signal(self, sig: int) -> None:
        if self.mode == "group":
            os.killpg(self.proc.pid, sig)  # the manager starts every process as a group leader
        else:
            os.kill(self.pid, sig)

    def wait(self, timeout_s: float) -> int | None:
        """Exit code of the program (through its script in background mode), None on timeout."""
        try:
            return self.proc.popen.wait(timeout=timeout_s)
        except Exception:
            return None


def launch(procs: ProcessManager, cmd: Sequence[str], mode: str, work: Path,
           name: str = "prog", env: dict[str, str] | None = None) -> Launched:
    """Start ``cmd`` in ``mode`` (see the module docstring)."""
    if mode not in MODES:
        raise ValueError(mode)
    if mode != "background":
        p = procs.start_cmd(list(cmd), env=env, name=name)
        return Launched(mode, p, p.pid)
    pidfile = work / f"{name}.{time.monotonic_ns()}.pid"
    script = f"{shlex.join(cmd)} & echo $! > {shlex.quote(str(pidfile))}; wait $!"
    p = procs.start_cmd(["bash", "-c", script], env=env, name=name)
    if not wait_until(lambda: pidfile.is_file() and pidfile.read_text().strip() != "", 20.0):
        raise RuntimeError(f"{name}: the script did not start it: {p.output()[-1000:]}")
    return Launched(mode, p, int(pidfile.read_text().strip()))


def marked_processes(marker: str) -> list[int]:
    """PIDs of live processes whose environment contains ``marker`` (``NAME=VALUE``)."""
    needle = marker.encode()
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            env = (d / "environ").read_bytes()
            state = next((ln for ln in (d / "status").read_text().splitlines()
                          if ln.startswith("State:")), "")
        except OSError:
            continue
        if needle in env.split(b"\0") and "zombie" not in state:
            found.append(int(d.name))
    return found
