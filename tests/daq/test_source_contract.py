"""One contract suite (ins_daq_driver.source) run against both DAQ sources: the simulated board
and the NI-DAQmx source on a fake at the nidaqmx boundary (tests/daq/fake_nidaqmx.py)."""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterator
from types import SimpleNamespace
from typing import Any

import nidaqmx.errors
import numpy as np
import pytest
from fake_nidaqmx import FakeDevice, FakeReader, make_fake, signal_at

from harness import repo_root
from ins_common.errors import SourceUnavailableError
from ins_daq_driver.board import Board, load_board
from ins_daq_driver.nidaqmx_source import NidaqmxSource
from ins_daq_driver.sim_source import SimBoard, SimSource
from ins_daq_driver.source import DaqBlock, DaqSource
from ins_sim.trajectory import make_trajectory

RATE = 500.0
T0_NS = 1_700_000_000_000_000_000


@pytest.fixture(scope="module")
def board() -> Board:
    return load_board(repo_root() / "config" / "board_eth2000.yaml")


def _sim(board: Board) -> DaqSource:
    return SimSource(SimBoard(board, make_trajectory("static_level").sample, RATE, seed=1))


def _ni(board: Board) -> DaqSource:
    return NidaqmxSource(board, "Dev1", RATE, read_period_s=0.02, daq=make_fake(FakeDevice()))


FACTORIES: dict[str, Callable[[Board], DaqSource]] = {"sim": _sim, "nidaqmx": _ni}


@pytest.fixture(params=sorted(FACTORIES))
def source(request: pytest.FixtureRequest, board: Board) -> Iterator[DaqSource]:
    src = FACTORIES[request.param](board)
    try:
        yield src
    finally:
        src.stop()


def _collect(src: DaqSource, seconds: float) -> list[DaqBlock]:
    blocks: list[DaqBlock] = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        b = src.read()
        if b is not None:
            blocks.append(b)
        time.sleep(0.005)
    return blocks


def test_blocks_are_contiguous_on_the_sample_clock(source: DaqSource, board: Board) -> None:
    source.stop()  # stop before start is harmless
    fresh = FACTORIES[source.backend](board)
    try:
        fresh.start(T0_NS)
        assert fresh.rate_hz > 0
        blocks = _collect(fresh, 0.6)
        assert blocks, "no samples in 0.6 s"
        expected = 0
        for b in blocks:
            assert b.first_index == expected
            assert b.volts.shape == (len(b), 7) and b.volts.dtype == np.float64
            assert b.t_ns.dtype == np.int64
            idx = np.arange(b.first_index, b.first_index + len(b))
            np.testing.assert_array_equal(b.t_ns, T0_NS + np.rint(idx * 1e9 / fresh.rate_hz))
            assert np.all(b.volts >= board.v_min) and np.all(b.volts <= board.v_max)
            expected += len(b)
        stamps = np.concatenate([b.t_ns for b in blocks])
        assert np.all(np.diff(stamps) > 0)
        assert fresh.stats().samples >= expected
        assert fresh.stats().dropped_samples == 0 and fresh.stats().overruns == 0
    finally:
        fresh.stop()


def test_delivers_about_the_rate(source: DaqSource) -> None:
    """Loose sanity of pacing (the figure itself is measured in bench/bench_daq.py)."""
    source.start(T0_NS)
    t0 = time.monotonic()
    n = sum(len(b) for b in _collect(source, 1.0))
    elapsed = time.monotonic() - t0
    assert 0.5 * RATE * elapsed < n < 1.5 * RATE * elapsed + 50


def test_stop_is_clean_and_idempotent(source: DaqSource) -> None:
    source.start(T0_NS)
    _collect(source, 0.1)
    source.stop()
    source.stop()
    time.sleep(0.05)
    # After stop nothing new arrives (at most what was queued before).
    tail = [source.read() for _ in range(3)]
    assert all(b is None for b in tail[1:])


# --------------------------------------------------------------------- NI-specific behaviour


def test_ni_configures_one_task_with_seven_channels(board: Board) -> None:
    dev = FakeDevice(timebase_hz=1000.0)  # 1 kHz timebase: 300 Hz runs at 1000/3 Hz
    src = NidaqmxSource(board, "Dev3", 300.0, buffer_s=12.0, read_period_s=0.02,
                        daq=make_fake(dev))
    try:
        src.start(T0_NS)
        (task,) = dev.tasks
        assert [c["physical_channel"] for c in task.ai_channels.added] == [
            f"Dev3/{c.physical_channel}" for c in board.channels]
        assert all(c["min_val"] == 0.0 and c["max_val"] == 5.0 for c in task.ai_channels.added)
        assert task.timing.sample_mode.name == "CONTINUOUS"
        assert task.in_stream.input_buf_size >= 10 * 300
        assert src.rate_hz == pytest.approx(1000.0 / 3.0)  # read back, not the request
        blocks = _collect(src, 0.4)
        b = blocks[0]
        np.testing.assert_allclose(b.volts.T, signal_at(np.arange(len(b)), 7))
        np.testing.assert_array_equal(b.t_ns, T0_NS + np.rint(np.arange(len(b)) * 3e9 / 1000))
    finally:
        src.stop()
    assert task.closed and not task.running


