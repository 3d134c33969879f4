"""Starting the INS node graph as separate processes (our stand-in for ``ros2 launch``).

There is no ``launch``/``ros2`` CLI on a pip-only ROS 2 install, so the bring-up starts each
executable of the installed workspace (``<prefix>/lib/<package>/<executable>``, where
``ros2 run`` looks) with ``--ros-args``: node name, namespace, parameter files and overrides.

Stopping is ordered and bounded: the nodes are stopped together, then the plain programs (the
recorder, started first) in reverse start order, so the recorder stops last and keeps
everything; each stage with SIGINT, then SIGTERM, then SIGKILL to the whole process group.
Every child runs in its own process group and gets SIGTERM from the kernel if this process dies
(``PR_SET_PDEATHSIG``), so no node outlives the bring-up, even after a SIGKILL of the launcher.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from ins_common.config import share_dir
from ins_common.errors import InsError

__all__ = ["Graph", "NodeProcess", "NodeSpec", "executable_path", "stop_process_group",
           "stop_process_groups"]

_PR_SET_PDEATHSIG = 1


def executable_path(package: str, executable: str) -> Path:
    """``<install prefix of package>/lib/<package>/<executable>`` (the ``ros2 run`` layout)."""
    prefix = share_dir(package).parent.parent
    path = prefix / "lib" / package / executable
    if not path.is_file():
        raise InsError(f"executable {package}/{executable} not found at {path}: build ros2_ws "
                       "(bash scripts/setup.sh)")
    return path


def stop_process_group(popen: subprocess.Popen[bytes], timeout_s: float = 10.0) -> int:
    """Stop a child started in its own process group and reap it; returns its exit code.

    SIGINT (a node's clean shutdown), then SIGTERM, then SIGKILL, each to the whole group, with
    bounded waits; whatever is left in the group afterwards (children of the child) is killed.
    """
    return stop_process_groups([popen], timeout_s)[0]


def stop_process_groups(popens: Sequence[subprocess.Popen[bytes]],
                        timeout_s: float = 10.0) -> list[int]:
    """:func:`stop_process_group` for several children at once (the waits overlap)."""
    for sig, wait in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 3.0),
                      (signal.SIGKILL, 3.0)):
        alive = [p for p in popens if p.poll() is None]
        if not alive:
            break
        for p in alive:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, sig)
        deadline = time.monotonic() + wait
        for p in alive:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
    codes = [p.wait() for p in popens]
    for p in popens:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(p.pid, signal.SIGKILL)
    return codes


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph."""

    package: str
    executable: str
    name: str
    namespace: str = ""
    params_files: tuple[Path, ...] = ()
    overrides: Mapping[str, str] = field(default_factory=dict)  # name -> ROS CLI value text
    args: tuple[str, ...] = ()  # program arguments before --ros-args
    is_node: bool = True  # False: a plain program (no --ros-args appended)

    def command(self) -> list[str]:
        cmd = [str(executable_path(self.package, self.executable)), *self.args]
        if self.is_node:
            cmd += ["--ros-args", "-r", f"__node:={self.name}"]
            if self.namespace:
                cmd += ["-r", f"__ns:=/{self.namespace.strip('/')}"]
            for f in self.params_files:
                cmd += ["--params-file", str(f)]
            for k, v in self.overrides.items():
                cmd += ["-p", f"{k}:={v}"]
        return cmd


#: A child is not signalled before it is this old: until its console script has reached
#: ``ins_common.ros.entry`` (which installs the stop handlers) a SIGINT is a KeyboardInterrupt
#: traceback in the wrapper's own imports (seen once in CI under load), s.
MIN_AGE_BEFORE_STOP_S = 1.0


@dataclass
class NodeProcess:
    spec: NodeSpec
    popen: subprocess.Popen[bytes]
    log_path: Path | None
    log: IO[bytes] | None = None
    started: float = field(default_factory=time.monotonic)

    @property
    def name(self) -> str:
        return self.spec.name

    def alive(self) -> bool:
        return self.popen.poll() is None


def _wait_until_old_enough(procs: Sequence[NodeProcess]) -> None:
    youngest = max(p.started for p in procs)
    left = youngest + MIN_AGE_BEFORE_STOP_S - time.monotonic()
    if left > 0 and any(p.alive() for p in procs):
        time.sleep(left)


class Graph:
    """A set of running processes, stopped in reverse order; usable as a context manager."""

    def __init__(self, log_dir: Path | None = None, env: Mapping[str, str] | None = None) -> None:
        self.log_dir = log_dir
        if log_dir is not None:
            log_dir.mkdir(parents=True, exist_ok=True)
        base = dict(os.environ if env is None else env)
        base.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        base.setdefault("PYTHONUNBUFFERED", "1")
        self.env = base
        self.procs: list[NodeProcess] = []
        self.exit_codes: dict[str, int] = {}
        #: From starting the sources to simulated t = 0 (set by the bring-up), s.
        self.start_delay_s = 0.0
        #: time.monotonic() of the first sample (set by the bring-up when it starts the sources)
        self.data_start = time.monotonic()

    def __enter__(self) -> Graph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()

    def start(self, spec: NodeSpec) -> NodeProcess:
        cmd = spec.command()
        log: IO[bytes] | None = None
        log_path: Path | None = None
        if self.log_dir is not None:
            log_path = self.log_dir / f"{spec.name}.log"
            log = log_path.open("wb")
        popen = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=log if log is not None else subprocess.DEVNULL,
            stderr=subprocess.STDOUT if log is not None else None,
            env=self.env,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        proc = NodeProcess(spec, popen, log_path, log)
        self.procs.append(proc)
        return proc

    def dead(self) -> list[NodeProcess]:
        """Processes that have exited (a node that died is a failure of the bring-up)."""
        return [p for p in self.procs if not p.alive()]

    def tail(self, proc: NodeProcess, lines: int = 5) -> str:
        if proc.log_path is None or not proc.log_path.exists():
            return ""
        if proc.log is not None:
            proc.log.flush()
        text = proc.log_path.read_text(errors="replace").strip().splitlines()
        return "\n".join(text[-lines:])

    @staticmethod
    def stop(proc: NodeProcess, timeout_s: float = 10.0) -> int:
        _wait_until_old_enough([proc])
        rc = stop_process_group(proc.popen, timeout_s)
        if proc.log is not None and not proc.log.closed:
            proc.log.close()
        return rc

    def stop_all(self, timeout_s: float = 10.0) -> dict[str, int]:
        """Stop the nodes together, then the plain programs in reverse start order."""
        codes: dict[str, int] = {}
        nodes = [p for p in self.procs if p.spec.is_node]
        stages = [nodes] + [[p] for p in reversed(self.procs) if not p.spec.is_node]
        for stage in stages:
            if not stage:
                continue
            _wait_until_old_enough(stage)
            rcs = stop_process_groups([p.popen for p in stage], timeout_s)
            for proc, rc in zip(stage, rcs, strict=True):
                codes[proc.name] = rc
                if proc.log is not None and not proc.log.closed:
                    proc.log.close()
        self.exit_codes.update(codes)
        return codes

    def wait_any_exit(self, seconds: float, poll_s: float = 0.1) -> NodeProcess | None:
        """Sleep up to ``seconds``; return early with the first process that exited."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            dead = self.dead()
            if dead:
                return dead[0]
            time.sleep(poll_s)
        return None


def override_text(value: object) -> str:
    """A Python value as ROS CLI parameter text (``-p name:=text``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, Sequence) and not isinstance(value, str):
        return "[" + ",".join(override_text(v) for v in value) + "]"
    return str(value)
