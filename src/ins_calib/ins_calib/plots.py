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


def plot_temperature(fit: Any, path: Path) -> None:
    """Per channel (the paper's §6.5 figures): top, the static part of the zero offset (output
    minus the fitted dT/dt term, 10 s means) against the averaged board temperature with the
    fitted polynomial; bottom, over time, the dynamic part (output minus the static fit) with the
    fitted dT/dt term, and the residual after compensation."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 6, figsize=(18, 6.5), squeeze=False)
    n10 = len(fit.t_s) // 10 * 10

    def m10(a: Array) -> Array:
        out: Array = a[:n10].reshape(-1, 10).mean(axis=1)
        return out

    t = m10(fit.t_s)
    for c, ch in enumerate(fit.channels):
        y, x, d = fit.y_ticks[:, c], fit.t_mean_c[:, c], fit.dtdt_c_s[:, c]
        p = np.polyval(np.asarray(ch.poly_ticks), x)
        dyn = ch.dtdt_ticks * d
        off = float(np.mean(y - p - dyn))
        ax = axes[0][c]
        ax.plot(m10(x), m10(y - dyn - off), ".", ms=2, label="output − dT/dt term")
        order = np.argsort(x)
        ax.plot(x[order], p[order], "-", label=f"polynomial (order {ch.order})")
        ax.set_title(ch.name)
        ax.set_xlabel("averaged board temperature, °C")
        bx = axes[1][c]
        bx.plot(t, m10(y - p - off), ".", ms=2, label="output − static fit")
        if ch.dtdt_ticks:
            bx.plot(t, m10(dyn), "-", lw=1, label="dT/dt term")
        bx.plot(t, m10(y - p - dyn - off), ".", ms=2, label="residual")
        bx.set_xlabel("time, s")
        bx.text(0.02, 0.92, f"residual rms {ch.residual_rms_ticks:.2f} ticks",
                transform=bx.transAxes, fontsize=8)
        if c == 0:
            ax.set_ylabel("zero offset, ticks")
            ax.legend(fontsize=7)
            bx.set_ylabel("ticks (10 s means)")
        if c == 3:
            bx.legend(fontsize=7)
    fig.suptitle(f"temperature fit, board {fit.temp_range_c[0]:.1f} … {fit.temp_range_c[1]:.1f} "
                 "°C")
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
