"""The signal matrix (issue 12): every executable stops cleanly on SIGINT, SIGTERM and SIGHUP,
started in the foreground, in the background of a script (SIGINT arrives ignored) or signalled
as a process group: exit code 0, no traceback, a bag closed properly and readable by rosbags
without recovery, no process left behind.

Waits are bounded (a hang fails the test after ``STOP_TIMEOUT_S``); how fast the stop is
(the goal is 2 s) is measured by ``bench/bench_recorder.py`` (``reliability.stop_time``), not
asserted here.
"""

from __future__ import annotations

import os
import signal
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from proctools import MODES, handles_stop_signals, launch, marked_processes, sigmask, wait_until
from rosbags.highlevel import AnyReader

from harness import ProcessManager, repo_root
from ins_bag.reader import BagReader

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: A stop that takes longer than this is a hang (the goal is 2 s; see the module docstring).
STOP_TIMEOUT_S = 15.0
CASES = [(m, s) for m in MODES for s in SIGNALS]


def _ids(case: tuple[str, signal.Signals]) -> str:
    return f"{case[0]}-{case[1].name}"


def _exe(package: str, exe: str) -> str:
    return str(repo_root() / "ros2_ws" / "install" / package / "lib" / package / exe)


def _clean_output(text: str) -> None:
    for bad in ("Traceback", "RCLError", "never retrieved", "never awaited"):
        assert bad not in text, text[-3000:]


def _bag_readable(path: Path) -> dict[str, int]:
    """The bag is closed properly and rosbags reads every message of it; returns the counts."""
    with BagReader(path) as r:
        assert r.indexed and not r.problems, r.problems
        counts = r.message_counts()
    with AnyReader([path]) as ar:
        n = sum(1 for _ in ar.messages())
    assert n == sum(counts.values()) > 0
    return counts


@pytest.fixture(scope="module")
def publisher(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """A daq_node (simulated board, 500 Hz) for the recorder cases."""
    tmp = tmp_path_factory.mktemp("publisher")
    manager = ProcessManager(repo_root() / "ros2_ws" / "install", tmp / "logs")
    try:
        p = manager.start("ins_daq_driver", "daq_node",
                          ["--ros-args", "-p", "rate_hz:=500.0"], name="daq_node")
        assert wait_until(lambda: "source running" in p.output(), 30.0), p.output()
        yield
    finally:
        manager.stop_all()


def test_a_script_starts_background_jobs_with_sigint_ignored(tmp_path: Path) -> None:
    """The premise of the ``background`` mode: bash's ``CMD &`` ignores SIGINT in CMD."""
    import subprocess

    out = subprocess.run(["bash", "-c", "grep SigIgn /proc/self/status & wait"],
                         capture_output=True, text=True, timeout=10, check=True).stdout
    assert int(out.split()[1], 16) & (1 << (signal.SIGINT - 1))


def test_the_harness_starts_children_with_default_dispositions(procs: ProcessManager) -> None:
    """Even when this test run has SIGINT ignored (started by a script in the background),
    ``procs`` children start with it at its default; the ``background`` cases below start
    programs with SIGINT ignored on purpose."""
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        p = procs.start_cmd(["grep", "-E", "^Sig(Ign|Blk):", "/proc/self/status"], name="status")
    finally:
        signal.signal(signal.SIGINT, old)
    assert p.popen.wait(timeout=30) == 0
    masks = {ln.split(":")[0]: int(ln.split()[1], 16) for ln in p.output().splitlines()}
    for sig in SIGNALS:
        assert not masks["SigIgn"] & (1 << (sig - 1)), masks
        assert not masks["SigBlk"] & (1 << (sig - 1)), masks


@pytest.mark.integration
@pytest.mark.timeout(120)
@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_recorder_stops_cleanly(case: tuple[str, signal.Signals], publisher: None,
                                procs: ProcessManager, tmp_path: Path) -> None:
    mode, sig = case
    out = tmp_path / "run.mcap"
    prog = launch(procs, [_exe("ins_bringup", "ins"), "record", "-o", str(out),
                          "/imu/data_raw", "/imu/temperature"], mode, tmp_path, "recorder")
    assert wait_until(lambda: handles_stop_signals(prog.pid), 30.0), prog.proc.output()
    if mode == "background":
        assert sigmask(prog.pid, "SigIgn") & (1 << (signal.SIGINT - 1)) == 0  # re-enabled
    assert wait_until(lambda: "recording /imu/temperature" in prog.proc.output(), 30.0), \
        prog.proc.output()
    assert wait_until(lambda: out.is_file() and out.stat().st_size > 20_000, 30.0)
    prog.signal(sig)
    rc = prog.wait(STOP_TIMEOUT_S)
    text = prog.proc.output()
    assert rc == 0, text[-3000:]
    _clean_output(text)
    assert "ins record: wrote" in text and "; 0 lost" in text, text[-2000:]
    counts = _bag_readable(out)
    assert counts["/imu/data_raw"] > 0 and counts["/imu/temperature"] > 0


@pytest.mark.integration
@pytest.mark.timeout(60)
@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_node_stops_cleanly(case: tuple[str, signal.Signals], procs: ProcessManager,
                            tmp_path: Path) -> None:
    """Through ``run_node`` (every node): here daq_node at 2 kHz, signalled while publishing."""
    mode, sig = case
    prog = launch(procs, [_exe("ins_daq_driver", "daq_node"), "--ros-args",
                          "-p", "rate_hz:=2000.0"], mode, tmp_path, "daq_node")
    assert wait_until(lambda: "source running" in prog.proc.output(), 30.0), prog.proc.output()
    prog.signal(sig)
    rc = prog.wait(STOP_TIMEOUT_S)
    assert rc == 0, prog.proc.output()[-3000:]
    _clean_output(prog.proc.output())


@pytest.mark.integration
@pytest.mark.timeout(60)
@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_node_stopped_while_starting(sig: signal.Signals, procs: ProcessManager,
                                     tmp_path: Path) -> None:
    """A signal as soon as the handlers are in place (rcl init, node construction): exit 0,
    no RCLError."""
    prog = launch(procs, [_exe("ins_daq_driver", "daq_node"), "--ros-args",
                          "-p", "rate_hz:=2000.0"], "foreground", tmp_path, "daq_node")
    assert wait_until(lambda: handles_stop_signals(prog.pid), 30.0, step_s=0.005)
    prog.signal(sig)
    rc = prog.wait(STOP_TIMEOUT_S)
    assert rc == 0, prog.proc.output()[-3000:]
    _clean_output(prog.proc.output())


@pytest.fixture
def small_bag(tmp_path: Path) -> Path:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    from ins_bag.qos import OfferedQos
    from ins_bag.writer import BagWriter

    path = tmp_path / "play.mcap"
    with BagWriter(path) as w:
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos(depth=100)])
        for i in range(3000):  # 30 s at 100 Hz
            m = Imu()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(i * 10_000_000, 10**9)
            w.write("/imu/data_raw", serialize_message(m), 1_700_000_000 * 10**9 + i * 10**7)
    return path


