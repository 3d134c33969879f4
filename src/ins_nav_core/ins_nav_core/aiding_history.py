"""State history and roll-back of :class:`ins_nav_core.aiding.Aiding` (pure; a mixin).

Every ``step_s`` of IMU time the filter snapshots the state record, P and its own
:class:`Dynamic` state; the navigated samples of the last ``gps_max_age_s`` are kept. A
measurement stamped before the newest sample rolls the solution back to the snapshot before its
stamp and re-navigates the kept samples (:meth:`ins_nav_core.core.NavCore.renavigate`) with every
measurement of that span in stamp order and the temperature corrections at the samples where
they first applied.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ins_nav_core.aiding_types import GpsFix

if TYPE_CHECKING:
    from ins_nav_core.aiding_types import AidingConfig, AidingCounters
    from ins_nav_core.core import NavCore

__all__ = ["Dynamic", "StateHistory", "order"]

Float = NDArray[np.float64]


@dataclass
class Dynamic:
    """What a snapshot must restore besides the state record and P."""

    next_step_ns: int = 0
    steps: list[Float] = field(default_factory=list)  # per-step sums (n, Σx 6, Σx² 6)
    acc: Float = field(default_factory=lambda: np.zeros(13))
    last_zupt_ns: int = -(2**62)
    at_rest: bool = False
    heading_aligned: bool = False
    rejections_in_row: int = 0  # position fixes refused by the gate in a row
    vel_rejections_in_row: int = 0  # velocities refused by the gate in a row
    last_update_ns: int | None = None
    last_nis: float = 0.0

    def copy(self) -> Dynamic:
        c = copy.copy(self)
        c.steps = list(self.steps)  # the arrays in it are never changed in place
        c.acc = self.acc.copy()
        return c


def order(item: tuple[int, int, Any]) -> tuple[int, int, int]:
    """Measurements apply by stamp; at one stamp the fix before the velocity, whatever order
    they arrived in (then arrival), so the solution does not depend on the arrival order."""
    return item[0], 0 if isinstance(item[2], GpsFix) else 1, item[1]


class StateHistory:
    """Snapshots, trimming to the horizon and roll-back (the attributes are the filter's)."""

    config: AidingConfig
    core: NavCore
    counters: AidingCounters
    dyn: Dynamic
    comp_events: list[tuple[int, Float, int, int, float]]
    _queue: list[tuple[int, int, Any]]
    _applied: list[tuple[int, int, Any]]
    _snaps: list[tuple[int, Any, Float, Dynamic, list[tuple[int, int, Any]]]]
    _hist_t: list[NDArray[np.int64]]
    _hist_imu: list[Float]
    _recount: set[int]
    _rerun: bool

    def _snapshot(self) -> None:
        core = self.core
        s = core._st
        # the record's bytes: copying and restoring a structured record costs 20-40 µs
        self._snaps.append((int(s[0]["t_prev_ns"]), s.view(np.uint8).copy(),
                            core.errors.P.copy(), self.dyn.copy(), list(self._applied)))

    def _trim(self, t_ns: int) -> None:
        horizon = t_ns - round(self.config.gps_max_age_s * 1e9)
        while len(self._snaps) > 1 and self._snaps[1][0] <= horizon:
            self._snaps.pop(0)
        if not self._snaps:
            return
        t0 = self._snaps[0][0]
        while self._hist_t and self._hist_t[0][-1] <= t0:
            self._hist_t.pop(0)
            self._hist_imu.pop(0)
        self._applied = [a for a in self._applied if a[0] > t0]
        while self.comp_events and self.comp_events[0][0] <= t0:
            self.comp_events.pop(0)

    def _rollback(self, t_m: int) -> None:
        """Re-navigate from the snapshot before ``t_m`` with the measurement in the queue."""
        k = max((i for i, sn in enumerate(self._snaps) if sn[0] < t_m), default=None)
        if k is None:
            return
        t_snap, st, P, dyn, applied_then = self._snaps[k]
        core = self.core
        s = core._st[0]
        keep = {"righting_on": s["righting_on"].copy()}
        redo = [a for a in self._applied if a not in applied_then]
        t_all = np.concatenate(self._hist_t) if self._hist_t else np.zeros(0, np.int64)
        imu_all = np.concatenate(self._hist_imu) if self._hist_imu else np.zeros((0, 6))
        sel = t_all > t_snap
        t_re, imu_re = t_all[sel], imu_all[sel]
        core._st.view(np.uint8)[:] = st
        for f, v in keep.items():
            core._st[0][f] = v
        core.errors.P[:] = P
        self.dyn = dyn.copy()
        self._queue = sorted(self._queue + redo, key=order)
        self._applied = list(applied_then)
        self._snaps = self._snaps[:k]
        self._hist_t = [t_all[~sel]] if (~sel).any() else []
        self._hist_imu = [imu_all[~sel]] if (~sel).any() else []
        self.counters.rollbacks += 1
        self._recount = {a[1] for a in redo}
        self._rerun = True
        try:
            core.renavigate(t_re, imu_re, [e for e in self.comp_events if e[0] > t_snap])
        finally:
            self._rerun = False
