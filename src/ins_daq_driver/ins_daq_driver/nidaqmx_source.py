"""The NI-DAQmx source: the real card (pure of rclpy; talks to ``nidaqmx`` only).

One task with the seven AI voltage channels of the board file (``<device>/<physical_channel>``,
terminal configuration and the ADC range from the board file), hardware-timed continuous
sampling at ``rate_hz``, an input buffer of at least ``buffer_s`` seconds. A reader thread calls
``AnalogMultiChannelReader.read_many_sample`` into a preallocated (7, n) array, ``n`` =
``read_period_s`` of samples, and queues copies for :meth:`NidaqmxSource.read`. The rate
actually running is read back from the device (``task.timing.samp_clk_rate``) and used for the
stamps ``t0 + n / rate`` (sample clock), ``t0`` taken when the task starts.

Overrun policy (DAQmx error -200279, the buffer was overwritten before it was read): the event
is counted and reported on ``/diagnostics`` (WARN); the task is stopped and started again, the
sample counter is re-anchored to the sample clock's elapsed time so stamps stay on the sample
grid of the original ``t0``, and the skipped samples are counted in ``dropped_samples`` (the next
block's ``first_index`` jumps by that many). Data already queued is never discarded. Any other
DAQmx error stops acquisition and the next :meth:`read` raises ``SourceUnavailableError``.

With no NI-DAQmx driver installed, ``start`` raises ``SourceUnavailableError`` with one line.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np

from ins_common.errors import SourceUnavailableError
from ins_daq_driver.board import Board
from ins_daq_driver.source import DaqBlock, DaqSource, SourceStats, sample_stamps_ns

__all__ = ["OVERRUN_ERROR_CODES", "NidaqmxSource", "load_nidaqmx"]

#: DAQmx error codes that mean "the input buffer was overwritten" (samples lost).
OVERRUN_ERROR_CODES = (-200279, -200277)


def load_nidaqmx() -> Any:
    """The parts of the ``nidaqmx`` package the source uses, as one namespace."""
    import nidaqmx
    import nidaqmx.constants
    import nidaqmx.errors
    import nidaqmx.stream_readers

    return SimpleNamespace(Task=nidaqmx.Task, constants=nidaqmx.constants,
                           errors=nidaqmx.errors, stream_readers=nidaqmx.stream_readers)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:300]


class NidaqmxSource(DaqSource):
    """The board on an NI-DAQmx card (see the module docstring)."""

    backend = "nidaqmx"

    def __init__(
        self,
        board: Board,
        device: str,
        rate_hz: float,
        buffer_s: float = 10.0,
        read_period_s: float = 0.05,
        timeout_s: float = 2.0,
        daq: Any = None,
        clock_ns: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        self.board = board
        self.device = device
        self.requested_rate_hz = float(rate_hz)
        self.rate_hz = float(rate_hz)
        self.buffer_s = max(10.0, float(buffer_s))
        self.read_period_s = float(read_period_s)
        self.timeout_s = float(timeout_s)
        self._daq = daq
        self._clock = clock_ns
        self._task: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._queue: deque[DaqBlock] = deque()
        self._t0_ns = 0
        self._mono0 = 0
        self._next_index = 0
        self._samples = 0
        self._overruns = 0
        self._dropped = 0
        self._error = ""
        self._fatal = False

    # --- set-up -------------------------------------------------------------------------

    def _open(self) -> Any:
        daq = self._daq if self._daq is not None else load_nidaqmx()
        self._daq = daq
        try:
            task = daq.Task()
        except daq.errors.DaqNotFoundError:
            raise SourceUnavailableError(
                "NI-DAQmx driver not found: install NI-DAQmx (or use backend:=sim)"
            ) from None
        except daq.errors.Error as exc:
            raise SourceUnavailableError(
                f"cannot create an NI-DAQmx task: {_one_line(exc)}") from None
        try:
            terminal = getattr(daq.constants.TerminalConfiguration, self.board.terminal_config)
            for ch in self.board.channels:
                task.ai_channels.add_ai_voltage_chan(
                    f"{self.device}/{ch.physical_channel}",
                    name_to_assign_to_channel=ch.name,
                    terminal_config=terminal,
                    min_val=self.board.v_min,
                    max_val=self.board.v_max,
                )
            buf = math.ceil(self.buffer_s * self.requested_rate_hz)
            task.timing.cfg_samp_clk_timing(
                self.requested_rate_hz,
                sample_mode=daq.constants.AcquisitionType.CONTINUOUS,
                samps_per_chan=buf,
            )
            task.in_stream.input_buf_size = buf
            self.rate_hz = float(task.timing.samp_clk_rate)
            if not self.rate_hz > 0:
                raise SourceUnavailableError(f"device reports a sample rate of {self.rate_hz}")
        except daq.errors.Error as exc:
            task.close()
            raise SourceUnavailableError(
                f"NI-DAQmx set-up on device '{self.device}' failed: {_one_line(exc)}"
            ) from None
        return task

    def start(self, t0_ns: int) -> None:
        if self._task is not None:
            raise RuntimeError("NidaqmxSource.start called twice")
        task = self._open()
        self._task = task
        self._n_chunk = max(1, round(self.read_period_s * self.rate_hz))
        self._buf = np.zeros((len(self.board.channels), self._n_chunk), dtype=np.float64)
        self._reader = self._daq.stream_readers.AnalogMultiChannelReader(task.in_stream)
        try:
            task.start()
        except self._daq.errors.Error as exc:
            task.close()
            self._task = None
            raise SourceUnavailableError(f"NI-DAQmx start failed: {_one_line(exc)}") from None
        self._t0_ns = int(t0_ns)
        self._mono0 = self._clock()
        self._thread = threading.Thread(target=self._run, name="nidaqmx-reader", daemon=True)
        self._thread.start()

    # --- reader thread -----------------------------------------------------------------

    def _run(self) -> None:
        errors = self._daq.errors
        while not self._stop.is_set():
            try:
                n = self._reader.read_many_sample(
                    self._buf, number_of_samples_per_channel=self._n_chunk,
                    timeout=self.read_period_s + self.timeout_s)
            except errors.DaqError as exc:
                if self._stop.is_set():
                    return
                if getattr(exc, "error_code", None) in OVERRUN_ERROR_CODES:
                    self._handle_overrun(exc)
                    continue
                self._fail(f"NI-DAQmx read failed: {_one_line(exc)}")
                return
            except Exception as exc:  # a driver failure must not kill the thread silently
                self._fail(f"NI-DAQmx read failed: {_one_line(exc)}")
                return
            n = int(n) if n is not None else self._n_chunk
            if n <= 0:
                continue
            first = self._next_index
            block = DaqBlock(first, sample_stamps_ns(self._t0_ns, first, n, self.rate_hz),
                             self._buf[:, :n].T.copy())
            with self._lock:
                self._queue.append(block)
                self._next_index = first + n
                self._samples += n

    def _handle_overrun(self, exc: BaseException) -> None:
        """Policy: count, restart the task, re-anchor the counter to the elapsed sample clock."""
        with self._lock:
            self._overruns += 1
            self._error_overrun = _one_line(exc)
        try:
            self._task.stop()
            self._task.start()
        except self._daq.errors.Error as exc2:
            self._fail(f"NI-DAQmx restart after overrun failed: {_one_line(exc2)}")
            self._stop.set()
            return
        elapsed_ns = self._clock() - self._mono0
        anchored = round(elapsed_ns * self.rate_hz / 1e9)
        with self._lock:
            if anchored > self._next_index:
                self._dropped += anchored - self._next_index
                self._next_index = anchored

    def _fail(self, message: str) -> None:
        with self._lock:
            self._error = message
            self._fatal = True

    # --- interface ---------------------------------------------------------------------

    def read(self) -> DaqBlock | None:
        with self._lock:
            if self._queue:
                blocks = list(self._queue)
                self._queue.clear()
            else:
                blocks = []
            fatal, error = self._fatal, self._error
        if not blocks:
            if fatal:
                raise SourceUnavailableError(error)
            return None
        if len(blocks) == 1:
            return blocks[0]
        # Merge only runs of contiguous blocks; a gap (overrun) starts a new block later.
        out = [blocks[0]]
        for b in blocks[1:]:
            last = out[-1]
            if b.first_index == last.first_index + len(last):
                out[-1] = DaqBlock(last.first_index, np.concatenate([last.t_ns, b.t_ns]),
                                   np.concatenate([last.volts, b.volts]))
            else:
                out.append(b)
        if len(out) > 1:
            with self._lock:
                self._queue.extendleft(reversed(out[1:]))
        return out[0]

    def stop(self) -> None:
        self._stop.set()
        thread, self._thread = self._thread, None
        task, self._task = self._task, None
        if task is not None:
            errors = self._daq.errors
            with contextlib.suppress(errors.Error):
                task.stop()
        if thread is not None:
            thread.join(timeout=self.read_period_s + self.timeout_s + 1.0)
        if task is not None:
            with contextlib.suppress(self._daq.errors.Error):
                task.close()

    def stats(self) -> SourceStats:
        with self._lock:
            return SourceStats(samples=self._samples, overruns=self._overruns,
                               dropped_samples=self._dropped, last_error=self._error)
