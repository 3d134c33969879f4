"""Accelerometer calibration from a tumble: bias, scale factors, cross-axis terms (pure).

Model (INTERFACE.md, Calibration), ``imu_link`` axes::

    f_meas = K · f + b,      K = diag(scale_factor) + cross-axis terms

At rest the true specific force has magnitude g whatever the orientation, so without knowing
the orientations the fit is the least-squares solution of

    | A · (m_i − b) | = g        for every orientation i,   A = K⁻¹

over the mean outputs m_i of the rest periods. |·| cannot see a rotation of the reference
axes, so only 9 of the 12 unknowns are observable: K is taken **lower triangular** — the
reference x axis is the x accelerometer's sensitive axis, y lies in the plane of the x and y
sensitive axes — i.e. ``cross_axis[i][j]`` (i > j) is the sensitivity of sensor i to the
reference axis j (dimensionless, ≈ the misalignment angle in rad). The full model needs at
least 9 distinct orientations; with 6 to 8 only bias and scale (K diagonal) are fitted.
:func:`non_orthogonality_deg` gives the convention-free part: the angles by which the sensitive
axes (rows of K) miss being orthogonal.
Solved with ``scipy.optimize.least_squares`` from A = I, b = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ins_calib.errors import CalibError
from ins_calib.rest import Orientation

__all__ = ["MIN_FULL", "MIN_SCALE", "AccelCalibration", "fit_accel", "lower_triangular_equivalent"]

Array = NDArray[np.float64]
MIN_SCALE = 6
MIN_FULL = 9
_TRIL = np.tril_indices(3)


@dataclass(frozen=True)
class AccelCalibration:
    model: str  # "full" or "scale"
    bias_m_s2: Array  # (3,)
    K: Array  # (3, 3)
    gravity_m_s2: float
    residuals_m_s2: Array  # (n,) |A(m_i − b)| − g per orientation
    raw_residuals_m_s2: Array  # (n,) |m_i| − g (before calibration)
    orientations: list[Orientation] = field(default_factory=list)

    @property
    def scale_factor(self) -> Array:
        return np.diag(self.K).copy()

    @property
    def cross_axis(self) -> Array:
        c = self.K.copy()
        np.fill_diagonal(c, 0.0)
        return c

    @property
    def residual_rms_m_s2(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_m_s2**2)))

    def correct(self, f_meas: Array) -> Array:
        """Calibrated specific force A·(f_meas − b) of (N, 3) samples."""
        out: Array = (np.asarray(f_meas) - self.bias_m_s2) @ np.linalg.inv(self.K).T
        return out


def non_orthogonality_deg(K: Array) -> dict[str, float]:
    """90° minus the angle between the sensitive axes of sensors i and j (rows of K): the part
    of the cross-axis terms that does not depend on the choice of reference axes."""
    rows = np.asarray(K, dtype=np.float64)
    out: dict[str, float] = {}
    for i, j in ((0, 1), (0, 2), (1, 2)):
        c = float(rows[i] @ rows[j] / (np.linalg.norm(rows[i]) * np.linalg.norm(rows[j])))
        out["xyz"[i] + "xyz"[j]] = 90.0 - float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    return out


def lower_triangular_equivalent(K: Array) -> Array:
    """The lower-triangular L with K = L·Q (Q a rotation): what |f| = g can recover of K."""
    _q, r = np.linalg.qr(np.asarray(K, dtype=np.float64).T)  # Kᵀ = Q R  →  K = Rᵀ Qᵀ
    s = np.sign(np.diag(r))
    L: Array = (s[:, None] * r).T
    return L


def fit_accel(orientations: list[Orientation], gravity_m_s2: float, model: str = "auto"
              ) -> AccelCalibration:
    """Fit bias and K on the orientations' mean specific forces (see the module docstring)."""
    n = len(orientations)
    if model == "auto":
        model = "full" if n >= MIN_FULL else "scale"
    need = MIN_FULL if model == "full" else MIN_SCALE
    if n < need:
        what = "the full model (bias, scale, cross-axis)" if model == "full" else \
            "bias and scale factors"
        raise CalibError(f"only {n} distinct orientation(s) at rest; {what} need at least "
                         f"{need} (hold the board still in each face up, and in oblique poses "
                         "for the full model)")
    m = np.array([o.accel_mean for o in orientations])
    g = float(gravity_m_s2)

    def unpack(x: Array) -> tuple[Array, Array]:
        A = np.zeros((3, 3))
        if model == "full":
            A[_TRIL] = x[:6]
        else:
            A[np.diag_indices(3)] = x[:3]
        return A, x[-3:]

    def resid(x: Array) -> Array:
        A, b = unpack(x)
        out: Array = np.linalg.norm((m - b) @ A.T, axis=1) - g
        return out

    x0 = np.concatenate([np.eye(3)[_TRIL] if model == "full" else np.ones(3), np.zeros(3)])
    sol = least_squares(resid, x0, method="lm" if n > len(x0) else "trf", xtol=1e-12,
                        ftol=1e-12, gtol=1e-12)
    sv = np.linalg.svd(sol.jac, compute_uv=False)
    if sv[-1] < 1e-6 * sv[0]:
        raise CalibError(f"the {n} orientations do not determine the model: point every axis "
                         "up and down (and obliquely for the full model)")
    A, b = unpack(sol.x)
    K: Array = np.asarray(np.linalg.inv(A), dtype=np.float64)
    return AccelCalibration(model, b, K, g, resid(sol.x), np.linalg.norm(m, axis=1) - g,
                            list(orientations))