@pytest.mark.parametrize(("asked", "seconds"), [(2.0, 10.0), (9.5, 10.0), (12.0, 12.0)])
def test_ni_input_buffer_holds_at_least_10_s(board: Board, asked: float, seconds: float) -> None:
    """The README's "a buffer of ≥ 10 s": a smaller buffer_s is raised to 10 s of samples."""
    dev = FakeDevice()
    src = NidaqmxSource(board, "Dev1", 300.0, buffer_s=asked, read_period_s=0.02,
                        daq=make_fake(dev))
    try:
        src.start(T0_NS)
        assert dev.tasks[0].in_stream.input_buf_size == math.ceil(seconds * 300.0)
    finally:
        src.stop()


@pytest.mark.parametrize("code", [-200279, -200277])  # not the module constant itself
def test_ni_overrun_is_counted_restarted_and_reanchored(board: Board, code: int) -> None:
    """Either DAQmx code for samples overwritten before they were read (-200279, -200277)."""
    dev = FakeDevice(overrun_at_read=3, overrun_gap_s=0.3, overrun_code=code)
    src = NidaqmxSource(board, "Dev1", 1000.0, read_period_s=0.02, daq=make_fake(dev))
    try:
        src.start(T0_NS)
        blocks = _collect(src, 1.0)
        st = src.stats()
        assert st.overruns == 1 and not st.last_error
        # 3 reads of 20 samples, then ~0.3 s lost; the gap shows in first_index and stats.
        gaps = [b.first_index - (a.first_index + len(a)) for a, b in itertools.pairwise(blocks)]
        lost = sum(g for g in gaps if g > 0)
        assert lost == st.dropped_samples
        assert 250 <= lost <= 450
        assert dev.tasks[0].starts == 2
        # Stamps stay on the original sample grid after the restart.
        last = blocks[-1]
        assert last.t_ns[0] == T0_NS + round(last.first_index * 1e9 / src.rate_hz)
    finally:
        src.stop()


def test_ni_fatal_error_raises_one_line(board: Board) -> None:
    dev = FakeDevice(fatal_at_read=2)
    src = NidaqmxSource(board, "Dev1", 500.0, read_period_s=0.02, daq=make_fake(dev))
    try:
        src.start(T0_NS)
        with pytest.raises(SourceUnavailableError) as info:
            for _ in range(200):
                src.read()
                time.sleep(0.01)
        msg = str(info.value)
        assert "\n" not in msg and "Device has been removed" in msg
        assert "Device has been removed" in src.stats().last_error
    finally:
        src.stop()


def test_ni_without_driver_is_one_clear_line(board: Board) -> None:
    """The real nidaqmx package on this machine has no driver: DaqNotFoundError."""
    src = NidaqmxSource(board, "Dev1", 300.0)
    with pytest.raises(SourceUnavailableError) as info:
        src.start(T0_NS)
    assert "NI-DAQmx driver not found" in str(info.value)
    assert "\n" not in str(info.value)
    src.stop()


def test_ni_bad_device_is_one_line(board: Board) -> None:
    import nidaqmx.errors

    class BadChannels(FakeDevice):
        pass

    dev = BadChannels()
    fake = make_fake(dev)
    orig = fake.Task

    def task() -> object:
        t = orig()

        def fail(*_a: object, **_k: object) -> None:
            raise nidaqmx.errors.DaqError("Device identifier is invalid.\nDevice: Dev9", -200220)

        t.ai_channels.add_ai_voltage_chan = fail  # type: ignore[attr-defined]
        return t

    fake.Task = task
    src = NidaqmxSource(board, "Dev9", 300.0, daq=fake)
    with pytest.raises(SourceUnavailableError) as info:
        src.start(T0_NS)
    assert "Dev9" in str(info.value) and "\n" not in str(info.value)
    assert dev.tasks[0].closed


def test_fake_is_shaped_like_the_real_package() -> None:
    """The fake only offers names that exist in the real nidaqmx (the boundary is honest)."""
    import nidaqmx
    import nidaqmx.stream_readers

    assert hasattr(nidaqmx, "Task")
    assert hasattr(nidaqmx.stream_readers.AnalogMultiChannelReader, "read_many_sample")
    assert issubclass(nidaqmx.errors.DaqNotFoundError, nidaqmx.errors.Error)
    real_task_attrs = {"ai_channels", "timing", "in_stream", "start", "stop", "close"}
    assert real_task_attrs <= set(dir(nidaqmx.Task))


# ------------------------------------ NI cases the mutation run of nidaqmx_source found untested


def _with_reader(dev: FakeDevice, reader: type[FakeReader]) -> Any:
    fake = make_fake(dev)
    fake.stream_readers = SimpleNamespace(AnalogMultiChannelReader=reader)
    return fake


