"""Rest periods of a recording and the distinct orientations they were held in (pure).

A sample is *still* when, over a centred window of ``window_s``, the standard deviation of every
accelerometer axis is below ``accel_std_max`` (m/s²) and of every gyro axis below
``rate_std_max`` (rad/s). A rest period is a run of still samples of at least ``min_rest_s``,
trimmed by ``trim_s`` at both ends (the analog filters and the window smear the edges of a
move); a run whose mean specific force drifts by more than ``accel_drift_max`` between its first
and last third is a slow move, not a rest, and is dropped. A steady spin about the vertical (a rate
table) looks still to both tests; so the candidates are grouped by their mean rate (within
``rate_same_max``) and only the group with the longest total time is kept: the board at rest
reads the gyro biases, a spin reads bias + rate (``rate_same_max = None`` keeps all).

Orientations: rest periods whose mean specific force points within ``same_deg`` of each other
are the same orientation (greedy clustering in time order); each orientation's mean is the
sample-weighted mean of its periods.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Orientation", "RestOptions", "RestPeriod", "find_rest", "group_orientations",
           "moving_std"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RestOptions:
    window_s: float = 1.0
    accel_std_max: float = 0.15  # m/s²
    rate_std_max: float = 0.01  # rad/s (0.57 °/s)
    min_rest_s: float = 3.0
    trim_s: float = 0.5
    accel_drift_max: float = 0.05  # m/s²
    same_deg: float = 10.0
    rate_same_max: float | None = 0.05  # rad/s (2.9 °/s)


@dataclass(frozen=True)
class RestPeriod:
    i0: int  # first sample (after trimming)
    i1: int  # one past the last sample
    t0_s: float
    t1_s: float
    accel_mean: Array  # (3,) m/s²
    rate_mean: Array  # (3,) rad/s
    accel_std: Array  # (3,)

    @property
    def n(self) -> int:
        return self.i1 - self.i0


@dataclass(frozen=True)
class Orientation:
    periods: tuple[RestPeriod, ...]
    accel_mean: Array  # (3,)
    rate_mean: Array  # (3,)

    @property
    def n(self) -> int:
        return sum(p.n for p in self.periods)


def moving_std(x: Array, w: int) -> Array:
    """Standard deviation of each column over a centred window of ``w`` samples (N, C)."""
    n = len(x)
    w = max(2, min(w, n))
    xc = x - x.mean(axis=0)
    c1 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(xc, axis=0)])
    c2 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(xc * xc, axis=0)])
    lo = np.clip(np.arange(n) - w // 2, 0, n - w)
    hi = lo + w
    m = (c1[hi] - c1[lo]) / w
    v = (c2[hi] - c2[lo]) / w - m * m
    out: Array = np.sqrt(np.maximum(v, 0.0))
    return out


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def find_rest(t_s: Array, accel: Array, rate: Array, opts: RestOptions | None = None
              ) -> list[RestPeriod]:
    """The rest periods of a recording (see the module docstring), in time order."""
    o = opts or RestOptions()
    n = len(t_s)
    if n < 3:
        return []
    dt = float(np.median(np.diff(t_s)))
    w = max(3, round(o.window_s / dt))
    still = (np.all(moving_std(accel, w) < o.accel_std_max, axis=1)
             & np.all(moving_std(rate, w) < o.rate_std_max, axis=1))
    trim = round(o.trim_s / dt)
    out: list[RestPeriod] = []
    for a, b in _runs(still):
        a2, b2 = a + trim, b - trim
        if b2 - a2 < 3 or t_s[b2 - 1] - t_s[a2] < o.min_rest_s - 2 * o.trim_s:
            continue
        seg = accel[a2:b2]
        third = max(1, (b2 - a2) // 3)
        drift = np.abs(seg[:third].mean(axis=0) - seg[-third:].mean(axis=0)).max()
        if drift > o.accel_drift_max:
            continue
        out.append(RestPeriod(a2, b2, float(t_s[a2]), float(t_s[b2 - 1]), seg.mean(axis=0),
                              rate[a2:b2].mean(axis=0), seg.std(axis=0)))
    if o.rate_same_max is None or len(out) < 2:
        return out
    groups: list[list[RestPeriod]] = []
    for p in out:
        for g in groups:
            if np.abs(p.rate_mean - g[0].rate_mean).max() < o.rate_same_max:
                g.append(p)
                break
        else:
            groups.append([p])
    best = max(groups, key=lambda g: sum(p.t1_s - p.t0_s for p in g))
    return [p for p in out if any(p is q for q in best)]


def group_orientations(periods: list[RestPeriod], same_deg: float = 10.0) -> list[Orientation]:
    """Rest periods grouped by the direction of their specific force (module docstring)."""
    groups: list[list[RestPeriod]] = []
    dirs: list[Array] = []
    cos_max = np.cos(np.radians(same_deg))
    for p in periods:
        u = p.accel_mean / max(float(np.linalg.norm(p.accel_mean)), 1e-9)
        for k, d in enumerate(dirs):
            if float(u @ d) > cos_max:
                groups[k].append(p)
                break
        else:
            groups.append([p])
            dirs.append(u)
    out: list[Orientation] = []
    for g in groups:
        wts = np.array([p.n for p in g], dtype=np.float64)
        a = np.sum([p.accel_mean * w for p, w in zip(g, wts, strict=True)], axis=0) / wts.sum()
        r = np.sum([p.rate_mean * w for p, w in zip(g, wts, strict=True)], axis=0) / wts.sum()
        out.append(Orientation(tuple(g), a, r))
    return out
