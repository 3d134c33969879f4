"""Temperature compensation fit from a climate-chamber run at rest (pure; paper §6.5).

The board lies still while the chamber steps its temperature. Per ``imu_link`` channel c the
1 s means of the output are fitted with the bias model that ``strapdown_node`` applies
(``ins_nav_core.compensation``)::

    y_c(t) = k_c · [ P_c(T̄_c(t)) + d_c · Ṫ_c(t) ] + const

``T̄_c`` is the board temperature averaged over the channel's ``mean_window_s`` and ``Ṫ_c`` its
lagged rate of change (``dtdt_tau_s``), both computed by the node's own
:class:`ins_nav_core.compensation.TemperatureTracker` over the recorded ``imu/temperature`` (the
windows and time constants — thermal lags of the sensors — come from a template compensation
file). ``k_c`` is one ADC step of the channel (from the board calibration recorded on
``imu/board_calibration`` or given), so ``P_c`` and ``d_c`` are in ticks as the paper states
them. The polynomial order (1 … ``max_order``) is chosen by blocked cross-validation: the run
is cut into ``folds`` contiguous parts, each predicted from the others; the lowest order whose
CV error is within one standard error (over the folds) of the best, or within
:data:`MIN_GAIN_TICKS` of it in rms, wins — a higher order must earn its keep against slowly
wandering biases (bias instability), which a polynomial would otherwise chase. The dynamic term
d_c is fitted for the channels in ``dtdt_channels`` (default the gyros: the paper found none
for the ADXL210), and the smoothing time of the Ṫ estimate (``dtdt_smooth_s``, one for the
file) is chosen among :data:`SMOOTH_CANDIDATES_S` by the same cross-validation of those channels
(smoothing delays Ṫ; on a chamber ramp the delay costs more than the noise it removes). The
residuals reported are those of 10 s means. Constant terms cancel in the compensation (it is
applied relative to the temperature at initialisation) and are written as 0.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ins_calib.errors import CalibError
from ins_calib.recording import Recording
from ins_calib.rest import moving_std

__all__ = ["ChannelFit", "TemperatureFit", "channel_tick_sizes", "fit_temperature",
           "write_compensation"]

Array = NDArray[np.float64]
CHANNELS = ("accel_x", "accel_y", "accel_z", "rate_x", "rate_y", "rate_z")
#: Candidate smoothing times of the dT/dt estimate (``dtdt_smooth_s``), s, chosen by CV.
SMOOTH_CANDIDATES_S = (0.5, 1.0, 2.0, 5.0, 10.0)
#: A higher polynomial order must lower the CV rms by at least this, ticks (a tenth of an ADC
#: step: less is of no use to a compensation, and is what a wandering bias gives a polynomial).
MIN_GAIN_TICKS = 0.1


@dataclass(frozen=True)
class ChannelFit:
    name: str
    order: int
    poly_ticks: tuple[float, ...]  # highest power first, constant 0
    dtdt_ticks: float  # ticks per °C/s (0 when not fitted)
    si_per_unit: float
    mean_window_s: float
    dtdt_tau_s: float
    cv_rmse_ticks: tuple[float, ...]  # per order 1 … max_order
    residual_rms_ticks: float
    residual_max_ticks: float
    raw_span_ticks: float  # max − min of the uncompensated 10 s means

    def slope_ticks_per_c(self, t_c: float) -> float:
        """dP/dT at ``t_c`` (ticks/°C)."""
        p = np.polyder(np.asarray(self.poly_ticks))
        return float(np.polyval(p, t_c))


@dataclass(frozen=True)
class TemperatureFit:
    channels: tuple[ChannelFit, ...]
    temp_range_c: tuple[float, float]
    duration_s: float
    dtdt_tau_s: float
    dtdt_smooth_s: float
    # what was fitted, per 1 s bin (for plots): time, output (ticks), T̄ (°C), Ṫ (°C/s), (n, 6)
    t_s: Array = field(default_factory=lambda: np.empty(0))
    y_ticks: Array = field(default_factory=lambda: np.empty((0, 6)))
    t_mean_c: Array = field(default_factory=lambda: np.empty((0, 6)))
    dtdt_c_s: Array = field(default_factory=lambda: np.empty((0, 6)))


def channel_tick_sizes(board_text: str) -> Array:
    """One ADC step of each imu_link channel (6,) in SI, from a board file's text."""
    import yaml

    from ins_daq_driver.board import parse_board

    try:
        board = parse_board(yaml.safe_load(board_text), source_text=board_text)
    except Exception as exc:  # ConfigError or YAML error: report in one line
        raise CalibError(f"cannot read the board calibration: {exc}".replace("\n", " ")) from None
    lsb = board.lsb_si()
    R = np.abs(board.imu_from_board)  # imu axis i ← board axis j
    acc = R @ lsb[0:3]
    rate = R @ lsb[3:6]
    return np.concatenate([acc, rate])


