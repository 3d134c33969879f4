"""A fake of the ``nidaqmx`` boundary that NidaqmxSource uses (Task, constants, stream_readers,
errors), generating a known signal paced to the wall clock like a hardware-timed task.

Errors are the real ``nidaqmx.errors`` classes, so the source's error handling is exercised as it
would be against the driver. The sample clock is quantised like an NI timebase: the actual rate
is ``timebase / round(timebase / requested)`` (``TIMEBASE_HZ`` = 20 MHz by default, or 1 kHz in
tests that want a visibly different read-back rate).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import nidaqmx.errors as real_errors
import numpy as np

OVERRUN = -200279


@dataclass
class FakeDevice:
    """Shared state of the fake card, inspected by the tests."""

    timebase_hz: float = 20e6
    fail_create: BaseException | None = None
    overrun_at_read: int | None = None  # raise overrun_code on this read call (0-based)
    overrun_code: int = OVERRUN  # -200279; -200277 is the other code DAQmx gives for it
    fatal_at_read: int | None = None  # raise another DaqError on this read call
    overrun_gap_s: float = 0.2  # wall time "lost" in the overrun
    tasks: list[FakeTask] = field(default_factory=list)


class _Channels:
    def __init__(self) -> None:
        self.added: list[dict[str, Any]] = []

    def add_ai_voltage_chan(self, physical_channel: str, **kw: Any) -> None:
        self.added.append({"physical_channel": physical_channel, **kw})


class _Timing:
    def __init__(self, dev: FakeDevice) -> None:
        self._dev = dev
        self.requested: float | None = None
        self.sample_mode: Any = None
        self.samps_per_chan: int | None = None

    def cfg_samp_clk_timing(self, rate: float, sample_mode: Any = None,
                            samps_per_chan: int = 1000, **kw: Any) -> None:
        self.requested = rate
        self.sample_mode = sample_mode
        self.samps_per_chan = samps_per_chan

    @property
    def samp_clk_rate(self) -> float:
        assert self.requested is not None
        div = round(self._dev.timebase_hz / self.requested)
        return self._dev.timebase_hz / div


class _InStream:
    def __init__(self, task: FakeTask) -> None:
        self.task = task
        self.input_buf_size = 0


class FakeTask:
    def __init__(self, dev: FakeDevice) -> None:
        self.dev = dev
        self.ai_channels = _Channels()
        self.timing = _Timing(dev)
        self.in_stream = _InStream(self)
        self.running = False
        self.closed = False
        self.started_at: float | None = None
        self.produced = 0
        self.reads = 0
        self.starts = 0
        self._cv = threading.Condition()
        dev.tasks.append(self)

    def start(self) -> None:
        with self._cv:
            self.running = True
            self.starts += 1
            if self.started_at is None:
                self.started_at = time.monotonic()
            else:  # a restart: what was acquired meanwhile is gone (the buffer restarts)
                self.produced = int((time.monotonic() - self.started_at)
                                    * self.timing.samp_clk_rate)

    def stop(self) -> None:
        with self._cv:
            self.running = False
            self._cv.notify_all()

    def close(self) -> None:
        self.stop()
        self.closed = True


def signal_at(index: np.ndarray, n_channels: int) -> np.ndarray:
    """The known test signal: channel c at sample i reads 1.0 + 0.1·c + 1e-6·(i mod 1000) V."""
    c = np.arange(n_channels)[:, None]
    return 1.0 + 0.1 * c + 1e-6 * (index[None, :] % 1000)


class FakeReader:
    def __init__(self, in_stream: _InStream) -> None:
        self.task = in_stream.task

    def read_many_sample(self, data: np.ndarray, number_of_samples_per_channel: int = -1,
                         timeout: float = 10.0) -> int:
        task, dev = self.task, self.task.dev
        k = task.reads
        task.reads += 1
        if dev.overrun_at_read == k:
            time.sleep(dev.overrun_gap_s)
            raise real_errors.DaqError("The application is not able to keep up with the "
                                       "hardware acquisition.", dev.overrun_code)
        if dev.fatal_at_read == k:
            raise real_errors.DaqError("Device has been removed.", -88705)
        n = number_of_samples_per_channel
        rate = task.timing.samp_clk_rate
        assert task.started_at is not None
        deadline = time.monotonic() + timeout
        with task._cv:
            while True:
                if not task.running:
                    raise real_errors.DaqError("Task stopped.", -200088)
                available = int((time.monotonic() - task.started_at) * rate) - task.produced
                if available >= n:
                    break
                if time.monotonic() > deadline:
                    raise real_errors.DaqError("Wait Until Done did not indicate all samples "
                                               "were acquired.", -200284)
                task._cv.wait(timeout=max(0.001, (n - available) / rate))
        idx = np.arange(task.produced, task.produced + n)
        data[:, :n] = signal_at(idx, data.shape[0])
        task.produced += n
        return n


def make_fake(dev: FakeDevice) -> Any:
    """A namespace shaped like ``ins_daq_driver.nidaqmx_source.load_nidaqmx()``."""
    import nidaqmx.constants as constants

    def task_factory() -> FakeTask:
        if dev.fail_create is not None:
            raise dev.fail_create
        return FakeTask(dev)

    return SimpleNamespace(
        Task=task_factory,
        constants=constants,
        errors=real_errors,
        stream_readers=SimpleNamespace(AnalogMultiChannelReader=FakeReader),
    )
