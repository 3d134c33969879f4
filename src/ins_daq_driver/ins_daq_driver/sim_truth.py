"""The simulated truth on the board's sample clock, for ``sim/truth`` (pure; no rclpy).

With ``backend: sim`` the node publishes the truth the simulated board was generated from, so a
recording can compare the navigation with it (``ins_bringup.report`` reads ``sim/truth``).
Truth epochs are taken at sample instants of ``imu/data_raw``: epoch ``m`` of a truth stream at
``truth_rate_hz`` (capped at ``rate_hz``) falls on the first sample at or after
``m / truth_rate_hz``::

    sample i carries an epoch  ⇔  ⌊i·q⌋ > ⌊(i − 1)·q⌋,   q = truth_rate_hz / rate_hz

(an exact rational ``q = num / den``, so the choice does not depend on rounding and the
decimation is the same for any split of the stream into blocks). The truth of sample ``i`` is the
trajectory at simulated time ``t = i / rate_hz``, the same instant the board sampled, so its
stamp is the IMU stamp of that sample.

Frames (INTERFACE.md, REP-103/105): position ``pos_n_m`` in ENU relative to the trajectory
origin; orientation ``quat_nb`` (body→ENU) reordered to geometry_msgs (x, y, z, w); twist in the
body frame: ``vel_b = C_nbᵀ·vel_n`` and ``rate_b``. For a unit quaternion (w, u) of ``C_nb``::

    C_nbᵀ·v = v − 2w·(u × v) + 2·u × (u × v)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ins_common.errors import ConfigError

__all__ = ["TruthBlock", "TruthTap", "nav_to_body", "truth_indices"]

Array = NDArray[np.float64]


class _TruthState(Protocol):
    """What the tap reads from a truth sample (``ins_sim.trajectory.TruthState``)."""

    @property
    def pos_n_m(self) -> Array: ...

    @property
    def vel_n_m_s(self) -> Array: ...

    @property
    def quat_nb(self) -> Array: ...

    @property
    def rate_b_rad_s(self) -> Array: ...


TruthSampler = Callable[[Array], _TruthState]


def _ratio(truth_rate_hz: float, rate_hz: float) -> tuple[int, int]:
    q = (Fraction(truth_rate_hz) / Fraction(rate_hz)).limit_denominator(1_000_000)
    return q.numerator, q.denominator


def truth_indices(first_index: int, n: int, rate_hz: float,
                  truth_rate_hz: float) -> NDArray[np.int64]:
    """Sample indices in ``[first_index, first_index + n)`` that carry a truth epoch."""
    if truth_rate_hz <= 0.0 or n <= 0:
        return np.empty(0, dtype=np.int64)
    num, den = _ratio(truth_rate_hz, rate_hz)
    i = np.arange(first_index, first_index + n, dtype=np.int64)
    sel: NDArray[np.int64] = i[(i * num) // den > ((i - 1) * num) // den]
    return sel


def nav_to_body(quat_nb_wxyz: Array, v_n: Array) -> Array:
    """``C_nbᵀ·v`` for unit quaternions (N, 4; w, x, y, z) of C_nb and vectors (N, 3)."""
    w = quat_nb_wxyz[:, 0:1]
    u = quat_nb_wxyz[:, 1:4]
    t = np.cross(u, v_n)
    out: Array = v_n - 2.0 * w * t + 2.0 * np.cross(u, t)
    return out


@dataclass(frozen=True)
class TruthBlock:
    """Truth at the samples ``index`` (N,): simulated time, ENU pose, body twist."""

    index: NDArray[np.int64]
    t_s: Array
    pos_n_m: Array  # (N, 3) ENU, relative to the trajectory origin
    quat_nb_xyzw: Array  # (N, 4) body→ENU, geometry_msgs order
    vel_b_m_s: Array  # (N, 3) C_nbᵀ·vel_n
    rate_b_rad_s: Array  # (N, 3)

    def __len__(self) -> int:
        return int(self.index.shape[0])


class TruthTap:
    """Samples a truth trajectory at the truth epochs of each block of the sample stream.

    ``truth_rate_hz`` above ``rate_hz`` gives an epoch on every sample (``truth_rate_hz`` is
    then ``rate_hz``).

    The trajectory is sampled ahead for ``lookahead_s`` of samples at a time (its cost is mostly
    per call); the result does not depend on how the stream is split into blocks."""

    def __init__(self, truth: TruthSampler, rate_hz: float, truth_rate_hz: float,
                 lookahead_s: float = 0.25) -> None:
        if truth_rate_hz < 0.0:
            raise ConfigError(f"parameter 'sim_truth_rate_hz' must be >= 0, got {truth_rate_hz}")
        self.truth = truth
        self.rate_hz = float(rate_hz)
        # Epochs sit on samples: at most one per sample (a higher rate means every sample).
        self.truth_rate_hz = min(float(truth_rate_hz), self.rate_hz)
        self._lookahead = max(1, round(lookahead_s * rate_hz))
        self._cache: TruthBlock | None = None
        self._cache_start = 0  # the cache covers samples [_cache_start, _cache_end)
        self._cache_end = 0

    @property
    def enabled(self) -> bool:
        return self.truth_rate_hz > 0.0

    def _sample(self, first_index: int, n: int) -> TruthBlock:
        idx = truth_indices(first_index, n, self.rate_hz, self.truth_rate_hz)
        t_s = idx.astype(np.float64) / self.rate_hz
        if idx.size == 0:
            z3 = np.empty((0, 3))
            return TruthBlock(idx, t_s, z3, np.empty((0, 4)), z3, z3)
        s = self.truth(t_s)
        q = np.asarray(s.quat_nb, dtype=np.float64)
        return TruthBlock(
            index=idx,
            t_s=t_s,
            pos_n_m=np.asarray(s.pos_n_m, dtype=np.float64),
            quat_nb_xyzw=q[:, [1, 2, 3, 0]],
            vel_b_m_s=nav_to_body(q, np.asarray(s.vel_n_m_s, dtype=np.float64)),
            rate_b_rad_s=np.asarray(s.rate_b_rad_s, dtype=np.float64),
        )

    def block(self, first_index: int, n: int) -> TruthBlock | None:
        """Truth for the epochs among samples ``first_index … first_index + n − 1`` (or None)."""
        if not self.enabled or n <= 0:
            return None
        end = first_index + n
        c = self._cache
        if c is None or first_index < self._cache_start or end > self._cache_end:
            m = max(n, self._lookahead)
            c = self._sample(first_index, m)
            self._cache, self._cache_start, self._cache_end = c, first_index, first_index + m
        lo, hi = np.searchsorted(c.index, [first_index, end])
        if hi <= lo:
            return None
        sl = slice(int(lo), int(hi))
        return TruthBlock(c.index[sl], c.t_s[sl], c.pos_n_m[sl], c.quat_nb_xyzw[sl],
                          c.vel_b_m_s[sl], c.rate_b_rad_s[sl])
