"""Simulated truth for ``sim/truth`` (pure): epochs on IMU sample instants at the configured
rate for any split of the stream, body-frame twist, the at-rest level truth, and equality with
``make_trajectory(name).sample`` for moving scenarios."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ins_daq_driver.sim_truth import TruthBlock, TruthTap, nav_to_body, truth_indices
from ins_sim.trajectory import SCENARIOS, make_trajectory


def _splits(total: int, rng: np.random.Generator) -> list[int]:
    out: list[int] = []
    while sum(out) < total:
        out.append(int(rng.integers(1, 40)))
    out[-1] -= sum(out) - total
    return [n for n in out if n > 0]


@pytest.mark.parametrize(("rate", "truth_rate"), [(300.0, 50.0), (2000.0, 50.0), (300.0, 70.0),
                                                  (500.0, 500.0), (150.0, 1.0)])
def test_epochs_fall_on_the_first_sample_at_or_after_each_epoch(rate: float,
                                                                truth_rate: float) -> None:
    n = int(rate * 3)
    idx = truth_indices(0, n, rate, truth_rate)
    m = np.arange(len(idx))
    # epoch m sits on the first sample at or after m / truth_rate
    np.testing.assert_array_equal(idx, np.ceil(m * rate / truth_rate - 1e-9).astype(np.int64))
    assert len(idx) == round(3 * truth_rate)  # exactly the rate over whole seconds
    assert idx[0] == 0


def test_epochs_do_not_depend_on_the_block_split() -> None:
    rng = np.random.default_rng(7)
    whole = truth_indices(0, 3000, 300.0, 70.0)
    first, parts = 0, []
    for n in _splits(3000, rng):
        parts.append(truth_indices(first, n, 300.0, 70.0))
        first += n
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_truth_rate_zero_is_off_and_above_rate_is_every_sample() -> None:
    assert truth_indices(0, 100, 300.0, 0.0).size == 0
    tap = TruthTap(make_trajectory("static_level").sample, 300.0, 0.0)
    assert not tap.enabled and tap.block(0, 300) is None
    fast = TruthTap(make_trajectory("static_level").sample, 100.0, 500.0)
    assert fast.truth_rate_hz == 100.0
    b = fast.block(0, 50)
    assert b is not None
    np.testing.assert_array_equal(b.index, np.arange(50))


def test_nav_to_body_is_the_transpose_of_the_trajectory_attitude() -> None:
    """C_nbᵀ·(a_n + g) is the trajectory's own specific force (computed with its matrices)."""
    traj = make_trajectory("gyrating", rest_s=0.5)
    s = traj.sample(np.linspace(0.0, 20.0, 801))
    f_n = s.acc_n_m_s2 + np.array([0.0, 0.0, traj.gravity_m_s2])
    np.testing.assert_allclose(nav_to_body(s.quat_nb, f_n), s.specific_force_b_m_s2, atol=1e-9)
    # and a case by hand: yaw 90° (forward = north); north in the body is +x (forward)
    q = np.array([[math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]])
    np.testing.assert_allclose(nav_to_body(q, np.array([[0.0, 1.0, 0.0]])), [[1.0, 0.0, 0.0]],
                               atol=1e-12)


def test_truth_at_rest_level_is_zero_pose_and_north_heading() -> None:
    tap = TruthTap(make_trajectory("static_level").sample, 300.0, 50.0)
    b = tap.block(0, 600)
    assert b is not None and len(b) == 100
    np.testing.assert_array_equal(b.pos_n_m, np.zeros((100, 3)))
    np.testing.assert_array_equal(b.vel_b_m_s, np.zeros((100, 3)))
    np.testing.assert_array_equal(b.rate_b_rad_s, np.zeros((100, 3)))
    # geometry_msgs order (x, y, z, w): a pure yaw of +90° (body x forward = north in ENU)
    h = math.sqrt(0.5)
    np.testing.assert_allclose(b.quat_nb_xyzw, np.tile([0.0, 0.0, h, h], (100, 1)), atol=1e-15)
    np.testing.assert_array_equal(b.index, np.arange(0, 600, 6))
    np.testing.assert_allclose(b.t_s, np.arange(0, 600, 6) / 300.0)


def _concat(blocks: list[TruthBlock]) -> dict[str, np.ndarray]:
    keys = ("index", "t_s", "pos_n_m", "quat_nb_xyzw", "vel_b_m_s", "rate_b_rad_s")
    return {k: np.concatenate([getattr(b, k) for b in blocks]) for k in keys}


@pytest.mark.parametrize("name", [s for s in SCENARIOS if not s.startswith("static")])
def test_moving_truth_equals_the_trajectory_for_any_split(name: str) -> None:
    rate, truth_rate, seconds = 300.0, 50.0, 40.0
    traj = make_trajectory(name)
    tap = TruthTap(traj.sample, rate, truth_rate)
    rng = np.random.default_rng(11)
    blocks, first = [], 0
    for n in _splits(int(rate * seconds), rng):
        b = tap.block(first, n)
        if b is not None:
            assert np.all((b.index >= first) & (b.index < first + n))
            blocks.append(b)
        first += n
    got = _concat(blocks)
    np.testing.assert_array_equal(got["index"], np.arange(0, int(rate * seconds), 6))
    ref = traj.sample(got["index"] / rate)
    np.testing.assert_allclose(got["pos_n_m"], ref.pos_n_m, atol=1e-12)
    np.testing.assert_allclose(got["quat_nb_xyzw"], ref.quat_nb[:, [1, 2, 3, 0]], atol=1e-12)
    np.testing.assert_allclose(got["rate_b_rad_s"], ref.rate_b_rad_s, atol=1e-12)
    np.testing.assert_allclose(got["vel_b_m_s"], nav_to_body(ref.quat_nb, ref.vel_n_m_s),
                               atol=1e-12)
    # the scenario does move in the window (the comparison is not between zeros)
    assert np.ptp(got["quat_nb_xyzw"], axis=0).max() > 0.1
