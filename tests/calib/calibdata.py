"""Recordings of the simulated board with known truth for the calibration tests.

The truth of a simulated board (``ins_daq_driver.sim_source.SimBoard``) in ``imu_link`` axes:
the board maps board axes to imu_link by the signed permutation R (``imu_from_board``); per
triad the sensor sees ``M·x`` (misalignment), scaled by ``1 + s`` (scale error), plus the
turn-on bias, so in imu_link ``K = R·diag(1 + s)·M·Rᵀ`` and ``b = R·b0``.
"""

from __future__ import annotations

import dataclasses
import io
import math
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import numpy as np
from ins_calib.simbag import SimRecording
from numpy.typing import NDArray

from ins_daq_driver.board import Board, load_board

REPO = Path(__file__).resolve().parents[2]
BOARD_YAML = REPO / "config" / "board_eth2000.yaml"
COMP_YAML = REPO / "config" / "compensation_eth2000.yaml"
G = 9.80665
Array = NDArray[np.float64]


def board(**sensor_changes: dict[str, float]) -> Board:
    """The paper's board with some simulation-truth fields changed, e.g.
    ``board(adxl210={"bias_instability_sigma": 0.0})``."""
    b = load_board(BOARD_YAML)
    sensors = dict(b.sensors)
    for name, changes in sensor_changes.items():
        sensors[name] = dataclasses.replace(sensors[name], **changes)
    return dataclasses.replace(b, sensors=sensors)


def no_bias_wander() -> Board:
    """The paper's board without the Gauss–Markov bias (a bias that wanders is not a constant
    a calibration can recover; its σ is 0.005 m/s² and 0.02 °/s on this board)."""
    off = {"bias_instability_sigma": 0.0}
    return board(adxl210=off, enc03=off, env05=off)


def accel_truth(rec: SimRecording) -> tuple[Array, Array]:
    sim = rec.sim
    R = sim.board.imu_from_board
    K = R @ np.diag(1.0 + sim.scale_error[:3]) @ sim.misalign[0] @ R.T
    return K, R @ sim.turn_on_bias[:3] * sim.board.gravity_m_s2


def gyro_truth(rec: SimRecording) -> tuple[Array, Array]:
    sim = rec.sim
    R = sim.board.imu_from_board
    K = R @ np.diag(1.0 + sim.scale_error[3:]) @ sim.misalign[1] @ R.T
    return K, R @ np.radians(sim.turn_on_bias[3:])


def lsb_imu(b: Board) -> Array:
    """One ADC step of the six imu_link channels, SI."""
    R = np.abs(b.imu_from_board)
    lsb = b.lsb_si()
    return np.concatenate([R @ lsb[0:3], R @ lsb[3:6]])


def run_ins(argv: list[str]) -> tuple[int, str, str]:
    """``ins …`` in this process: (exit code, stdout, stderr)."""
    from ins_bringup.cli import main

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def last_json(stdout: str) -> dict[str, Any]:
    import json

    obj: dict[str, Any] = json.loads(stdout.strip().splitlines()[-1])
    return obj


def deg(x: float) -> float:
    return math.degrees(x)
