"""Helpers behind the fixtures of ``conftest.py`` (importable by tests and benchmarks)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ManagedProcess", "ProcessManager", "RosHarness", "repo_root",
           "with_default_signals", "workspace_env"]


#: Runs in the child before the program (``python -S``: no site, a few ms): SIGINT, SIGTERM and
#: SIGHUP at their default dispositions and no signal blocked, whatever this process has — a
#: test run started by a script in the background has SIGINT ignored, and a child inherits an
#: ignored signal through exec. (The ``background`` mode of tests/reliability starts programs
#: the other way on purpose, through ``bash -c 'CMD &'``.)
_DEFAULT_SIGNALS = (
    "import os, signal, sys\n"
    "for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):\n"
    "    signal.signal(s, signal.SIG_DFL)\n"
    "signal.pthread_sigmask(signal.SIG_SETMASK, [])\n"
    "os.execvp(sys.argv[1], sys.argv[1:])\n"
)


def with_default_signals(cmd: Sequence[str]) -> list[str]:
    """``cmd`` started with the stop signals at their default dispositions (see above)."""
    return [sys.executable, "-S", "-c", _DEFAULT_SIGNALS, *cmd]


def repo_root() -> Path:
    return Path(__file__).resolve().parent.parent


def workspace_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a subprocess: this one's, which must have scripts/env.sh sourced."""
    env = dict(os.environ)
    install = str(repo_root() / "ros2_ws" / "install")
    if install not in env.get("AMENT_PREFIX_PATH", ""):
        raise RuntimeError(
            "the workspace environment is not set: run the tests with bash scripts/test.sh "
            "(or source scripts/env.sh first)"
        )
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if extra:
        env.update(extra)
    return env


@dataclass
class ManagedProcess:
    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path
    _log: Any = field(repr=False, default=None)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def output(self) -> str:
        if self._log is not None and not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def running(self) -> bool:
        return self.popen.poll() is None


class ProcessManager:
    """Starts executables of the built workspace and guarantees they are stopped and reaped.

    Children start in their own session with SIGINT, SIGTERM and SIGHUP at their default
    dispositions (:func:`with_default_signals`), as from an interactive shell."""

    def __init__(self, install: Path, log_dir: Path) -> None:
        self.install = install
        self.log_dir = log_dir
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._procs: list[ManagedProcess] = []

    def executable(self, package: str, exe: str) -> Path:
        path = self.install / package / "lib" / package / exe
        if not path.is_file():
            raise RuntimeError(f"{path} is not built: run bash scripts/setup.sh")
        return path

    def start(
        self,
        package: str,
        exe: str,
        args: Sequence[str] = (),
        env: dict[str, str] | None = None,
        name: str | None = None,
    ) -> ManagedProcess:
        cmd = [str(self.executable(package, exe)), *args]
        return self.start_cmd(cmd, env=env, name=name or exe)

    def start_cmd(
        self, cmd: Sequence[str], env: dict[str, str] | None = None, name: str = "proc"
    ) -> ManagedProcess:
        log_path = self.log_dir / f"{name}-{len(self._procs)}.log"
        log = log_path.open("wb")
        popen = subprocess.Popen(
            with_default_signals(cmd),
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=workspace_env(env),
            start_new_session=True,
        )
        proc = ManagedProcess(name=name, popen=popen, log_path=log_path, _log=log)
        self._procs.append(proc)
        return proc

    def stop(self, proc: ManagedProcess, timeout_s: float = 10.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL to the process group we created; reaps it."""
        from ins_bringup.graph import stop_process_group

        rc = stop_process_group(proc.popen, timeout_s)
        if proc._log is not None and not proc._log.closed:
            proc._log.close()
        return rc

    def stop_all(self) -> None:
        for proc in reversed(self._procs):
            self.stop(proc)


class RosHarness:
    """An in-process rclpy context with its own executor for node-level tests."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self._nodes: list[Any] = []

    def node(self, name: str, **kwargs: Any) -> Any:
        import rclpy

        n = rclpy.create_node(name, context=self.context, **kwargs)
        self.add(n)
        return n

    def add(self, node: Any) -> Any:
        self._nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(
        self, predicate: Callable[[], bool], timeout_s: float, step_s: float = 0.05
    ) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=step_s)
        return predicate()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def close(self) -> None:
        for n in self._nodes:
            close = getattr(n, "close", None)
            if callable(close):
                close()
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()