@pytest.mark.integration
@pytest.mark.timeout(60)
@pytest.mark.parametrize("case", [("background", signal.SIGINT), ("foreground", signal.SIGTERM),
                                  ("group", signal.SIGHUP)], ids=_ids)
def test_player_stops_cleanly(case: tuple[str, signal.Signals], small_bag: Path,
                              procs: ProcessManager, tmp_path: Path) -> None:
    mode, sig = case
    prog = launch(procs, [_exe("ins_bringup", "ins"), "play", str(small_bag), "--delay", "0"],
                  mode, tmp_path, "player")
    assert wait_until(lambda: "ins play: playing" in prog.proc.output(), 30.0), \
        prog.proc.output()
    assert handles_stop_signals(prog.pid)
    prog.signal(sig)
    rc = prog.wait(STOP_TIMEOUT_S)
    assert rc == 0, prog.proc.output()[-3000:]
    _clean_output(prog.proc.output())
    assert "ins play: published" in prog.proc.output()


@pytest.mark.integration
@pytest.mark.timeout(120)
@pytest.mark.parametrize("case", [("background", signal.SIGINT), ("foreground", signal.SIGTERM),
                                  ("group", signal.SIGHUP)], ids=_ids)
def test_bringup_with_recorder_stops_cleanly(case: tuple[str, signal.Signals],
                                             procs: ProcessManager, tmp_path: Path) -> None:
    """The whole graph with ``--record``: every process exits 0, the bag is closed, no child
    of the bring-up is left (found by a marker in their environment)."""
    mode, sig = case
    marker = f"INS_TEST_MARK={uuid.uuid4().hex}"
    bag = tmp_path / "graph.mcap"
    prog = launch(procs, [_exe("ins_bringup", "ins"), "bringup", "--record", str(bag),
                          "--work-dir", str(tmp_path / "work")], mode, tmp_path, "bringup",
                  env=dict([marker.split("=", 1)]))
    log_dir = tmp_path / "work" / "logs"

    def logs() -> str:
        return "".join(f"--- {p.name}\n" + p.read_text(errors="replace")[-1500:]
                       for p in sorted(log_dir.glob("*.log")))

    try:
        assert wait_until(lambda: bag.is_file() and bag.stat().st_size > 50_000, 60.0), \
            prog.proc.output() + logs()
        prog.signal(sig)
        rc = prog.wait(STOP_TIMEOUT_S)
        text = prog.proc.output()
        assert rc == 0, text[-3000:] + logs()
        _clean_output(text)
        assert "did not stop cleanly" not in text, text
        counts = _bag_readable(bag)
        assert counts.get("/imu/data_raw", 0) > 0
        _clean_output(logs())
        # the recorder closed the bag itself and said what it lost (0 is a bench figure)
        assert "ins record: wrote" in logs()
    finally:
        left = marked_processes(marker)
        for pid in left:
            os.kill(pid, signal.SIGKILL)
    assert not left, f"processes left behind: {left}"


@pytest.mark.integration
@pytest.mark.timeout(60)
@pytest.mark.parametrize("case", [("foreground", signal.SIGINT), ("background", signal.SIGINT),
                                  ("foreground", signal.SIGTERM), ("group", signal.SIGHUP)],
                         ids=_ids)
def test_ins_stopped_while_loading(case: tuple[str, signal.Signals], procs: ProcessManager,
                                   tmp_path: Path) -> None:
    """A signal as soon as ``ins`` catches it (while rclpy and the subcommand load): exit 0,
    no traceback, and ``ins record`` either never created its file or closed it."""
    mode, sig = case
    out = tmp_path / "early.mcap"
    prog = launch(procs, [_exe("ins_bringup", "ins"), "record", "-o", str(out)], mode, tmp_path,
                  "recorder")
    assert wait_until(lambda: handles_stop_signals(prog.pid), 30.0, step_s=0.002)
    prog.signal(sig)
    rc = prog.wait(STOP_TIMEOUT_S)
    assert rc == 0, prog.proc.output()[-3000:]
    _clean_output(prog.proc.output())
    if out.exists():
        with BagReader(out) as r:
            assert r.indexed and not r.problems
