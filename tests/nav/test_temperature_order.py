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
