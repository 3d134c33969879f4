"""``ins bringup --record`` starts the sample clock only once the recorder and strapdown_node are
subscribed (issue 12): the bag begins with the simulated board's first sample, and the
navigation initialised on the same first sample (its first output comes exactly one
initialisation window after it), so ``ins replay`` of the bag sees what the live node saw.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
from proctools import launch, wait_until

from harness import ProcessManager, repo_root
from ins_bag.info import bag_info
from ins_bag.reader import BagReader
from ins_bag.writer import header_stamp_ns


@pytest.mark.integration
@pytest.mark.timeout(120)
def test_bag_and_navigation_start_at_the_first_sample(procs: ProcessManager,
                                                      tmp_path: Path) -> None:
    bag = tmp_path / "run.mcap"
    work = tmp_path / "work"
    ins = str(repo_root() / "ros2_ws" / "install" / "ins_bringup" / "lib" / "ins_bringup" / "ins")
    prog = launch(procs, [ins, "bringup", "--record", str(bag), "--no-gps", "--work-dir",
                          str(work)], "foreground", tmp_path, "bringup")
    nav_log = work / "logs" / "strapdown_node.log"

    def navigating() -> bool:  # initialised, and its first outputs are in the bag
        if not nav_log.is_file() or "initialised" not in nav_log.read_text(errors="replace"):
            return False
        try:
            counts = {t.topic: t.count for t in bag_info(bag).topics}
        except Exception:  # the recorder is in the middle of a chunk: look again
            return False
        return counts.get("/ins/odom", 0) > 0

    assert wait_until(navigating, 90.0, step_s=0.5), prog.proc.output()
    prog.signal(signal.SIGINT)
    assert prog.wait(30.0) == 0, prog.proc.output()
    with BagReader(bag) as r:
        daq = r.metadata["node_parameters:/daq_node"][0]
        nav = r.metadata["node_parameters:/strapdown_node"][0]
        imu = [header_stamp_ns(m.data) for m in r.messages(["/imu/data_raw"])]
        odom = [header_stamp_ns(m.data) for m in r.messages(["/ins/odom"])]
    rate = float(daq["rate_hz"])
    period_ns = 1e9 / rate
    sample0_ns = float(daq["sim_start_time_s"]) * 1e9  # daq_node stamps sample n at t0 + n/rate
    assert imu and odom
    assert abs(imu[0] - sample0_ns) < period_ns, (imu[0] - sample0_ns) / period_ns
    window_ns = float(nav["init_duration_s"]) * 1e9
    # the first output follows the initialisation window that began at the node's first sample
    lead = odom[0] - imu[0] - window_ns
    assert -0.5 * period_ns <= lead <= 1.5 * period_ns, lead / period_ns


@pytest.mark.integration
@pytest.mark.timeout(120)
def test_duration_counts_seconds_of_data_not_of_start_up(procs: ProcessManager,
                                                         tmp_path: Path) -> None:
    """``--duration 7`` is 7 s of samples in the bag and 2 s of navigation after the 5 s
    initialisation, however long the start-up took (it was counted from the command's start:
    beside two busy processes 4 of 20 bring-ups of 15 s never navigated)."""
    bag = tmp_path / "run.mcap"
    ins = str(repo_root() / "ros2_ws" / "install" / "ins_bringup" / "lib" / "ins_bringup" / "ins")
    prog = launch(procs, [ins, "bringup", "--record", str(bag), "--no-gps", "--duration", "7",
                          "--work-dir", str(tmp_path / "work")], "foreground", tmp_path,
                  "bringup")
    assert prog.wait(90.0) == 0, prog.proc.output()
    with BagReader(bag) as r:
        imu = [header_stamp_ns(m.data) for m in r.messages(["/imu/data_raw"])]
        odom = [header_stamp_ns(m.data) for m in r.messages(["/ins/odom"])]
    assert imu and (imu[-1] - imu[0]) / 1e9 >= 6.5, (imu[-1] - imu[0]) / 1e9 if imu else None
    assert odom and (odom[-1] - odom[0]) / 1e9 >= 1.5
