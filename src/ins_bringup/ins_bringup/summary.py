"""Run summary in the style of the paper's Tables 4 and 5 (pure; no rclpy).

A :class:`RunData` holds a navigation solution and, where known, the truth at the same stamps.
Drift is measured from the start of navigation (the end of the initialisation window), at 30 s
and 60 s as in the paper (§7.1.5, §7.1.7):

- *horizontal attitude* (the paper's "horizontal position"): the tilt error, i.e. the angle
  between the estimated and the true vertical axis of the board;
- *direction*: the heading error, wrapped to (−180°, 180°];
- *deviation*: the horizontal position error; the 3-D error and the speed error are shown too.

Without truth (a real recording) the board is assumed at rest at the initialisation point,
which is exactly the paper's static test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["DriftRow", "RunData", "drift_rows", "format_comparison", "format_table",
           "tilt_error_rad"]

Array = NDArray[np.float64]

# Paper reference figures at 300 Hz (Table 4: unregulated; Table 5: regulated).
PAPER = {
    ("tilt_deg", 30.0): "2.0° (Tab. 4)",
    ("tilt_deg", 60.0): "5.0° (Tab. 4)",
    ("heading_deg", 30.0): "0.5° (Tab. 4)",
    ("heading_deg", 60.0): "1.1° (Tab. 4)",
    ("horiz_m", 30.0): "8 m (Tab. 5)",
    ("horiz_m", 60.0): "40 m (Tab. 5)",
}


@dataclass(frozen=True)
class RunData:
    """Arrays over the navigation output (N samples) and optional truth at the same stamps."""

    t_s: Array  # (N,) seconds since the start of navigation
    pos_n_m: Array  # (N, 3) ENU
    vel_n_m_s: Array  # (N, 3)
    euler_rad: Array  # (N, 3) paper α, β, γ
    truth_pos_n_m: Array | None = None
    truth_vel_n_m_s: Array | None = None
    truth_euler_rad: Array | None = None
    label: str = ""

    def truth_or_rest(self) -> tuple[Array, Array, Array]:
        n = len(self.t_s)
        zeros = np.zeros((n, 3))
        return (
            self.truth_pos_n_m if self.truth_pos_n_m is not None else zeros,
            self.truth_vel_n_m_s if self.truth_vel_n_m_s is not None else zeros,
            self.truth_euler_rad if self.truth_euler_rad is not None else zeros,
        )


def _down_axis(euler: Array) -> Array:
    """The board's up axis in a level frame aligned with its heading (bank and pitch only).

    With C = Rz(ψ)·Ry(−β)·Rx(α) (INTERFACE.md conventions) and ψ = 0, the third column is
    (−sinβ·cosα, −sinα, cosβ·cosα).
    """
    a, b = euler[:, 0], euler[:, 1]
    return np.stack([-np.sin(b) * np.cos(a), -np.sin(a), np.cos(b) * np.cos(a)], 1)


def tilt_error_rad(est: Array, truth: Array) -> Array:
    """Angle between estimated and true board vertical, (N,) radians."""
    u, v = _down_axis(est), _down_axis(truth)
    cross = np.linalg.norm(np.cross(u, v), axis=1)
    dot = np.sum(u * v, axis=1)
    return np.arctan2(cross, dot)


def _wrap(angle: Array) -> Array:
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class DriftRow:
    at_s: float
    tilt_deg: float
    heading_deg: float
    horiz_m: float
    pos3d_m: float
    speed_err_m_s: float


def drift_rows(run: RunData, at_s: tuple[float, ...] = (30.0, 60.0)) -> list[DriftRow]:
    """Errors at the given times since the start of navigation (rows beyond the run omitted)."""
    tpos, tvel, teul = run.truth_or_rest()
    rows: list[DriftRow] = []
    for at in at_s:
        if len(run.t_s) == 0 or run.t_s[-1] < at - 1e-6:
            continue
        i = int(np.searchsorted(run.t_s, at))
        i = min(i, len(run.t_s) - 1)
        sl = slice(i, i + 1)
        tilt = float(np.degrees(tilt_error_rad(run.euler_rad[sl], teul[sl])[0]))
        head = float(np.degrees(_wrap(run.euler_rad[i, 2] - teul[i, 2])))
        dp = run.pos_n_m[i] - tpos[i]
        dv = run.vel_n_m_s[i] - tvel[i]
        rows.append(DriftRow(at, tilt, head, float(np.hypot(dp[0], dp[1])),
                             float(np.linalg.norm(dp)), float(np.linalg.norm(dv))))
    return rows


def format_table(rows: list[DriftRow], title: str, with_paper: bool = True) -> str:
    """A plain-text table like the paper's Tables 4 and 5 (one column per time)."""
    if not rows:
        return f"{title}\n  (the run is shorter than 30 s of navigation: no drift figures)"
    head = ["", *[f"{r.at_s:.0f} s" for r in rows]]
    lines = [
        ["Horizontal attitude (tilt error)", *[f"{r.tilt_deg:.2f}°" for r in rows]],
        ["Direction (heading error)", *[f"{r.heading_deg:+.2f}°" for r in rows]],
        ["Deviation (horizontal position)", *[f"{r.horiz_m:.1f} m" for r in rows]],
        ["Position error (3-D)", *[f"{r.pos3d_m:.1f} m" for r in rows]],
        ["Velocity error", *[f"{r.speed_err_m_s:.2f} m/s" for r in rows]],
    ]
    if with_paper:
        head += [f"paper {r.at_s:.0f} s" for r in rows]
        keys = ["tilt_deg", "heading_deg", "horiz_m", None, None]
        for line, key in zip(lines, keys, strict=True):
            line += [PAPER.get((key, r.at_s), "") if key else "" for r in rows]
    table = [head, *lines]
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    out = [title]
    for k, row in enumerate(table):
        out.append("  " + "  ".join(c.ljust(w) if j == 0 else c.rjust(w)
                                    for j, (c, w) in enumerate(zip(row, widths, strict=True))))
        if k == 0:
            out.append("  " + "  ".join("-" * w for w in widths))
    return "\n".join(out)


