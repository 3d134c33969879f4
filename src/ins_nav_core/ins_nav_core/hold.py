"""Holding the node's IMU samples for the temperature of their stamp (pure; no rclpy).

:class:`TemperatureHold` sits between ``strapdown_node``'s two subscriptions and
:class:`ins_nav_core.core.NavCore`: temperatures apply by stamp in the core, so a sample must
not be processed before the temperature of its stamp has been handed in.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ins_nav_core.core import NavBlock, NavCore

__all__ = ["TemperatureHold"]


class TemperatureHold:
    """Holds IMU samples until the temperature of their stamp has been handed in (the node).

    The live node receives ``imu/data_raw`` and ``imu/temperature`` on two topics, in any
    interleaving. A sample whose stamp is beyond the newest temperature stamp (of its epoch,
    :meth:`NavCore.temperature_ready_count`) is held for at most ``wait_s`` on the caller's
    arrival clock, then processed with the latest temperature there is. Nothing is held while
    compensation is off or no temperature arrived for ``temperature_timeout_s`` (a missing
    stream: no compensation, no added latency). Time is an argument (``now_ns``, the node's
    monotonic clock); ``tag`` is the caller's per-sample value (the node: its frame id index).
    """

    def __init__(self, core: NavCore, wait_s: float) -> None:
        self.core = core
        self.wait_ns = int(wait_s * 1e9)
        self.alive_ns = int(core.config.temperature_timeout_s * 1e9)
        self._last_temp_ns: int | None = None
        self._t: list[NDArray[np.int64]] = []
        self._imu: list[NDArray[np.float64]] = []
        self._tag: list[NDArray[np.int64]] = []
        self._arr: list[NDArray[np.int64]] = []

    @property
    def held(self) -> int:
        return sum(len(t) for t in self._t)

    def add_temperature(self, t_ns: int, temp_c: float, now_ns: int) -> None:
        self.core.add_temperature(t_ns, temp_c)
        self._last_temp_ns = now_ns

    def add_imu(self, t_ns: NDArray[np.int64], imu: NDArray[np.float64],
                tag: NDArray[np.int64], now_ns: int | NDArray[np.int64]) -> None:
        """Samples that arrived at ``now_ns`` (one time, or one per sample: ``ins replay``
        passes the log times, the node's arrival clock as recorded)."""
        self._t.append(np.asarray(t_ns, dtype=np.int64))
        if len(t_ns):
            self.core.note_received(int(t_ns[-1]))
        self._imu.append(np.asarray(imu, dtype=np.float64).reshape(-1, 6))
        self._tag.append(np.asarray(tag, dtype=np.int64))
        arr = np.asarray(now_ns, dtype=np.int64)
        self._arr.append(np.full(len(t_ns), int(arr), dtype=np.int64) if arr.ndim == 0
                         else arr.copy())

    def release(self, now_ns: int) -> list[tuple[NDArray[np.int64], NavBlock]]:
        """Process every sample that may go now; returns (tags, solutions) per processed run."""
        if not self._t:
            return []
        t = np.concatenate(self._t) if len(self._t) > 1 else self._t[0]
        imu = np.concatenate(self._imu) if len(self._imu) > 1 else self._imu[0]
        tag = np.concatenate(self._tag) if len(self._tag) > 1 else self._tag[0]
        arr = np.concatenate(self._arr) if len(self._arr) > 1 else self._arr[0]
        core = self.core
        hold = (core.comp_model is not None and self.wait_ns > 0
                and self._last_temp_ns is not None
                and now_ns - self._last_temp_ns <= self.alive_ns)
        done: list[tuple[NDArray[np.int64], NavBlock]] = []
        i, n = 0, len(t)
        while i < n:
            if hold:
                ready = core.temperature_ready_count(t[i:])
                expired = int(np.searchsorted(arr[i:], now_ns - self.wait_ns, side="right"))
                c = max(ready, expired)
            else:
                c = n - i
            if c == 0:
                break
            done.append((tag[i:i + c], core.add_imu_block(t[i:i + c], imu[i:i + c])))
            i += c
        if i >= n:
            self._t, self._imu, self._tag, self._arr = [], [], [], []
        else:
            self._t, self._imu, self._tag, self._arr = [t[i:]], [imu[i:]], [tag[i:]], [arr[i:]]
        return done
