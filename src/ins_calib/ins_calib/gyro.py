"""Gyro calibration: biases at rest, scale factors and cross-axis terms from rotations (pure).

Model, ``imu_link`` axes: ``ω_meas = K · ω + b`` (K = diag(scale_factor) + cross-axis terms;
with known rotation axes every element of K is observable).

- **Bias** ``b``: the mean output over all rest periods (the board still, no Earth-rate model:
  the ENC03/ENV05 resolution of 0.05–0.18 °/s is far above 15 °/h).
- **Whole turns** (default): between two rest periods the board turned about one axis j by a
  whole number n of turns and came back to its pose. Then ∫(ω_meas − b) dt = K·(2πn·e_j) exactly
  for a rotation about a fixed axis, whatever the rate profile, so column j of K is the
  integrated angle over 2πn. The bias is interpolated linearly in time between the two rests.
  With turns in both directions an extra term proportional to the move's duration (an error
  even in the rate, e.g. the ENC03's bow nonlinearity) is fitted and drops out of K.
- **Known rates** (``rates_deg_s``, a rate table): constant-rate plateaus (rate steady over
  ``plateau_min_s``) are matched to the nominal rate nearest their bias-corrected reading on
  their dominant axis (within 20 %); column j of K is the least-squares slope of the plateau
  means on the nominal rates (with an |rate| term when both signs are present).

A move is taken as a whole turn when its integrated angle on the dominant axis is within
``turn_tol`` (a fraction: a scale error of up to 15 %) of a non-zero multiple of 360° and the
other axes are within the same of zero; moves of a tumble (quarter and half turns) are ignored.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ins_calib.errors import CalibError
from ins_calib.rest import RestPeriod, moving_std

__all__ = ["GyroCalibration", "Rotation", "fit_gyro"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Rotation:
    """One rotation used for K: a whole-turn move or a constant-rate plateau."""

    kind: str  # "turn" or "plateau"
    axis: int
    t0_s: float
    t1_s: float
    true_rad: float  # turn: total angle; plateau: rate (rad/s)
    measured: Array  # (3,) integrated angle (rad) or mean bias-corrected rate (rad/s)


@dataclass(frozen=True)
class GyroCalibration:
    bias_rad_s: Array  # (3,)
    bias_spread_rad_s: Array  # (3,) max − min of the rest means
    K: Array  # (3, 3), NaN columns where no rotation about that axis was found
    method: str  # "turns", "rates" or "bias only"
    rotations: list[Rotation]
    rests: list[RestPeriod]

    @property
    def scale_factor(self) -> Array:
        return np.diag(self.K).copy()

    @property
    def cross_axis(self) -> Array:
        c = self.K.copy()
        np.fill_diagonal(c, 0.0)
        return c


def _column(true: Array, meas: Array, dur: Array) -> Array:
    """Least squares meas_k = K_kj·true (+ e_k·dur when both signs are present)."""
    cols = [true]
    if np.any(true > 0) and np.any(true < 0):
        cols.append(dur)
    A = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(A, meas, rcond=None)
    out: Array = coef[0]
    return out


def _bias_at(t: Array, rests: list[RestPeriod]) -> Array:
    """Bias (N, 3) interpolated linearly in time between rest-period means."""
    tc = np.array([0.5 * (r.t0_s + r.t1_s) for r in rests])
    bc = np.array([r.rate_mean for r in rests])
    return np.column_stack([np.interp(t, tc, bc[:, k]) for k in range(3)])


def _turns(t_s: Array, rate: Array, rests: list[RestPeriod], tol_frac: float) -> list[Rotation]:
    out: list[Rotation] = []
    for ra, rb in itertools.pairwise(rests):
        i0, i1 = ra.i1 - 1, rb.i0 + 1
        t = t_s[i0:i1]
        w = rate[i0:i1] - _bias_at(t, [ra, rb])
        ang: Array = np.asarray(np.trapezoid(w, t, axis=0), dtype=np.float64)
        j = int(np.argmax(np.abs(ang)))
        n = round(float(ang[j]) / (2 * math.pi))
        tol = tol_frac * 2 * math.pi * abs(n)
        if n == 0 or abs(ang[j] - 2 * math.pi * n) > tol:
            continue
        if np.any(np.abs(np.delete(ang, j)) > tol):
            continue
        out.append(Rotation("turn", j, float(t[0]), float(t[-1]), 2 * math.pi * n, ang))
    return out


def _plateaus(t_s: Array, rate: Array, bias: Array, rates_rad_s: Array, min_s: float
              ) -> list[Rotation]:
    dt = float(np.median(np.diff(t_s)))
    w = max(3, round(min_s / dt))
    sd = moving_std(rate, w).max(axis=1)
    wc = rate - bias
    dom = np.argmax(np.abs(wc), axis=1)
    mag = np.abs(wc[np.arange(len(wc)), dom])
    steady = (sd < np.radians(0.5)) & (mag > np.radians(2.0))
    d = np.diff(np.concatenate([[0], steady.astype(np.int8), [0]]))
    out: list[Rotation] = []
    trim = w // 2
    for a0, b0 in zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(),
                      strict=True):
        a, b = a0 + trim, b0 - trim
        if b - a < max(3, w // 2) or len(set(dom[a:b].tolist())) != 1:
            continue
        j = int(dom[a])
        mean = wc[a:b].mean(axis=0)
        cand = np.concatenate([rates_rad_s, -rates_rad_s])
        r = float(cand[np.argmin(np.abs(cand - mean[j]))])
        if abs(mean[j] / r - 1.0) > 0.2:
            continue
        out.append(Rotation("plateau", j, float(t_s[a]), float(t_s[b - 1]), r, mean))
    return out


def fit_gyro(t_s: Array, rate: Array, rests: list[RestPeriod],
             rates_deg_s: list[float] | None = None, turn_tol: float = 0.15,
             plateau_min_s: float = 1.0) -> GyroCalibration:
    """Bias, and K where the recording has rotations (see the module docstring)."""
    if not rests:
        raise CalibError("the board never stayed still for a rest period: the gyro biases need "
                         "it still for a few seconds (at the start, between rotations)")
    wts = np.array([r.n for r in rests], dtype=np.float64)
    means = np.array([r.rate_mean for r in rests])
    bias = (means * wts[:, None]).sum(axis=0) / wts.sum()
    spread = means.max(axis=0) - means.min(axis=0)
    K = np.full((3, 3), np.nan)
    if rates_deg_s:
        rots = _plateaus(t_s, rate, bias, np.radians(np.abs(np.asarray(rates_deg_s, float))),
                         plateau_min_s)
        method = "rates"
        if not rots:
            raise CalibError(f"no constant-rate plateau matches the rates {rates_deg_s} °/s "
                             "(within 20 %): check --rates")
    else:
        rots = _turns(t_s, rate, rests, turn_tol)
        method = "turns" if rots else "bias only"
    for j in range(3):
        sel = [r for r in rots if r.axis == j]
        if not sel:
            continue
        true = np.array([r.true_rad for r in sel])
        meas = np.array([r.measured for r in sel])
        dur = np.array([r.t1_s - r.t0_s for r in sel])
        if method == "rates":
            dur = np.abs(true)
        K[:, j] = _column(true, meas, dur)
    return GyroCalibration(bias, spread, K, method, rots, rests)
