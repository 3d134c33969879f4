"""Temperatures by stamp for :class:`ins_nav_core.core.NavCore` (pure; a mixin of the core).

A temperature is queued (:meth:`TemperatureInputs.add_temperature`) and applies from the first
IMU sample with a stamp at or after its own, in stamp order, so the solution does not depend on
the interleaving of the two topics; a backward jump of the IMU stamps (a looped bag) restarts
the temperature history. The correction relative to the reference temperature of the
initialisation goes into the state record's ``comp`` fields, which the step applies.
"""

from __future__ import annotations

import bisect
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from ins_nav_core.aiding import Aiding
    from ins_nav_core.blocks import NavCounters
    from ins_nav_core.compensation import (
        CompensationModel,
        TemperatureReference,
        TemperatureTracker,
    )
    from ins_nav_core.params import NavConfig

__all__ = ["TemperatureInputs"]

_PENDING_MAX = 100_000  # queued temperatures at most (a stream far ahead of the IMU stamps)


class TemperatureInputs:
    """The temperature queue and its application (the core's attributes it works on are
    declared here for the type checker)."""

    config: NavConfig
    temperature: TemperatureTracker
    comp_model: CompensationModel | None
    counters: NavCounters
    aiding: Aiding
    _st: NDArray[np.void]
    _t_prev_ns: int | None
    _temp_pending: list[tuple[int, float]]
    _temp_newest_ns: int | None
    #: spacing of the temperature stream: the smaller of its last two steps, ns (None: unknown)
    _temp_step_ns: int | None = None
    _temp_last_step_ns: int | None = None
    _comp_ref: TemperatureReference | None
    _aid: bool
    _temp_last: tuple[int, float] | None

    def _navigating(self) -> bool:
        raise NotImplementedError

    def add_temperature(self, t_ns: int, temp_c: float) -> None:
        """Queue a temperature sample: it applies from the first IMU sample with stamp ≥ t_ns."""
        t_ns = int(t_ns)
        if not self._plausible_temperature(t_ns, temp_c):
            self.counters.temperature_rejected += 1
            return
        pend = self._temp_pending
        if not pend or t_ns >= pend[-1][0]:
            pend.append((t_ns, temp_c))
        else:
            bisect.insort(pend, (t_ns, temp_c))
        newest = self._temp_newest_ns
        if newest is None or t_ns > newest:
            if newest is not None:
                step, last = t_ns - newest, self._temp_last_step_ns
                self._temp_step_ns = step if last is None else min(step, last)
                self._temp_last_step_ns = step
            self._temp_newest_ns = t_ns
        if len(pend) > _PENDING_MAX:
            self._apply_temperature(*pend.pop(0))

    def _plausible_temperature(self, t_ns: int, temp_c: float) -> bool:
        """Finite, inside ``plausible_temperature_*_c``, and not faster than
        ``plausible_temperature_rate_c_s`` (+ 0.5 °C for the channel's steps) from the last
        accepted one: a glitch is refused while it lasts."""
        cfg = self.config
        if not (math.isfinite(temp_c)
                and cfg.plausible_temperature_min_c <= temp_c <= cfg.plausible_temperature_max_c):
            return False
        last = self._temp_last
        if last is not None:
            dt = abs(t_ns - last[0]) * 1e-9
            if abs(temp_c - last[1]) > cfg.plausible_temperature_rate_c_s * dt + 0.5:
                return False
        self._temp_last = (t_ns, temp_c)
        return True

    @property
    def temperature_newest_ns(self) -> int | None:
        """The newest temperature stamp handed in since the last backward jump (or None)."""
        return self._temp_newest_ns

    def temperature_ready_count(self, t_ns: NDArray[np.int64]) -> int:
        """How many leading samples of ``t_ns`` (the next IMU stamps, in order) already have
        every temperature of stamp ≤ theirs handed in, judged by the newest temperature stamp of
        their epoch (after a backward jump: of the temperatures queued at stamps before it)."""
        n = len(t_ns)
        prev = self._t_prev_ns
        newest = self._temp_newest_ns
        start = 0
        while start < n:
            t0 = int(t_ns[start])
            if prev is not None and t0 < prev:  # a new epoch starts here
                cand = [t for t, _ in self._temp_pending if t <= prev]
                newest = max(cand) if cand else None
            seg = t_ns[start:]
            back = np.flatnonzero(seg[1:] < seg[:-1])
            end = n if len(back) == 0 else start + int(back[0]) + 1
            if newest is None:
                return start
            # A regular stream's next temperature is stamped newest + step: the samples before
            # that need none that has not come yet (daq_node sends each temperature before the
            # IMU sample of the same stamp), so a slow stream (imu/temperature at 5 Hz) holds
            # nothing back.
            step = self._temp_step_ns
            ok = t_ns[start:end] < newest + step if step else t_ns[start:end] <= newest
            if not ok.all():
                return start + int(np.argmin(ok))
            prev = int(t_ns[end - 1])
            start = end
        return n

    def _apply_temperatures(self, upto_ns: int) -> None:
        pend = self._temp_pending
        k = 0
        while k < len(pend) and pend[k][0] <= upto_ns:
            k += 1
        done, self._temp_pending = pend[:k], pend[k:]
        for t, c in done:
            self._apply_temperature(t, c)
        if done and self._aid and self._navigating():
            self.aiding.note_temperature(upto_ns)  # they apply from the sample at upto_ns

    def _temperature_epoch(self, t_prev_ns: int) -> None:
        """The IMU stamps jumped back from ``t_prev_ns``: the temperature history restarts;
        queued temperatures stamped after ``t_prev_ns`` belong to the old pass and are dropped,
        those before it (handed in ahead of the jump) to the new one."""
        self.temperature.reset()
        self._temp_last = None
        self._st[0]["has_temp"] = 0
        self._temp_pending = [p for p in self._temp_pending if p[0] <= t_prev_ns]
        self._temp_newest_ns = self._temp_pending[-1][0] if self._temp_pending else None
        self._temp_step_ns = self._temp_last_step_ns = None

    def _apply_temperature(self, t_ns: int, temp_c: float) -> None:
        if not self.temperature.update(t_ns, temp_c):
            self.counters.temperature_rejected += 1
            return
        s = self._st[0]
        s["t_temp_ns"] = t_ns
        s["has_temp"] = 1
        if self._comp_ref is not None and self.comp_model is not None:
            s["comp"] = self.temperature.relative_biases(self.comp_model, self._comp_ref)

    def temperature_ok(self, t_ns: int) -> bool:
        tt = self.temperature.t_ns
        return tt is not None and abs(t_ns - tt) * 1e-9 <= self.config.temperature_timeout_s
