"""Plots of the calibration tools (matplotlib, Agg backend; pure)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_calib.errors import CalibError

__all__ = ["plot_allan", "plot_temperature"]

Array = NDArray[np.float64]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise CalibError(f"cannot write {path}: {exc.strerror or exc}") from None


def plot_temperature(rec: Any, ticks: Array, fit: Any, path: Path) -> None:
    """Per channel: 10 s means (ticks) against the board temperature with the fit, and the
    residual after compensation over time (the paper's §6.5 figures)."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 6, figsize=(18, 6), squeeze=False)
    y_all = np.concatenate([rec.accel_b_m_s2, rec.rate_b_rad_s], axis=1)
    step = max(1, round(10.0 * rec.rate_hz))
    n10 = len(rec.t_s) // step * step
    ym = y_all[:n10].reshape(-1, step, 6).mean(axis=1)
    tm = rec.t_s[:n10].reshape(-1, step).mean(axis=1)
    temp = np.interp(tm, rec.temp_t_s, rec.temp_c)
    for c, ch in enumerate(fit.channels):
        y = ym[:, c] / ticks[c]
        y = y - np.median(y)
        ax = axes[0][c]
        ax.plot(temp, y, ".", ms=2, label="10 s means")
        tt = np.linspace(temp.min(), temp.max(), 50)
        p = np.polyval(np.asarray(ch.poly_ticks), tt)
        p_at = np.polyval(np.asarray(ch.poly_ticks), temp)
        ax.plot(tt, p - np.median(p_at), "-", label=f"static fit (order {ch.order})")
        ax.set_title(ch.name)
        ax.set_xlabel("board temperature, °C")
        if c == 0:
            ax.set_ylabel("zero offset, ticks")
            ax.legend(fontsize=7)
        axes[1][c].set_xlabel("time, s")
        axes[1][c].text(0.02, 0.9, f"residual rms {ch.residual_rms_ticks:.2f} ticks",
                        transform=axes[1][c].transAxes, fontsize=8)
        axes[1][c].plot(tm, y - (p_at - np.median(p_at)), ".", ms=2)
        if c == 0:
            axes[1][c].set_ylabel("minus static fit, ticks (dT/dt part)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_allan(axes_data: dict[str, Any], path: Path, title: str) -> None:
    """Allan deviation of the gyros (°/h) and accelerometers (m/s²) with the fitted slopes."""
    plt = _pyplot()
    fig, (ag, aa) = plt.subplots(1, 2, figsize=(12, 5))
    for name, (ax, conv) in {"gyro": (ag, np.degrees(1.0) * 3600.0), "accel": (aa, 1.0)}.items():
        for k, a in enumerate(axes_data[name]):
            ax.loglog(a.tau_s, a.adev * conv, "o-", ms=3, label=f"{'xyz'[k]}", color=f"C{k}")
            if np.isfinite(a.white):
                ax.loglog(a.tau_s, a.white / np.sqrt(a.tau_s) * conv, ":", color=f"C{k}", lw=1)
            if np.isfinite(a.bias_instability):
                ax.axhline(a.bias_instability * 0.664 * conv, ls="--", color=f"C{k}", lw=0.8)
        ax.set_xlabel("τ, s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    ag.set_ylabel("Allan deviation, °/h")
    aa.set_ylabel("Allan deviation, m/s²")
    ag.set_title("gyros (dotted: N/√τ, dashed: 0.664·B)")
    aa.set_title("accelerometers")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
