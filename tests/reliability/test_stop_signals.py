"""``StopSignals`` and the argument checks of ``ins_common.ros.runner`` in-process."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from ins_common.errors import ConfigError
from ins_common.ros.runner import STOP_SIGNALS, StopSignals, check_ros_args, rcl_error_line


@pytest.mark.parametrize("sig", STOP_SIGNALS, ids=lambda s: s.name)
def test_a_signal_requests_a_stop_and_the_old_handler_comes_back(sig: signal.Signals) -> None:
    before = signal.getsignal(sig)
    called: list[int] = []
    with StopSignals("test") as stop:
        stop.on_stop(lambda: called.append(1))
        assert not stop.requested
        os.kill(os.getpid(), sig)  # the handler runs before kill returns to Python code
        assert stop.wait(5.0) and stop.requested and stop.signum == sig
        os.kill(os.getpid(), sig)  # a second one is counted, nothing else
        assert stop.count == 2 and called == [1]
    assert signal.getsignal(sig) == before


def test_sigint_is_handled_even_when_it_was_ignored() -> None:
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with StopSignals("test") as stop:
            os.kill(os.getpid(), signal.SIGINT)
            assert stop.wait(5.0)
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN  # restored as it was
    finally:
        signal.signal(signal.SIGINT, old)


def test_on_stop_after_the_stop_runs_at_once() -> None:
    stop = StopSignals("test")
    stop.request()
    called: list[int] = []
    stop.on_stop(lambda: called.append(1))
    assert called == [1]


def test_ros_args_checks(tmp_path: Path) -> None:
    good = tmp_path / "good.yaml"
    good.write_text("/**:\n  ros__parameters:\n    rate_hz: 300.0\n")
    check_ros_args(["prog", "--ros-args", "--params-file", str(good), "-p", "a:=1",
                    "-p", "b:=''"])
    check_ros_args(["prog", "-p", "not-a-ros-arg"])  # outside --ros-args: not ours to judge
    for args, words in ((["-p", "frame_id:="], "frame_id:=''"),
                        (["-p", "frame_id"], "NAME:=VALUE"),
                        (["--params-file", str(tmp_path / "missing.yaml")], "missing.yaml"),
                        (["--params-file", str(good), "--param", ":=3"], "NAME:=VALUE"),
                        (["-r", "imu/data_raw"], "FROM:=TO"), (["--remap", ":=x"], "FROM:=TO")):
        with pytest.raises(ConfigError) as info:
            check_ros_args(["prog", "--ros-args", *args])
        assert words in str(info.value) and "\n" not in str(info.value)


def test_rcl_error_line() -> None:
    text = ("failed to initialize rcl: Couldn't parse remap rule: '-r x'. Error: error not set, "
            "at /project/src/rcl/arguments.c:352")
    assert rcl_error_line(RuntimeError(text)) == "Couldn't parse remap rule: '-r x'."