def _features(rec: Recording, t_eval: Array, windows: list[float], taus: list[float],
              smooth_s: float) -> tuple[dict[float, Array], dict[float, Array]]:
    """T̄ (per window) and Ṫ (per τ) of the node's tracker at the times ``t_eval``."""
    from ins_nav_core.compensation import TemperatureTracker

    tr = TemperatureTracker(tuple(sorted(set(windows))), tuple(sorted(set(taus))), smooth_s)
    n = len(rec.temp_t_s)
    means = {w: np.full(n, np.nan) for w in tr.windows_s}
    dts = {tau: np.full(n, np.nan) for tau in tr.dtdt_taus_s}
    t_ns = np.round(rec.temp_t_s * 1e9).astype(np.int64).tolist()
    vals = rec.temp_c.tolist()
    for i in range(n):
        tr.update(t_ns[i], vals[i])
        if tr.valid:
            for w in tr.windows_s:
                means[w][i] = tr.means[w]
            for tau in tr.dtdt_taus_s:
                dts[tau][i] = tr.dtdt[tau]
    idx = np.clip(np.searchsorted(rec.temp_t_s, t_eval, side="right") - 1, 0, n - 1)
    return ({w: m[idx] for w, m in means.items()}, {tau: d[idx] for tau, d in dts.items()})


def _design(x: Array, d: Array | None, order: int) -> Array:
    cols = [x**k for k in range(order, 0, -1)]
    if d is not None:
        cols.append(d)
    cols.append(np.ones_like(x))
    return np.column_stack(cols)


def _cv_folds(x: Array, d: Array | None, y: Array, order: int, folds: int) -> Array:
    """Mean squared prediction error of each contiguous fold, predicted from the others."""
    n = len(y)
    edges = np.linspace(0, n, folds + 1).astype(int)
    A = _design(x, d, order)
    mse = []
    for a, b in itertools.pairwise(edges):
        train = np.ones(n, dtype=bool)
        train[a:b] = False
        coef, *_ = np.linalg.lstsq(A[train], y[train], rcond=None)
        mse.append(float(np.mean((y[a:b] - A[a:b] @ coef) ** 2)))
    return np.asarray(mse)


def _cv_rmse(x: Array, d: Array | None, y: Array, order: int, folds: int) -> float:
    return float(np.sqrt(_cv_folds(x, d, y, order, folds).mean()))


def _choose_order(x: Array, d: Array | None, y: Array, max_order: int, folds: int,
                  min_gain_ticks: float = MIN_GAIN_TICKS) -> tuple[int, tuple[float, ...]]:
    """The lowest order whose CV error is within one standard error (over the folds) of the
    best, or whose CV rms is within ``min_gain_ticks`` of the best."""
    per = [_cv_folds(x, d, y, p, folds) for p in range(1, max_order + 1)]
    means = np.array([m.mean() for m in per])
    rms = np.sqrt(means)
    best = int(np.argmin(means))
    se = float(per[best].std(ddof=1) / np.sqrt(folds)) if folds > 1 else 0.0
    order = next(p for p in range(1, max_order + 1)
                 if means[p - 1] <= means[best] + se or rms[p - 1] - rms[best] < min_gain_ticks)
    return order, tuple(float(v) for v in rms)


