"""The one DAQ source interface that the simulated board and the NI-DAQmx card implement (pure).

A source delivers the seven channels (ax, ay, az, wx, wy, wz, T; see ``board.CHANNEL_NAMES``) as
ADC input voltages in blocks. Each sample ``n`` (counted from 0 at start, on the sample clock)
has the stamp ``t0_ns + round(n · 1e9 / rate_hz)`` where ``rate_hz`` is the rate actually
running (read back from the device) and ``t0_ns`` the time given to :meth:`DaqSource.start`.

Contract (checked by ``tests/daq/test_source_contract.py`` against every implementation):

- ``start(t0_ns)`` once; ``rate_hz`` is valid afterwards.
- ``read()`` never blocks for long; it returns the samples that have become available since the
  previous call (``None`` when there are none). Consecutive blocks continue each other:
  ``first_index`` of a block is the previous block's ``first_index + len``, unless samples were
  lost, in which case it is larger and ``stats().dropped_samples`` counts the gap.
- ``volts`` has shape (N, 7), float64; ``t_ns`` shape (N,), int64, strictly increasing.
- A fatal source failure makes ``read()`` raise :class:`ins_common.errors.SourceUnavailableError`
  with a one-line message.
- ``stop()`` ends acquisition and frees the device; it is idempotent and safe before ``start``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["DaqBlock", "DaqSource", "SourceStats", "sample_stamps_ns"]


@dataclass(frozen=True)
class DaqBlock:
    """Consecutive samples from ``first_index`` on: stamps (N,) and ADC voltages (N, 7)."""

    first_index: int
    t_ns: NDArray[np.int64]
    volts: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])


@dataclass(frozen=True)
class SourceStats:
    """Counters of a source since start."""

    samples: int = 0
    overruns: int = 0
    dropped_samples: int = 0
    last_error: str = ""


def sample_stamps_ns(t0_ns: int, first_index: int, n: int, rate_hz: float) -> NDArray[np.int64]:
    """Sample-clock stamps ``t0 + round(i · 1e9 / rate)`` for i = first_index … first_index+n−1."""
    idx = np.arange(first_index, first_index + n, dtype=np.float64)
    stamps: NDArray[np.int64] = t0_ns + np.rint(idx * (1e9 / rate_hz)).astype(np.int64)
    return stamps


class DaqSource(ABC):
    """A source of the board's seven analog channels (see the module docstring)."""

    #: Sample rate per channel actually running, Hz (valid after start).
    rate_hz: float
    #: Short name for diagnostics ("sim", "nidaqmx").
    backend: str

    @abstractmethod
    def start(self, t0_ns: int) -> None:
        """Start acquiring; sample 0 is stamped ``t0_ns``."""

    @abstractmethod
    def read(self) -> DaqBlock | None:
        """The samples available now (non-blocking), or None."""

    @abstractmethod
    def stop(self) -> None:
        """Stop acquiring and free resources (idempotent)."""

    @abstractmethod
    def stats(self) -> SourceStats:
        """Counters since start."""
