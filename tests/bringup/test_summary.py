"""The paper-style drift summary and the report's conversions, on cases with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ins_bringup.report import quat_to_paper_euler
from ins_bringup.summary import RunData, drift_rows, format_table, tilt_error_rad
from ins_sim.trajectory import euler_to_quat_nb


def test_tilt_error_of_pure_bank_and_pitch() -> None:
    est = np.radians([[1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [3.0, 4.0, 50.0]])
    truth = np.zeros((3, 3))
    tilt = np.degrees(tilt_error_rad(est, truth))
    assert tilt[0] == pytest.approx(1.0, abs=1e-9)
    assert tilt[1] == pytest.approx(2.0, abs=1e-9)
    # Small angles: tilt ≈ √(α² + β²), heading does not enter.
    assert tilt[2] == pytest.approx(5.0, abs=0.01)


def test_drift_rows_read_errors_at_30_and_60_s() -> None:
    t = np.arange(0.0, 61.0, 0.5)
    pos = np.zeros((len(t), 3))
    pos[:, 0] = 0.5 * 0.02 * t**2  # 0.02 m/s² bias: 9 m at 30 s, 36 m at 60 s
    vel = np.zeros((len(t), 3))
    vel[:, 0] = 0.02 * t
    eul = np.zeros((len(t), 3))
    eul[:, 2] = np.radians(0.02) * t  # heading drift 0.02°/s
    rows = drift_rows(RunData(t, pos, vel, eul))
    assert [r.at_s for r in rows] == [30.0, 60.0]
    assert rows[0].horiz_m == pytest.approx(9.0)
    assert rows[1].horiz_m == pytest.approx(36.0)
    assert rows[1].speed_err_m_s == pytest.approx(1.2)
    assert rows[1].heading_deg == pytest.approx(1.2)
    text = format_table(rows, "title")
    assert "36.0 m" in text and "40 m (Tab. 5)" in text


def test_short_run_has_no_rows() -> None:
    t = np.arange(0.0, 20.0, 1.0)
    z = np.zeros((len(t), 3))
    assert drift_rows(RunData(t, z, z, z)) == []
    assert "shorter than 30 s" in format_table([], "t")


@pytest.mark.parametrize("heading0_deg", [90.0, 0.0, -30.0])
def test_quaternion_to_paper_euler_round_trip(heading0_deg: float) -> None:
    rng = np.random.default_rng(1)
    eul = np.column_stack([rng.uniform(-1.2, 1.2, 50), rng.uniform(-1.2, 1.2, 50),
                           rng.uniform(-3.0, 3.0, 50)])
    q_wxyz = euler_to_quat_nb(eul, math.radians(heading0_deg))
    q_xyzw = q_wxyz[:, [1, 2, 3, 0]]
    back = quat_to_paper_euler(q_xyzw, math.radians(heading0_deg))
    np.testing.assert_allclose(back, eul, atol=1e-9)


def test_demo_labels_the_live_run_with_the_configuration_it_really_ran() -> None:
    """The drift table's title and the comparison's live row name the preset, every --param
    and --params-file and a missing GPS (a Table 4 run on the noisier board file said
    'config/ defaults')."""
    import argparse

    from ins_bringup import demo

    def label(*argv: str) -> str:
        p = argparse.ArgumentParser()
        demo.add_arguments(p)
        return demo.configuration_label(p.parse_args(list(argv)))

    assert label() == "config/ defaults (GPS filter, ZUPT, NHC)"
    assert label("--no-gps") == ("config/ defaults (ZUPT, NHC, innovation-gated righting), "
                                 "no GPS")
    assert label("--preset", "paper_unregulated", "--no-gps", "--param",
                 "daq_node.board_file=board_eth2000_table4.yaml") == (
        "preset paper_unregulated, daq_node.board_file=board_eth2000_table4.yaml, no GPS")
    assert label("--params-file", "strapdown_node=my.yaml", "--param",
                 "strapdown_node.righting=false") == (
        "config/ defaults (GPS filter, ZUPT, NHC), strapdown_node.righting=false, "
        "params file strapdown_node=my.yaml")
