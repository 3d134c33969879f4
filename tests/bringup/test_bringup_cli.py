"""The user-facing commands of the bring-up, run as a user would: `ins bringup` (stopped with
Ctrl-C), `ins demo` through the README's scripts/demo.sh, and `ins report` on its bag. Every
process they start is gone afterwards."""

from __future__ import annotations

import os
import signal
import subprocess
import time
import uuid
from pathlib import Path

import pytest

from harness import ProcessManager, repo_root, workspace_env

pytestmark = pytest.mark.integration


def _processes_with(marker: str) -> list[int]:
    """PIDs whose environment carries ``marker`` (this test's children and theirs)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            env = (entry / "environ").read_bytes()
        except OSError:
            continue
        if marker.encode() in env:
            pids.append(int(entry.name))
    return pids


def _bag_info(bag: Path) -> str:
    ins = repo_root() / "ros2_ws" / "install" / "ins_bringup" / "lib" / "ins_bringup" / "ins"
    res = subprocess.run([str(ins), "info", str(bag)], capture_output=True, text=True,
                         env=workspace_env(), timeout=60)
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_bringup_stops_everything_on_ctrl_c(procs: ProcessManager, tmp_path: Path) -> None:
    marker = f"INS_TEST_MARK={uuid.uuid4().hex}"
    key, value = marker.split("=")
    bag = tmp_path / "run.mcap"
    ins = procs.executable("ins_bringup", "ins")
    proc = procs.start_cmd([str(ins), "bringup", "--record", str(bag), "--work-dir",
                            str(tmp_path / "work")], env={key: value}, name="bringup")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and "started" not in proc.output() \
            and "Ctrl-C stops" not in proc.output():
        time.sleep(0.2)
    # initialisation (5 s) and some navigation, with a GPS fix recorded: by condition
    from ins_bag.info import bag_info

    nav_log = tmp_path / "work" / "logs" / "strapdown_node.log"

    def navigating_with_gps() -> bool:
        if not nav_log.is_file() or "initialised" not in nav_log.read_text(errors="replace"):
            return False
        try:
            counts = {t.topic: t.count for t in bag_info(bag).topics}
        except Exception:  # the recorder is in the middle of a chunk: look again
            return False
        return counts.get("/gps/fix", 0) > 0 and counts.get("/ins/odom", 0) > 0

    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and not navigating_with_gps():
        time.sleep(0.5)
    children = _processes_with(marker)
    assert len(children) >= 5, proc.output()  # ins + recorder + 3 nodes
    os.kill(proc.pid, signal.SIGINT)  # what Ctrl-C sends to the foreground process
    assert proc.popen.wait(timeout=40) == 0, proc.output()
    deadline = time.monotonic() + 5
    while _processes_with(marker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_with(marker) == [], "processes outlived ins bringup"
    info = _bag_info(bag)
    assert "closed properly" in info
    for topic in ("/imu/data_raw", "/imu/temperature", "/gps/fix", "/ins/odom", "sim/truth"):
        assert topic in info, info


def test_demo_script_makes_bag_table_and_plot(tmp_path: Path) -> None:
    marker = f"INS_TEST_MARK={uuid.uuid4().hex}"
    key, value = marker.split("=")
    out = tmp_path / "demo"
    env = workspace_env({key: value})
    res = subprocess.run(
        ["bash", str(repo_root() / "scripts" / "demo.sh"), "--duration", "32", "--output",
         str(out)],
        capture_output=True, text=True, env=env, timeout=240, cwd=tmp_path,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert _processes_with(marker) == []
    text = res.stdout
    assert "Horizontal attitude (tilt error)" in text and "30 s" in text
    assert (out / "run.mcap").is_file() and (out / "run.png").stat().st_size > 10_000
    assert "closed properly" in _bag_info(out / "run.mcap")
    # The same report again, from the bag alone.
    ins = repo_root() / "ros2_ws" / "install" / "ins_bringup" / "lib" / "ins_bringup" / "ins"
    rep = subprocess.run([str(ins), "report", str(out / "run.mcap"), "-o",
                          str(tmp_path / "again.png")], capture_output=True, text=True,
                         env=workspace_env(), timeout=120)
    assert rep.returncode == 0, rep.stderr
    assert "simulated truth" in rep.stdout and (tmp_path / "again.png").is_file()


def test_report_on_a_missing_bag_is_one_line(tmp_path: Path) -> None:
    ins = repo_root() / "ros2_ws" / "install" / "ins_bringup" / "lib" / "ins_bringup" / "ins"
    res = subprocess.run([str(ins), "report", str(tmp_path / "nope.mcap")],
                         capture_output=True, text=True, env=workspace_env(), timeout=60)
    assert res.returncode != 0
    assert res.stderr.strip().count("\n") == 0 and "no such bag" in res.stderr


def test_bringup_rejects_bad_options(tmp_path: Path) -> None:
    ins = repo_root() / "ros2_ws" / "install" / "ins_bringup" / "lib" / "ins_bringup" / "ins"
    for args, text in ((["--param", "nonode.x=1"], "NODE.NAME=VALUE"),
                       (["--hardware"], "--port"),
                       (["--name", "daq_node"], "KEY=VALUE")):
        res = subprocess.run([str(ins), "bringup", *args, "--work-dir", str(tmp_path)],
                             capture_output=True, text=True, env=workspace_env(), timeout=60)
        assert res.returncode == 2, (args, res.stderr)
        assert text in res.stderr and "Traceback" not in res.stderr


def test_hardware_bringup_without_ni_driver_fails_clearly(tmp_path: Path) -> None:
    """On this machine there is no NI-DAQmx driver: the bring-up stops everything and says so."""
    marker = f"INS_TEST_MARK={uuid.uuid4().hex}"
    key, value = marker.split("=")
    ins = repo_root() / "ros2_ws" / "install" / "ins_bringup" / "lib" / "ins_bringup" / "ins"
    res = subprocess.run([str(ins), "bringup", "--hardware", "--port", str(tmp_path / "tty"),
                          "--work-dir", str(tmp_path), "--duration", "30"],
                         capture_output=True, text=True, env=workspace_env({key: value}),
                         timeout=90)
    assert res.returncode == 1
    assert "NI-DAQmx driver not found" in res.stderr and "Traceback" not in res.stderr
    assert _processes_with(marker) == []
