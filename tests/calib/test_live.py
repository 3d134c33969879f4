"""The guided tumble (``ins calibrate accel --live``): the guide on a simulated tumble, and the
node fed over DDS in-process (loopback only, the test's own domain)."""

from __future__ import annotations

import numpy as np
import pytest
from calibdata import G, accel_truth, no_bias_wander, run_ins
from ins_calib.accel import fit_accel, lower_triangular_equivalent
from ins_calib.guide import TumbleGuide
from ins_calib.rest import group_orientations
from ins_calib.simbag import encode_imu, simulate

from ins_sim.trajectory import TUMBLE_POSES_DEG


def test_guide_takes_each_pose_once_and_prompts_the_next() -> None:
    rec = simulate("tumble", 174.0, 100.0, seed=1, board=no_bias_wander(),
                   min_internal_rate_hz=1000.0)
    guide = TumbleGuide(wanted=12, hold_s=5.0)
    lines: list[str] = []
    t = rec.t_ns * 1e-9
    for lo in range(0, len(t), 37):  # odd blocks: the result must not depend on them
        lines += guide.feed(t[lo:lo + 37], rec.accel_b_m_s2[lo:lo + 37],
                            rec.rate_b_rad_s[lo:lo + 37])
    assert guide.done and len(guide.taken) == 12
    took = [ln for ln in lines if "took orientation" in ln]
    assert len(took) == 12
    assert "next: put the board upside down (z down)" in took[0]
    assert took[-1].endswith("12/12 orientations: done")
    assert not any("already have" in ln for ln in lines)  # each pose taken once
    cal = fit_accel(group_orientations(guide.taken), G)
    K_true, b_true = accel_truth(rec)
    np.testing.assert_allclose(cal.bias_m_s2, b_true, atol=0.01)
    L = lower_triangular_equivalent(K_true)
    np.testing.assert_allclose(np.diag(cal.K) / np.diag(L), 1.0, atol=0.002)


def test_guide_says_when_the_board_moved_too_soon() -> None:
    rec = simulate("tumble", 60.0, 100.0, seed=2, min_internal_rate_hz=1000.0)
    guide = TumbleGuide(wanted=12, hold_s=12.0)  # longer than the poses are held (10 s)
    lines = guide.feed(rec.t_ns * 1e-9, rec.accel_b_m_s2, rec.rate_b_rad_s)
    assert len(guide.taken) == 0 and not guide.done
    assert any("moved before the hold was complete" in ln for ln in lines)


def test_live_node_over_dds(ros) -> None:  # type: ignore[no-untyped-def]
    from ins_calib.live_node import TumbleNode
    from sensor_msgs.msg import Imu

    # the six faces, held 7 s, at 50 Hz: the plumbing, not the fit, is under test here
    opts = {"tumble_poses_deg": TUMBLE_POSES_DEG[:6], "tumble_hold_s": 7.0, "rest_s": 7.0,
            "tumble_move_s": 2.0}
    rec = simulate("tumble", 7.0 + 5 * 9.0 + 7.0, 50.0, seed=3, min_internal_rate_hz=1000.0,
                   traj_opts=opts)
    said: list[str] = []
    guide = TumbleGuide(wanted=6, hold_s=5.0)
    node = ros.add(TumbleNode(guide, "imu/data_raw", say=said.append, period_s=0.05,
                              context=ros.context))
    pub_node = ros.node("tumble_source")
    pub = pub_node.create_publisher(Imu, "imu/data_raw", 3000)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
    datas = encode_imu(rec.t_ns, rec.accel_b_m_s2, rec.rate_b_rad_s)
    for lo in range(0, len(datas), 500):
        for d in datas[lo:lo + 500]:
            pub.publish(d)
        ros.spin_until(lambda lo=lo: node.samples >= min(lo + 500, len(datas)) - 500, 5.0)
    assert ros.spin_until(lambda: guide.done, 20.0), said[-3:]
    assert "listening on /imu/data_raw" in said[0]
    assert sum("took orientation" in s for s in said) == 6


def test_live_command_without_data_gives_one_line() -> None:
    code, out, err = run_ins(["calibrate", "accel", "--live", "--timeout", "1.5",
                              "--imu-topic", "/no_such/imu/data_raw"])
    assert code != 0 and err.count("\n") == 1, err
    assert "no IMU data arrived" in err and "Traceback" not in err + out
    code, _, err = run_ins(["calibrate", "accel"])
    assert code != 0 and "give a BAG" in err


@pytest.mark.integration
def test_ctrl_c_stops_the_live_tumble_with_one_line(procs) -> None:  # type: ignore[no-untyped-def]
    import re
    import signal
    import time

    p = procs.start("ins_bringup", "ins", ["calibrate", "accel", "--live", "--timeout", "60"])
    deadline = time.monotonic() + 20.0
    while "listening on" not in p.output() and time.monotonic() < deadline and p.running():
        time.sleep(0.1)
    assert "listening on /imu/data_raw" in p.output()
    p.popen.send_signal(signal.SIGINT)
    rc = p.popen.wait(timeout=15.0)
    out = p.output()
    assert rc != 0 and "Traceback" not in out, out
    assert re.search(r"error: stopped with 0 of 12 orientations \(no IMU data arrived", out)
