"""Tumble calibration of the accelerometers against the simulator's truth, and its refusals.

Goals (issue 16): biases within 0.01 m/s², scale factors within 0.2 %, cross-axis within 0.1°.
|f| = g cannot see a rotation of the reference axes, so the truth is compared in the fit's
convention: the lower-triangular L with K_true = L·Q (``lower_triangular_equivalent``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from calibdata import BOARD_YAML, G, accel_truth, last_json, no_bias_wander, run_ins
from ins_calib.accel import fit_accel, lower_triangular_equivalent, non_orthogonality_deg
from ins_calib.errors import CalibError
from ins_calib.rest import find_rest, group_orientations
from ins_calib.simbag import SimRecording, encode_temperature, simulate, to_recording, write_bag

from ins_bag.qos import OfferedQos
from ins_bag.writer import BagWriter
from ins_sim.trajectory import TUMBLE_POSES_DEG

SEEDS = (1, 2)


@pytest.fixture(scope="module", params=SEEDS)
def tumble(request: pytest.FixtureRequest) -> SimRecording:
    return simulate("tumble", 174.0, 100.0, seed=request.param, board=no_bias_wander(),
                    min_internal_rate_hz=1000.0)


def _check(K: np.ndarray, b: np.ndarray, rec: SimRecording, cross: bool = True) -> None:
    K_true, b_true = accel_truth(rec)
    L = lower_triangular_equivalent(K_true)
    np.testing.assert_allclose(b, b_true, atol=0.01)
    np.testing.assert_allclose(np.diag(K) / np.diag(L), 1.0, atol=0.002)
    if cross:
        off = ~np.eye(3, dtype=bool)
        assert np.degrees(np.abs(K - L)[off]).max() < 0.1
        assert np.degrees(np.abs(L[off])).max() > 0.1  # the truth has cross-axis terms to find


def test_tumble_recovers_bias_scale_and_cross_axis(tumble: SimRecording) -> None:
    r = to_recording(tumble)
    ori = group_orientations(find_rest(r.t_s, r.accel_b_m_s2, r.rate_b_rad_s))
    assert len(ori) == len(TUMBLE_POSES_DEG)
    cal = fit_accel(ori, G)
    assert cal.model == "full"
    _check(cal.K, cal.bias_m_s2, tumble)
    assert cal.residual_rms_m_s2 < 0.005
    assert np.sqrt(np.mean(cal.raw_residuals_m_s2**2)) > 5 * cal.residual_rms_m_s2
    # calibrated specific force at rest has magnitude g in every pose
    f = cal.correct(np.array([o.accel_mean for o in ori]))
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), G, atol=0.01)


def test_six_faces_give_bias_and_scale(tmp_path: Path) -> None:
    rec = simulate("tumble", 90.0, 100.0, seed=3, board=no_bias_wander(),
                   min_internal_rate_hz=1000.0, traj_opts={"tumble_poses_deg":
                                                            TUMBLE_POSES_DEG[:6]})
    bag = write_bag(tmp_path / "faces.mcap", rec)
    code, out, err = run_ins(["calibrate", "accel", str(bag), "--json"])
    assert code == 0, err
    res = last_json(out)
    assert res["model"] == "scale" and res["orientations"] == 6
    K = np.diag(res["scale_factor"])
    # only bias and scale: compare with the diagonal of the truth (the faces see ±g per axis)
    K_true, b_true = accel_truth(rec)
    np.testing.assert_allclose(res["bias_m_s2"], b_true, atol=0.01)
    np.testing.assert_allclose(np.diag(K) / np.diag(K_true), 1.0, atol=0.002)
    # the full model needs nine orientations: asked for, it is refused in one line
    code, _, err = run_ins(["calibrate", "accel", str(bag), "--model", "full"])
    assert code != 0 and err.count("\n") == 1 and "at least 9" in err


def test_command_prints_poses_writes_yaml_and_json(tmp_path: Path, tumble: SimRecording) -> None:
    import yaml

    bag = write_bag(tmp_path / "t.mcap", tumble)
    out_yaml = tmp_path / "accel.yaml"
    code, out, err = run_ins(["calibrate", "accel", str(bag), "-o", str(out_yaml), "--json"])
    assert code == 0, err
    res = last_json(out)
    assert set(res) >= {"bias_m_s2", "scale_factor", "cross_axis", "residual_rms_m_s2",
                        "orientations"}
    assert res["orientations"] == 12 and len(res["cross_axis"]) == 3
    K = np.array(res["cross_axis"]) + np.diag(res["scale_factor"])
    _check(K, np.array(res["bias_m_s2"]), tumble)
    assert out.count("\n") > 15  # a line per pose, the table
    # the convention-free part agrees with the truth's (whatever the reference axes)
    K_true, _ = accel_truth(tumble)
    want = non_orthogonality_deg(K_true)
    for k, v in res["non_orthogonality_deg"].items():
        assert abs(v - want[k]) < 0.1, (k, v, want[k])
    assert max(abs(v) for v in want.values()) > 0.2
    saved = yaml.safe_load(out_yaml.read_text())
    assert saved["bias_m_s2"] == res["bias_m_s2"]


def _refused(argv: list[str], *words: str) -> None:
    code, out, err = run_ins(argv)
    assert code != 0
    assert err.count("\n") == 1 and "Traceback" not in err + out, err
    for w in words:
        assert w in err, err


def test_refusals(tmp_path: Path) -> None:
    one = write_bag(tmp_path / "level.mcap", simulate("static_level", 20.0, 50.0, seed=0))
    _refused(["calibrate", "accel", str(one)], "only 1 distinct orientation")
    moving = write_bag(tmp_path / "gyr.mcap", simulate("gyrating", 40.0, 50.0, seed=0,
                                                        traj_opts={"rest_s": 2.0}))
    _refused(["calibrate", "accel", str(moving)], "never stayed still", "moved")
    empty = tmp_path / "empty.mcap"
    with BagWriter(empty) as w:
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos()])
    _refused(["calibrate", "accel", str(empty)], "no messages on /imu/data_raw")
    no_imu = tmp_path / "temp_only.mcap"
    with BagWriter(no_imu) as w:
        w.add_channel("/imu/temperature", "sensor_msgs/msg/Temperature", [OfferedQos()])
        w.write("/imu/temperature", encode_temperature(np.array([1]), np.array([25.0]))[0], 1)
    _refused(["calibrate", "accel", str(no_imu)], "no imu/data_raw topic")
    _refused(["calibrate", "accel", str(no_imu), "--imu-topic", "/imu/temperature"],
             "not sensor_msgs/msg/Imu")
    _refused(["calibrate", "accel", str(tmp_path / "missing.mcap")], "not found")
    (tmp_path / "junk.mcap").write_bytes(b"not a bag at all")
    _refused(["calibrate", "accel", str(tmp_path / "junk.mcap")])


def test_too_few_orientations_is_a_calib_error() -> None:
    r = to_recording(simulate("tumble", 50.0, 50.0, seed=5))  # pose 1 to 4 only
    ori = group_orientations(find_rest(r.t_s, r.accel_b_m_s2, r.rate_b_rad_s))
    assert 2 <= len(ori) < 6
    with pytest.raises(CalibError, match=f"only {len(ori)} distinct"):
        fit_accel(ori, G)


def test_write_board_absorbs_bias_and_scale(tmp_path: Path, tumble: SimRecording) -> None:
    from ins_daq_driver.board import load_board, si_to_ticks, ticks_to_si

    bag = write_bag(tmp_path / "t.mcap", tumble)
    new_board = tmp_path / "board_new.yaml"
    code, out, err = run_ins(["calibrate", "accel", str(bag), "--write-board", str(new_board),
                              "--json"])
    assert code == 0, err
    assert "cross-axis terms have no place" in out
    old, new = tumble.sim.board, load_board(new_board)
    text = new_board.read_text()
    assert text.count("\n") == tumble.board_text.count("\n")  # comments and truth kept
    recorded = load_board(BOARD_YAML)  # the text the bag carries
    assert new.sensors == recorded.sensors and new.channels[3:] == old.channels[3:]
    # the recording's raw codes, converted with the new file: biases gone, |f| = g at rest
    ticks = si_to_ticks(old, tumble.accel_b_m_s2, tumble.rate_b_rad_s, tumble.temp_c)
    acc, _rate, _temp = ticks_to_si(new, ticks)
    r = to_recording(tumble)
    rests = find_rest(r.t_s, acc, r.rate_b_rad_s)
    cal = fit_accel(group_orientations(rests), G, "full")  # the cross-axis terms stay
    np.testing.assert_allclose(cal.bias_m_s2, 0.0, atol=0.002)
    np.testing.assert_allclose(cal.scale_factor, 1.0, atol=2e-4)
    # without a board file to start from, the command says what to give
    code, _, err = run_ins(["calibrate", "accel", str(bag), "--write-board", str(new_board),
                            "--board", str(tmp_path / "nope.yaml")])
    assert code != 0 and err.count("\n") == 1 and "cannot read" in err