def fit_temperature(
    rec: Recording, tick_si: Array, windows_s: list[float], dtdt_taus_s: list[float],
    dtdt_tau_default_s: float = 30.0, dtdt_smooth_s: float | None = None,
    dtdt_channels: tuple[str, ...] = ("rate_x", "rate_y", "rate_z"), max_order: int = 3,
    folds: int = 5, skip_s: float = 0.0, min_span_c: float = 5.0,
) -> TemperatureFit:
    """Fit every channel (see the module docstring); ``windows_s``/``dtdt_taus_s`` per channel."""
    if len(rec.temp_c) < 10:
        raise CalibError(f"{rec.path}: no imu/temperature messages next to {rec.imu_topic}: "
                         "the temperature fit needs the board temperature")
    dt = float(np.median(np.diff(rec.t_s)))
    w = max(3, round(1.0 / dt))
    acc_sd = moving_std(rec.accel_b_m_s2, w).max(axis=1)
    rate_sd = moving_std(rec.rate_b_rad_s, w).max(axis=1)
    moving = (acc_sd > 0.15) | (rate_sd > 0.01)
    if moving.mean() > 0.01:
        raise CalibError(f"{rec.path}: the board moved during the run ({100 * moving.mean():.0f} % "
                         "of the time): a climate-chamber run must be at rest throughout")
    span = float(np.ptp(rec.temp_c))
    if span < min_span_c:
        raise CalibError(f"{rec.path}: the temperature spans only {span:.1f} °C; the fit needs "
                         f"at least {min_span_c:.0f} °C (a climate-chamber run)")
    # 1 s means of the six channels
    y_all = np.concatenate([rec.accel_b_m_s2, rec.rate_b_rad_s], axis=1)
    bins = np.floor(rec.t_s).astype(np.int64)
    keep = rec.t_s >= skip_s
    ub, inv, cnt = np.unique(bins[keep], return_inverse=True, return_counts=True)
    sums = np.zeros((len(ub), 6))
    np.add.at(sums, inv, y_all[keep])
    full = cnt >= 0.5 * cnt.max()
    ym = (sums / cnt[:, None])[full]
    t_eval = (ub + 1.0)[full]  # the tracker state at the end of each second
    if len(ym) < 10 * folds:
        raise CalibError(f"{rec.path}: {len(ym)} s of data is too short for the fit")
    smooths = SMOOTH_CANDIDATES_S if dtdt_smooth_s is None else (dtdt_smooth_s,)
    feats = {sm: _features(rec, t_eval, windows_s, dtdt_taus_s, sm) for sm in smooths}
    dyn = [c for c, name in enumerate(CHANNELS) if name in dtdt_channels]

    def dyn_cv(sm: float) -> float:
        means, dts = feats[sm]
        return sum(_cv_rmse(means[windows_s[c]], dts[dtdt_taus_s[c]], ym[:, c] / tick_si[c], 1,
                            folds) ** 2 for c in dyn)

    smooth = min(smooths, key=dyn_cv) if dyn and len(smooths) > 1 else smooths[0]
    means, dts = feats[smooth]
    fits: list[ChannelFit] = []
    y_t = np.empty((len(ym), 6))
    x_t = np.empty((len(ym), 6))
    d_t = np.zeros((len(ym), 6))
    for c, name in enumerate(CHANNELS):
        k = float(tick_si[c])
        y = ym[:, c] / k
        x = means[windows_s[c]]
        d = dts[dtdt_taus_s[c]] if name in dtdt_channels else None
        y_t[:, c], x_t[:, c] = y, x
        if d is not None:
            d_t[:, c] = d
        order, cv = _choose_order(x, d, y, max_order, folds)
        A = _design(x, d, order)
        coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        res1 = y - A @ coef
        n10 = len(y) // 10 * 10
        res = res1[:n10].reshape(-1, 10).mean(axis=1) if n10 else res1
        poly = (*tuple(float(v) for v in coef[:order]), 0.0)
        dtdt = float(coef[order]) if d is not None else 0.0
        y10 = y[:n10].reshape(-1, 10).mean(axis=1) if n10 else y
        fits.append(ChannelFit(
            name, order, poly, dtdt, k, windows_s[c], dtdt_taus_s[c], cv,
            float(np.sqrt(np.mean(res**2))), float(np.abs(res).max()), float(np.ptp(y10)),
        ))
    return TemperatureFit(tuple(fits), (float(rec.temp_c.min()), float(rec.temp_c.max())),
                          rec.duration_s, dtdt_tau_default_s, smooth, t_eval, y_t, x_t, d_t)


def _num(v: float) -> str:
    if v == 0.0:
        return "0.0"
    return f"{v:.6g}" if abs(v) >= 1e-3 else f"{v:.4e}"


def write_compensation(path: str | Path, fit: TemperatureFit, name: str, source: str) -> Path:
    """Write the compensation file in the format ``ins_nav_core.compensation`` reads."""
    lines = [
        "# Temperature compensation model written by `ins calibrate temperature` (ins_calib).",
        f"# Fitted on {source}: {fit.duration_s:.0f} s at rest, board temperature "
        f"{fit.temp_range_c[0]:.1f} … {fit.temp_range_c[1]:.1f} °C.",
        "# Format and meaning of every key: config/compensation_eth2000.yaml (read by",
        "# ins_nav_core.compensation). poly in ADC ticks per °C^k (highest power first; the",
        "# constant cancels and is 0), dtdt in ticks per °C/s, si_per_unit = one tick in SI.",
        "# Per channel: polynomial order chosen by blocked cross-validation, residual of the",
        "# 10 s means after compensation (rms / max, ticks), span of the raw 10 s means (ticks):",
    ]
    for c in fit.channels:
        cv = ", ".join(f"{e:.3f}" for e in c.cv_rmse_ticks)
        lines.append(f"#   {c.name}: order {c.order} (CV rms by order: {cv}), residual "
                     f"{c.residual_rms_ticks:.3f} / {c.residual_max_ticks:.3f}, raw span "
                     f"{c.raw_span_ticks:.2f}")
    lines += [f"name: {name}",
              "# Lag time constant of the dT/dt estimate (default for the channels), s (> 0).",
              f"dtdt_tau_s: {_num(fit.dtdt_tau_s)}",
              "# Smoothing of the dT/dt estimate, s (> 0), chosen by cross-validation.",
              f"dtdt_smooth_s: {_num(fit.dtdt_smooth_s)}", "channels:"]
    for c in fit.channels:
        parts = [f"poly: [{', '.join(_num(v) for v in c.poly_ticks)}]",
                 f"si_per_unit: {_num(c.si_per_unit)}", f"mean_window_s: {_num(c.mean_window_s)}"]
        if c.dtdt_ticks != 0.0:
            parts.append(f"dtdt: {_num(c.dtdt_ticks)}")
        if not math.isclose(c.dtdt_tau_s, fit.dtdt_tau_s):
            parts.append(f"dtdt_tau_s: {_num(c.dtdt_tau_s)}")
        lines.append(f"  {c.name}: {{{', '.join(parts)}}}")
    p = Path(path)
    try:
        p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise CalibError(f"cannot write {p}: {exc.strerror or exc}") from None
    return p
