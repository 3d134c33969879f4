"""The compiled block loop (NavCore.add_imu_block, step.py) against the per-sample path
path (NavCore.add_imu): the same solution to 1e-9 on the zero-test trajectories and on the
simulated board, in both mechanisations, with every event (gap, backward jump, duplicate,
non-finite, temperature loss, reset, righting switch) falling inside a block."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from navdata import ImuData, compensation, make_config, perfect_imu, sim_board_imu

from ins_nav_core.core import NavCore, NavOutput
from ins_sim.trajectory import make_trajectory

MECHS = ("euler", "quaternion")
TOL = 1e-9


def _rows(outs: list[NavOutput | None]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ok = np.array([o is not None for o in outs])
    v = [o for o in outs if o is not None]
    out = np.array([(*o.pos_n_m, *o.vel_n_m_s, *o.vel_b_m_s, *o.quat_nb, *o.euler_rad,
                     *o.rate_b_rad_s, *o.accel_b_m_s2) for o in v]).reshape(-1, 22)
    cov = np.array([(*o.pose_cov, *o.twist_cov, *o.attitude_cov, o.rate_cov[0], o.accel_cov[0])
                    for o in v]).reshape(-1, 83)
    return ok, out, cov


def _reference(core: NavCore, d: ImuData, temp_every: int) -> list[NavOutput | None]:
    res: list[NavOutput | None] = []
    for i in range(len(d.t_ns)):
        if d.temp_c is not None and i % temp_every == 0:
            core.add_temperature(int(d.t_ns[i]), float(d.temp_c[i]))
        a, w = d.accel[i].tolist(), d.rate[i].tolist()
        res.append(core.add_imu(int(d.t_ns[i]), *a, *w))
    return res


def _blocks(core: NavCore, d: ImuData, temp_every: int, block: int
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    imu = np.hstack([d.accel, d.rate])
    ok, out, cov = [], [], []
    n = len(d.t_ns)
    cuts = sorted(set(range(0, n, block)) | set(range(0, n, temp_every)) | {n})
    for s, e in itertools.pairwise(cuts):
        if d.temp_c is not None and s % temp_every == 0:
            core.add_temperature(int(d.t_ns[s]), float(d.temp_c[s]))
        b = core.add_imu_block(d.t_ns[s:e], imu[s:e])
        ok.append(b.valid)
        out.append(b.out[b.valid])
        cov.append(b.cov[b.valid])
    return np.concatenate(ok), np.vstack(out), np.vstack(cov)


def _assert_same(ref: list[NavOutput | None], blk: tuple[np.ndarray, np.ndarray, np.ndarray]
                 ) -> None:
    rok, rout, rcov = _rows(ref)
    bok, bout, bcov = blk
    assert np.array_equal(rok, bok)
    assert rok.sum() > 100
    assert np.abs(rout - bout).max() <= TOL
    # covariances: relative (they reach 1e3 m²), the summation order of the 15×15 products
    # differs from numpy's
    assert (np.abs(rcov - bcov) / np.maximum(1.0, np.abs(rcov))).max() <= TOL


@pytest.mark.parametrize("mech", MECHS)
@pytest.mark.parametrize("scenario", ["static_level", "gyrating", "drive"])
def test_zero_test_trajectories_compiled_equals_reference(mech: str, scenario: str) -> None:
    d = perfect_imu(make_trajectory(scenario), 40.0)
    cfg = make_config(mechanisation=mech, righting=True, compensation=False)
    ref = _reference(NavCore(cfg), d, 30)
    _assert_same(ref, _blocks(NavCore(cfg), d, 30, 64))


@pytest.mark.parametrize("mech", MECHS)
@pytest.mark.parametrize("block", [1, 7, 30])
def test_simulated_board_compiled_equals_reference(mech: str, block: int) -> None:
    d = sim_board_imu("gyrating", 25.0, seed=5, rest_s=6.0)
    cfg = make_config(mechanisation=mech)
    ref = _reference(NavCore(cfg, compensation()), d, 30)
    _assert_same(ref, _blocks(NavCore(cfg, compensation()), d, 30, block))


def test_events_inside_blocks() -> None:
    """Non-finite, duplicate, backward jump and gap in the middle of a block; the temperature
    stream stops (compensation falls back); both cores see the same samples."""
    d = sim_board_imu("gyrating", 40.0, seed=6, rest_s=6.0)
    t = d.t_ns.copy()
    accel = d.accel.copy()
    accel[2500, 1] = np.nan
    t[3000] = t[2999]  # duplicate
    t[4000:] -= 2_000_000_000  # backward jump → re-initialise
    t[7500:] += 1_000_000_000  # gap of 1 s → re-initialise
    cfg = make_config(mechanisation="euler")

    def feed_ref(core: NavCore) -> list[NavOutput | None]:
        res: list[NavOutput | None] = []
        for i in range(len(t)):
            if i % 30 == 0 and i < 9000:  # temperature stops at sample 9000
                core.add_temperature(int(t[i]), float(d.temp_c[i]))
            if i == 10_500:
                core.set_righting(False)
            res.append(core.add_imu(int(t[i]), *accel[i].tolist(), *d.rate[i].tolist()))
        return res

    def feed_blk(core: NavCore) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        imu = np.hstack([accel, d.rate])
        ok, out, cov = [], [], []
        for s in range(0, len(t), 30):
            if s < 9000:
                core.add_temperature(int(t[s]), float(d.temp_c[s]))
            if s == 10_500:
                core.set_righting(False)
            b = core.add_imu_block(t[s:s + 30], imu[s:s + 30])
            ok.append(b.valid)
            out.append(b.out[b.valid])
            cov.append(b.cov[b.valid])
        return np.concatenate(ok), np.vstack(out), np.vstack(cov)

    ref_core, blk_core = NavCore(cfg, compensation()), NavCore(cfg, compensation())
    ref = feed_ref(ref_core)
    _assert_same(ref, feed_blk(blk_core))
    assert ref_core.status() == blk_core.status()
    c = blk_core.counters
    assert c.rejected_nonfinite == 1 and c.rejected_duplicate == 1
    assert c.resets_backwards == 1 and c.resets_gap == 1


def test_reset_and_status_while_the_compiled_loop_owns_the_solution() -> None:
    d = perfect_imu(make_trajectory("gyrating"), 20.0)
    cfg = make_config(mechanisation="quaternion", compensation=False)
    ref, blk = NavCore(cfg), NavCore(cfg)
    imu = np.hstack([d.accel, d.rate])
    for i in range(3000):
        ref.add_imu(int(d.t_ns[i]), *imu[i].tolist())
    blk.add_imu_block(d.t_ns[:3000], imu[:3000])
    assert ref.status() == blk.status()
    assert ref.mech.quat() == blk.mech.quat()
    assert ref.righting.bias_rad_s == blk.righting.bias_rad_s
    ref.reset()
    blk.reset()
    assert blk.add_imu_block(d.t_ns[3000:3100], imu[3000:3100]).valid.sum() == 0
    for i in range(3000, 3100):
        ref.add_imu(int(d.t_ns[i]), *imu[i].tolist())
    assert ref.status() == blk.status()


_PY_RUN = r"""
import sys, numpy as np
sys.path.insert(0, {nav!r})
from navdata import perfect_imu, make_config, make_aided_config
from ins_nav_core.core import NavCore
from ins_sim.trajectory import make_trajectory
d = perfect_imu(make_trajectory("gyrating"), 9.0)
imu = np.hstack([d.accel, d.rate])
rows = []
for mech in ("euler", "quaternion"):
    for cfg in (make_config(mechanisation=mech, compensation=False),
                make_aided_config(mechanisation=mech, compensation=False)):
        core = NavCore(cfg)
        b = core.add_imu_block(d.t_ns, imu)
        rows.append(np.hstack([b.out[b.valid], b.cov[b.valid]]))
np.save({out!r}, np.concatenate(rows))
"""


def test_the_python_and_the_compiled_step_are_the_same_code(tmp_path: Path) -> None:
    """The step runs as plain Python under NUMBA_DISABLE_JIT=1 (register_jitable functions
    called from Python) and compiled in this process: the same numbers to 1e-12."""
    import os
    import subprocess
    import sys

    nav = str(Path(__file__).resolve().parent)
    out_py, out_jit = tmp_path / "py.npy", tmp_path / "jit.npy"
    for path, env in ((out_py, {"NUMBA_DISABLE_JIT": "1"}), (out_jit, {})):
        subprocess.run([sys.executable, "-c", _PY_RUN.format(nav=nav, out=str(path))],
                       env={**os.environ, **env}, check=True, timeout=600)
    a, b = np.load(out_py), np.load(out_jit)
    assert a.shape == b.shape and len(a) > 4 * 1000
    assert (np.abs(a - b) / np.maximum(1.0, np.abs(b))).max() <= 1e-12