def test_ni_blocks_queued_while_nobody_reads_are_all_delivered(board: Board) -> None:
    """Nobody reads (a stalled node): three chunks, an overrun, then chunks again queue up.
    After stop, read() hands them all out: the contiguous ones merged into one block,
    the rest after the gap in a second block, then None."""
    dev = FakeDevice(overrun_at_read=3, overrun_gap_s=0.3)
    src = NidaqmxSource(board, "Dev1", 1000.0, read_period_s=0.02, daq=make_fake(dev))
    try:
        src.start(T0_NS)
        deadline = time.monotonic() + 20.0  # a condition, not a fixed time: loaded machines
        while not (src.stats().overruns == 1 and src.stats().samples > 60) \
                and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.1)
    finally:
        src.stop()  # data already queued is kept
    st = src.stats()
    blocks = []
    while (b := src.read()) is not None:
        blocks.append(b)
    assert st.overruns == 1 and st.dropped_samples > 0
    assert [b.first_index for b in blocks] == [0, 60 + st.dropped_samples]
    assert len(blocks[0]) == 60 and sum(len(b) for b in blocks) == st.samples
    np.testing.assert_allclose(blocks[0].volts.T, signal_at(np.arange(60), 7))
    for b in blocks:
        idx = np.arange(b.first_index, b.first_index + len(b))
        np.testing.assert_array_equal(b.t_ns, T0_NS + np.rint(idx * 1e9 / src.rate_hz))


def test_ni_a_driver_read_of_no_samples_delivers_no_block(board: Board) -> None:
    """A read that returns 0 samples (nothing acquired) adds nothing: read() gives None, never
    an empty block."""

    class EmptyAfterThree(FakeReader):
        def read_many_sample(self, data: np.ndarray, number_of_samples_per_channel: int = -1,
                             timeout: float = 10.0) -> int:
            if self.task.reads >= 3:
                self.task.reads += 1
                time.sleep(0.005)
                return 0
            return super().read_many_sample(data, number_of_samples_per_channel, timeout)

    src = NidaqmxSource(board, "Dev1", 500.0, read_period_s=0.02,
                        daq=_with_reader(FakeDevice(), EmptyAfterThree))
    try:
        src.start(T0_NS)
        blocks = _collect(src, 0.4)
    finally:
        src.stop()
    assert all(len(b) > 0 for b in blocks)
    assert sum(len(b) for b in blocks) == src.stats().samples == 30  # 3 reads of 10 samples


def test_ni_stop_waits_for_a_read_in_progress_before_closing_the_task(board: Board) -> None:
    """A driver read that stop does not interrupt (it returns only at its own timeout, here
    1.5 s): stop waits for the reader (up to read period + timeout + 1 s = 2.02 s) and closes
    the task only after the read has returned."""
    seen: dict[str, bool] = {}

    class Stuck(FakeReader):
        def read_many_sample(self, data: np.ndarray, number_of_samples_per_channel: int = -1,
                             timeout: float = 10.0) -> int:
            if self.task.reads >= 2:
                self.task.reads += 1
                time.sleep(1.5)
                seen["closed during the read"] = self.task.closed
                raise nidaqmx.errors.DaqError("Wait Until Done did not indicate all samples "
                                              "were acquired.", -200284)
            return super().read_many_sample(data, number_of_samples_per_channel, timeout)

    dev = FakeDevice()
    src = NidaqmxSource(board, "Dev1", 500.0, read_period_s=0.02, timeout_s=1.0,
                        daq=_with_reader(dev, Stuck))
    src.start(T0_NS)
    deadline = time.monotonic() + 2.0
    while dev.tasks[0].reads < 3 and time.monotonic() < deadline:
        time.sleep(0.005)
    assert dev.tasks[0].reads == 3, "the stuck read did not begin"
    src.stop()
    while "closed during the read" not in seen and time.monotonic() < deadline + 3.0:
        time.sleep(0.01)
    assert seen == {"closed during the read": False}
    assert dev.tasks[0].closed


def test_ni_default_read_period_is_50_ms(board: Board) -> None:
    """Without ``read_period_s`` the driver is asked for 50 ms of samples per read (50 at
    1 kHz), with the read period plus the 2 s ``timeout_s`` as its timeout."""
    calls: list[tuple[int, float]] = []

    class Recording(FakeReader):
        def read_many_sample(self, data: np.ndarray, number_of_samples_per_channel: int = -1,
                             timeout: float = 10.0) -> int:
            calls.append((number_of_samples_per_channel, timeout))
            return super().read_many_sample(data, number_of_samples_per_channel, timeout)

    src = NidaqmxSource(board, "Dev1", 1000.0, daq=_with_reader(FakeDevice(), Recording))
    try:
        src.start(T0_NS)
        blocks = _collect(src, 0.3)
    finally:
        src.stop()
    assert calls and all(c == (50, pytest.approx(2.05)) for c in calls)
    assert blocks and all(len(b) % 50 == 0 for b in blocks)
