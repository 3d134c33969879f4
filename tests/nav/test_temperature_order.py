"""Temperatures apply by stamp: the solution does not depend on how the two streams interleave,
and a backward jump restarts the temperature history (no rejected samples after a loop)."""

from __future__ import annotations

import numpy as np
from navdata import compensation, make_config, sim_board_imu

from ins_nav_core.core import NavCore


def _run(loops: int = 1) -> tuple[np.ndarray, NavCore]:
    d = sim_board_imu("gyrating", 9.0, seed=3, rest_s=5.5)
    assert d.temp_c is not None
    core = NavCore(make_config(mechanisation="quaternion"), compensation())
    imu = np.hstack([d.accel, d.rate])
    rows = []
    for _ in range(loops):
        for s in range(0, len(d.t_ns), 30):  # a temperature every 30 samples, stamped with one
            blk_t, blk = d.t_ns[s:s + 30], imu[s:s + 30]
            core.add_temperature(int(d.t_ns[s]), float(d.temp_c[s]))
            b = core.add_imu_block(blk_t, blk)
            rows.append(b.out[b.valid])
    return np.concatenate(rows), core


def test_solution_is_independent_of_the_interleaving() -> None:
    a, ca = _run()
    # The same run with every temperature handed in before the first IMU sample: applied on
    # arrival they would all act from the start; applied by stamp, nothing changes.
    d = sim_board_imu("gyrating", 9.0, seed=3, rest_s=5.5)
    assert d.temp_c is not None
    core = NavCore(make_config(mechanisation="quaternion"), compensation())
    imu = np.hstack([d.accel, d.rate])
    for s in range(0, len(d.t_ns), 30):  # all temperatures of the run handed in ahead
        core.add_temperature(int(d.t_ns[s]), float(d.temp_c[s]))
    b = core.add_imu_block(d.t_ns, imu)
    assert ca.compensating and core.compensating
    assert np.array_equal(a, b.out[b.valid])
    assert ca.counters.temperature_rejected == core.counters.temperature_rejected == 0


def test_loop_repeats_the_solution_with_compensation() -> None:
    one, _ = _run(loops=1)
    two, core = _run(loops=2)
    assert core.counters.resets_backwards == 1 and core.counters.temperature_rejected == 0
    assert np.array_equal(two[:len(one)], one) and np.array_equal(two[len(one):], one)


def test_a_slow_regular_temperature_stream_holds_no_sample_back() -> None:
    """imu/temperature at 5 Hz (daq_node's default), each sent before the IMU sample of its
    stamp: once the stream's step is known, every IMU sample before the next expected
    temperature stamp is ready (nothing waits for temperature_sync_wait_s); a sample at or after
    it waits for that temperature."""
    core = NavCore(make_config(), compensation())
    step = 200_000_000
    imu_t = np.arange(0, 3 * step, 10_000_000, dtype=np.int64)  # 100 Hz over 0.6 s
    core.add_temperature(0, 25.0)
    assert core.temperature_ready_count(imu_t) == 1  # step unknown yet: only t ≤ newest
    core.add_temperature(step, 25.0)
    core.add_temperature(2 * step, 25.0)
    ready = core.temperature_ready_count(imu_t)
    assert ready == int(np.searchsorted(imu_t, 3 * step))  # all before the next one (0.6 s)
    later = np.array([3 * step, 3 * step + 10_000_000], dtype=np.int64)
    assert core.temperature_ready_count(later) == 0
