"""When ``daq_node`` publishes: batches sized by a latency budget, ticks on the sample clock
(pure; no rclpy).

A sample waits from its stamp until the tick that publishes it. With ticks every ``k`` samples,
placed ``margin`` after the last sample of each batch is due, the first sample of a batch waits
``(k − 1) / rate + margin`` and the others less, so the budget ``B`` gives the largest batch

    k = max(1, floor((B − margin) · rate) + 1)

(300 Hz, B = 2 ms: k = 1, a tick per sample; 2 kHz: k = 4, a tick every 2 ms; B = 20 ms: the
former fixed 20 ms batches). Fewer, larger batches cost less CPU per sample (the publish calls
stay; the per-tick work is shared).

``daq_node``'s publisher thread sleeps until :meth:`Pacing.first_tick_ns` after its previous
tick, computed from the sample clock each time (so the ticks never slip against it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["DEFAULT_MARGIN_S", "Pacing"]

#: A tick comes this long after the last sample of its batch is due (clock granularity,
#: scheduling), s.
DEFAULT_MARGIN_S = 0.0002


@dataclass(frozen=True)
class Pacing:
    """Batch size and tick placement for ``rate_hz`` and ``budget_s`` (see the module)."""

    rate_hz: float
    budget_s: float
    margin_s: float = DEFAULT_MARGIN_S

    @property
    def batch(self) -> int:
        """Samples per tick."""
        return max(1, math.floor((self.budget_s - self.margin_s) * self.rate_hz) + 1)

    @property
    def period_s(self) -> float:
        return self.batch / self.rate_hz

    @property
    def period_ns(self) -> int:
        """The timer period (whole nanoseconds)."""
        return max(1, round(self.period_s * 1e9))

    def _base_ns(self, mono0_ns: int) -> float:
        """The steady-clock instant of tick 0: the last sample of the first batch is due."""
        return mono0_ns + ((self.batch - 1) / self.rate_hz + self.margin_s) * 1e9

    def first_tick_ns(self, now_ns: int, mono0_ns: int) -> int:
        """The first tick instant at or after ``now_ns`` (sample 0 due at ``mono0_ns``)."""
        base = self._base_ns(mono0_ns)
        p = self.period_s * 1e9
        m = max(0, math.ceil((now_ns - base) / p))
        return math.ceil(base + m * p)
