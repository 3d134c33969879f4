"""Bad input is one clear line and a non-zero exit, never a traceback (issue 12), and a command
that fails before writing data leaves no file behind.

In-process where the error comes before ROS starts (``ins`` dispatch with ``cli.main``), as a
process where rcl parses the arguments (the nodes).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from harness import ProcessManager, repo_root, workspace_env
from ins_bringup import cli


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _ins(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = cli.main(list(argv))
    return code, capsys.readouterr().err


MALFORMED = {
    "one_byte": b"\x00",
    "garbage": np.random.default_rng(12).bytes(5000),
    "magic_only": b"\x89MCAP0\r\n",
    "header_cut": b"\x89MCAP0\r\n\x01\xff\xff\x00\x00",
}


@pytest.mark.parametrize("command", ["report", "info", "play", "recover"])
@pytest.mark.parametrize("kind", sorted(MALFORMED))
def test_malformed_bags_are_one_line(command: str, kind: str, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / f"{kind}.mcap"
    bag.write_bytes(MALFORMED[kind])
    extra = ["-o", str(tmp_path / "fixed.mcap")] if command == "recover" else []
    code, err = _ins(capsys, command, str(bag), *extra)
    assert code != 0
    line = _one_line(err)
    assert line.startswith(f"ins {command}: error:") and str(bag) in line
    assert not (tmp_path / "fixed.mcap").exists()


def test_report_with_an_unwritable_plot(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "run.mcap"
    bag.write_bytes(b"\x00")
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("x")
    code, err = _ins(capsys, "report", str(bag), "-o", str(not_a_dir / "plot.png"))
    assert code != 0
    assert "cannot write the plot" in _one_line(err)  # checked before the bag is read
    code, err = _ins(capsys, "report", str(bag), "-o", str(tmp_path))
    assert code != 0 and "is a directory" in _one_line(err)


@pytest.mark.parametrize("args", [["--max-duration", "-1"], ["--max-duration", "nan"],
                                  ["--split-size", "-5"], ["--flush-period", "0"],
                                  ["--chunk-size", "0"], ["--diagnostics-period", "-1"]])
def test_record_refuses_bad_numbers(args: list[str], tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.mcap"
    code, err = _ins(capsys, "record", "-o", str(out), *args)
    assert code == 2
    assert args[0] in _one_line(err)
    assert not out.exists()


@pytest.mark.parametrize("spec", ["/x=bad/Type", "/x=sensor_msgs/msg/NoSuchType", "/x=",
                                  "nonsense"])
def test_record_with_a_bad_type_leaves_no_file(spec: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.mcap"
    code, err = _ins(capsys, "record", "-o", str(out), "--type", spec)
    assert code == 2
    assert "--type" in _one_line(err)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_info_into_a_closed_pipe_is_quiet(tmp_path: Path) -> None:
    """``ins info BAG | head``: the reader goes away; no BrokenPipeError traceback."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from ins_bag.writer import BagWriter

    bag = tmp_path / "many.mcap"
    with BagWriter(bag) as w:
        for k in range(300):  # a long topic list: more than a pipe takes at once
            w.add_channel(f"/topic_{k:03d}_" + "x" * 200, "std_msgs/msg/String")
            w.write(f"/topic_{k:03d}_" + "x" * 200, serialize_message(String(data="a")), k)
    exe = repo_root() / "ros2_ws" / "install" / "ins_bringup" / "lib" / "ins_bringup" / "ins"
    r, w_fd = os.pipe()
    os.close(r)
    try:
        res = subprocess.run([str(exe), "info", str(bag)], stdout=w_fd, stderr=subprocess.PIPE,
                             text=True, timeout=60, env=workspace_env())
    finally:
        os.close(w_fd)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "BrokenPipe" not in res.stderr, res.stderr


@pytest.mark.integration
@pytest.mark.timeout(120)
@pytest.mark.parametrize(("exe", "args", "words"), [
    ("daq_node", ["-p", "frame_id:="], "frame_id"),
    ("daq_node", ["-p", "frame_id:=''"], "frame_id"),
    ("daq_node", ["--params-file", "/nonexistent/params.yaml"], "/nonexistent/params.yaml"),
    ("daq_node", ["--params-file", "GARBAGE"], "not valid YAML"),
    ("daq_node", ["--params-file", "LIST"], "mapping"),
    ("daq_node", ["-p", "rate_hzz:=300.0"], "unknown parameter rate_hzz"),
    ("daq_node", ["-p", "rate_hzz:=300.0", "-p", "sim_sed:=3"], "rate_hzz, sim_sed"),
    ("gps_node", ["-p", "port:=''"], "port"),
    ("gps_node", ["-p", "port:="], "port"),
    ("gps_node", ["-p", "bauds:=9600"], "unknown parameter bauds"),
])
def test_node_arguments_are_one_line_errors(exe: str, args: list[str], words: str,
                                            procs: ProcessManager, tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.yaml"
    garbage.write_text("daq_node: [ros__parameters: {rate_hz: 1\n")
    as_list = tmp_path / "list.yaml"
    as_list.write_text("- 1\n- 2\n")
    args = [str(garbage) if a == "GARBAGE" else str(as_list) if a == "LIST" else a
            for a in args]
    package = {"daq_node": "ins_daq_driver", "gps_node": "ins_gps_bridge"}[exe]
    proc = procs.start(package, exe, ["--ros-args", *args])
    rc = proc.popen.wait(timeout=60)
    out = proc.output()
    assert rc != 0
    line = _one_line(out)
    assert line.startswith(f"{exe}: error:") and words in line, out


@pytest.mark.parametrize("text", ["a: [\n", "- 1\n"])
def test_bringup_with_a_garbage_params_file(text: str, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    code, err = _ins(capsys, "bringup", "--params-file", f"daq_node={bad}", "--work-dir",
                     str(tmp_path / "work"))
    assert code == 2
    assert str(bad) in _one_line(err)
    assert not (tmp_path / "work").exists()  # refused before anything started