# Paper reference rows for the comparison table (300 Hz column of Tables 4 and 5).
PAPER_ROWS: list[tuple[str, dict[str, str]]] = [
    ("paper Table 4 (unregulated, static)",
     {"tilt30": "2.0°", "tilt60": "5.0°", "head30": "0.5°", "head60": "1.1°"}),
    ("paper Table 5 (regulated, static)", {"pos30": "8 m", "pos60": "40 m"}),
]


def format_comparison(runs: list[tuple[str, list[DriftRow]]], title: str) -> str:
    """One line per configuration (and the paper's rows): tilt, heading and horizontal
    position error at 30 s and 60 s."""
    head = ["configuration", "tilt 30 s", "tilt 60 s", "heading 30 s", "heading 60 s",
            "position 30 s", "position 60 s"]
    keys = ["tilt30", "tilt60", "head30", "head60", "pos30", "pos60"]
    table = [head]
    for name, ref in PAPER_ROWS:
        table.append([name, *[ref.get(k, "–") for k in keys]])
    for name, rows in runs:
        by_t = {r.at_s: r for r in rows}
        cells = [name]
        for key in keys:
            at = 30.0 if key.endswith("30") else 60.0
            r = by_t.get(at)
            if r is None:
                cells.append("–")
            elif key.startswith("tilt"):
                cells.append(f"{r.tilt_deg:.2f}°")
            elif key.startswith("head"):
                cells.append(f"{abs(r.heading_deg):.2f}°")
            else:
                cells.append(f"{r.horiz_m:.1f} m")
        table.append(cells)
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    out = [title]
    for k, row in enumerate(table):
        out.append("  " + "  ".join(c.ljust(w) if j == 0 else c.rjust(w)
                                    for j, (c, w) in enumerate(zip(row, widths, strict=True))))
        if k == 0 or k == len(PAPER_ROWS):
            out.append("  " + "  ".join("-" * w for w in widths))
    return "\n".join(out)
