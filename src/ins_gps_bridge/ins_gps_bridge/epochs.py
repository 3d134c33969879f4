"""Where a receiver's epochs end, learned from the sentences and the bytes' own timing (pure).

A receiver sends the sentences of one epoch (one time of fix) back to back, then is quiet until
the next epoch. An epoch is over when

1. a sentence carries another time of fix (``time``), or a sentence of the same talker *and*
   type arrives again (``repeat``; GSA, GSV and TXT come several times per epoch and never
   count);
2. the sentence that ended the receiver's last two epochs arrives again (``last``): the
   receiver's epoch structure, learned. This closes the epoch with no delay;
3. the line has been quiet — no byte at all, whatever it is — for longer than the gap
   (``quiet``): until the last sentence is known, the configured ``initial_gap_s``; once it is
   known, half the measured epoch period (quiet is then only the fallback for a lost last
   sentence or a receiver that fell silent). Never less than 1.5 × the longest pause measured
   inside recent epochs (a USB or scheduler stall), and a pause that split an epoch counts.

Time is an argument everywhere (nanoseconds of the caller's receive clock). Every decision is
made on two facts per sentence: when its first byte arrived (``start_ns``) and when its last
byte arrived (``end_ns``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable

__all__ = ["EpochClock"]


class EpochClock:
    """Byte timing and learned structure of one receiver's epochs; see the module docstring."""

    def __init__(self, initial_gap_s: float, history: int = 8, min_gap_s: float = 0.01) -> None:
        self.initial_gap_ns = int(initial_gap_s * 1e9)
        self.min_gap_ns = int(min_gap_s * 1e9)
        self._last_byte_ns: int | None = None
        self._gaps: list[tuple[int, int]] = []  # (end_ns, pause_ns) inside the open epoch
        self._quiet: deque[int] = deque(maxlen=history)  # between epochs
        self._pauses: deque[int] = deque(maxlen=history)  # longest pause inside an epoch
        self._periods: deque[int] = deque(maxlen=history)
        self._last_keys: deque[Hashable] = deque(maxlen=2)
        self.last_key: Hashable | None = None  # the learned last sentence of an epoch
        self._prev_first_ns: int | None = None
        self._prev_end_ns: int | None = None
        self.open = False

    # -- bytes ------------------------------------------------------------------------------

    def bytes_at(self, t_ns: int) -> None:
        """Some bytes (any bytes) arrived at ``t_ns``."""
        last = self._last_byte_ns
        if last is not None and t_ns > last and self.open and len(self._gaps) < 1024:
            self._gaps.append((t_ns, t_ns - last))
        if last is None or t_ns > last:
            self._last_byte_ns = t_ns

    @property
    def last_byte_ns(self) -> int | None:
        return self._last_byte_ns

    def quiet_since_ns(self, now_ns: int) -> int:
        return 0 if self._last_byte_ns is None else now_ns - self._last_byte_ns

    # -- epochs -----------------------------------------------------------------------------

    def opened(self, start_ns: int) -> None:
        """An epoch began with a sentence whose first byte arrived at ``start_ns``."""
        if self._prev_end_ns is not None and start_ns > self._prev_end_ns:
            self._quiet.append(start_ns - self._prev_end_ns)
        if self._prev_first_ns is not None and start_ns > self._prev_first_ns:
            self._periods.append(start_ns - self._prev_first_ns)
        self._prev_first_ns = start_ns
        self._gaps = [(e, g) for e, g in self._gaps if e > start_ns]
        self.open = True

    def closed(self, end_ns: int, last_key: Hashable | None, boundary_ns: int | None,
               by_content: bool) -> None:
        """The open epoch ended; its last sentence (``last_key``) ended at ``end_ns``.

        ``boundary_ns``: first byte of the sentence that began the next epoch (when that is what
        closed it); pauses after it belong to the next epoch. ``by_content``: closed because of
        what the receiver sent (time, repeat, last), not because of quiet.
        """
        inside = [g for e, g in self._gaps if boundary_ns is None or e < boundary_ns]
        self._pauses.append(max(inside, default=0))
        self._gaps = [(e, g) for e, g in self._gaps if boundary_ns is not None and e > boundary_ns]
        self._prev_end_ns = end_ns
        self.open = False
        del by_content  # a quiet close is confirmed or undone (split) by what follows
        if last_key is not None:
            self._last_keys.append(last_key)
            if len(self._last_keys) == 2 and self._last_keys[0] == self._last_keys[1]:
                self.last_key = last_key

    def split(self, pause_ns: int) -> None:
        """Sentences of an epoch already closed arrived after ``pause_ns`` of quiet: the epoch
        had been closed too early. Forget the learned last sentence; the pause counts as one
        inside an epoch, so the quiet gap grows past it."""
        self.last_key = None
        self._last_keys.clear()
        self._pauses.append(pause_ns)

    def is_last(self, key: Hashable) -> bool:
        return self.last_key is not None and key == self.last_key

    def gap_ns(self) -> int:
        """The quiet time after which the open epoch is over."""
        pauses = int(1.5 * max(self._pauses, default=0))
        if self.last_key is None or not self._periods:
            return max(self.initial_gap_ns, pauses)
        periods = sorted(self._periods)
        return max(periods[len(periods) // 2] // 2, pauses, self.min_gap_ns)

    def learned(self) -> dict[str, object]:
        """What has been learned (for /diagnostics)."""
        periods = sorted(self._periods)
        return {
            "epoch_gap_ms": round(self.gap_ns() / 1e6, 1),
            "epoch_period_ms": round(periods[len(periods) // 2] / 1e6, 1) if periods else "-",
            "epoch_quiet_ms": round(min(self._quiet) / 1e6, 1) if self._quiet else "-",
            "epoch_last_sentence": "-" if self.last_key is None else _key_name(self.last_key),
        }


def _key_name(key: Hashable) -> str:
    if isinstance(key, tuple):
        parts = [k for k in key if isinstance(k, str)]
        if parts[:1] == ["P"]:  # proprietary: its address alone
            parts = parts[1:]
        return "".join(parts)
    return str(key)
