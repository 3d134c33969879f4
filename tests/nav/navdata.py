"""Data for the navigation tests and benchmarks: perfect IMUs from truth trajectories, the
simulated board (ins_daq_driver.sim_source) offline, and running the core over arrays."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_common.config import load_node_params
from ins_nav_core.compensation import CompensationModel, load_compensation
from ins_nav_core.core import NavConfig, NavCore, NavOutput
from ins_sim.trajectory import Trajectory, TruthState, make_trajectory

Array = NDArray[np.float64]
REPO = Path(__file__).resolve().parents[2]
NODE_YAML = REPO / "config" / "strapdown_node.yaml"
COMP_YAML = REPO / "config" / "compensation_eth2000.yaml"
BOARD_YAML = REPO / "config" / "board_eth2000.yaml"


PAPER_YAML = REPO / "config" / "presets" / "paper.yaml"


def default_params(**overrides: Any) -> dict[str, Any]:
    """The node's defaults with the paper preset (the pure strapdown these tests are about);
    :func:`aided_params` for the defaults as they are (GPS filter, ZUPT, rest-gated righting)."""
    p = dict(load_node_params(NODE_YAML))
    p.update(load_node_params(PAPER_YAML))
    p.update(overrides)
    return p


def aided_params(**overrides: Any) -> dict[str, Any]:
    p = dict(load_node_params(NODE_YAML))
    p.update(overrides)
    return p


def make_config(**overrides: Any) -> NavConfig:
    return NavConfig.from_params(default_params(**overrides))


def make_aided_config(**overrides: Any) -> NavConfig:
    return NavConfig.from_params(aided_params(**overrides))


def compensation() -> CompensationModel:
    return load_compensation(COMP_YAML)


@dataclass
class ImuData:
    t_ns: NDArray[np.int64]
    accel: Array  # (N, 3) imu_link m/s²
    rate: Array  # (N, 3) rad/s
    temp_c: Array | None = None  # (N,)
    truth: TruthState | None = None
    # Temperature readings of the last 300 s of a pre-roll (stamps before t = 0), every 10th.
    pre_t_ns: NDArray[np.int64] | None = None
    pre_temp_c: Array | None = None


def perfect_imu(traj: Trajectory, duration_s: float, rate_hz: float = 300.0) -> ImuData:
    n = round(duration_s * rate_hz)
    t = np.arange(n) / rate_hz
    s = traj.sample(t)
    t_ns = np.round(t * 1e9).astype(np.int64)
    return ImuData(t_ns, s.specific_force_b_m_s2.copy(), s.rate_b_rad_s.copy(), None, s)


def sim_board_imu(
    scenario: str, duration_s: float, rate_hz: float = 300.0, seed: int = 0,
    temperature: Any = None, preroll_s: float = 0.0, **traj_opts: Any,
) -> ImuData:
    """The simulated board (quantised, with the paper's sensor errors) offline."""
    from ins_daq_driver.board import load_board
    from ins_daq_driver.sim_source import SimBoard

    board = load_board(BOARD_YAML)
    traj = make_trajectory(scenario, **traj_opts)
    pre = preroll_s

    def truth(t: Array) -> TruthState:
        return traj.sample(np.maximum(t - pre, 0.0))

    sim = SimBoard(board, truth, rate_hz, seed, temperature=temperature)
    n_pre = round(pre * rate_hz)
    keep = round(300.0 * rate_hz)
    pre_t: list[Array] = []
    pre_c: list[Array] = []
    left = n_pre
    while left > 0:
        k = min(left, 60_000)
        tk, vk = sim.generate(k)
        if left - k < keep:
            pre_t.append(tk - pre)
            pre_c.append(board.volts_to_imu(vk)[2])
        left -= k
    n = round(duration_s * rate_hz)
    _t, volts = sim.generate(n)
    accel, rate, temp = board.volts_to_imu(volts)
    t = np.arange(n) / rate_hz
    t_ns = np.round(t * 1e9).astype(np.int64)
    out = ImuData(t_ns, accel, rate, temp, traj.sample(t))
    if pre_t:
        pt, pc = np.concatenate(pre_t)[::10], np.concatenate(pre_c)[::10]
        out.pre_t_ns = np.round(pt * 1e9).astype(np.int64)
        out.pre_temp_c = pc
    return out


def run_core(
    core: NavCore, data: ImuData, temp_every: int = 30
) -> tuple[list[int], list[NavOutput]]:
    """Feed ``data`` in order (a temperature sample every ``temp_every`` IMU samples)."""
    idx: list[int] = []
    outs: list[NavOutput] = []
    a = data.accel.tolist()
    w = data.rate.tolist()
    t = data.t_ns.tolist()
    temp = data.temp_c.tolist() if data.temp_c is not None else None
    if data.pre_t_ns is not None and data.pre_temp_c is not None:
        for tp, cp in zip(data.pre_t_ns.tolist(), data.pre_temp_c.tolist(), strict=True):
            core.add_temperature(tp, cp)
    for i in range(len(t)):
        if temp is not None and i % temp_every == 0:
            core.add_temperature(t[i], temp[i])
        ai, wi = a[i], w[i]
        o = core.add_imu(t[i], ai[0], ai[1], ai[2], wi[0], wi[1], wi[2])
        if o is not None:
            idx.append(i)
            outs.append(o)
    return idx, outs


def arrays(outs: list[NavOutput]) -> dict[str, Array]:
    return {
        "t_s": np.array([o.t_ns for o in outs]) * 1e-9,
        "pos": np.array([o.pos_n_m for o in outs]),
        "vel": np.array([o.vel_n_m_s for o in outs]),
        "quat": np.array([o.quat_nb for o in outs]),
        "euler": np.array([o.euler_rad for o in outs]),
    }


def quat_to_c(q: Array) -> Array:
    """Rotation matrices (N, 3, 3) of (N, 4) quaternions (w, x, y, z), body → ENU."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def tilt_deg(euler: Array) -> Array:
    """Angle of the body z axis from the vertical, degrees (bank and pitch combined)."""
    a, b = euler[:, 0], euler[:, 1]
    return np.asarray(np.degrees(np.arccos(np.clip(np.cos(a) * np.cos(b), -1, 1))))


def with_cfg(cfg: NavConfig, **changes: Any) -> NavConfig:
    return replace(cfg, **changes)


def deg(x: float) -> float:
    return math.radians(x)


DATUM = (47.3769, 8.5417, 500.0)  # Zurich, ellipsoidal


def gps_measurements(
    truth: TruthState, t_ns: NDArray[np.int64], rate_hz: float = 1.0, sigma_m: float = 1.5,
    vel_sigma_m_s: float = 0.1, seed: int = 0, outage_s: tuple[float, float] | None = None,
    start_s: float = 0.0,
) -> tuple[list[Any], list[Any]]:
    """GPS fixes (WGS-84 about :data:`DATUM`, covariance DIAGONAL_KNOWN) and ENU velocities of
    the truth at ``rate_hz`` with white noise, none inside ``outage_s`` (start, end) s."""
    from ins_nav_core.aiding import GpsFix, GpsVelocity
    from ins_sim.geodesy import enu_to_geodetic

    rng = np.random.default_rng(seed)
    t_s = t_ns * 1e-9
    step = round(300.0 / rate_hz)
    fixes: list[Any] = []
    vels: list[Any] = []
    for i in range(0, len(t_ns), step):
        if t_s[i] < start_s or (outage_s and outage_s[0] <= t_s[i] < outage_s[1]):
            continue
        p = truth.pos_n_m[i] + rng.normal(0.0, sigma_m, 3)
        lat, lon, alt = enu_to_geodetic(p, DATUM)
        var = sigma_m ** 2
        fixes.append(GpsFix(int(t_ns[i]), float(lat), float(lon), float(alt),
                            (var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var), 2, 0))
        v = truth.vel_n_m_s[i] + rng.normal(0.0, vel_sigma_m_s, 3)
        vv = vel_sigma_m_s ** 2
        vels.append(GpsVelocity(int(t_ns[i]), (float(v[0]), float(v[1]), float(v[2])),
                                (vv, 0.0, 0.0, 0.0, vv, 0.0, 0.0, 0.0, vv)))
    return fixes, vels


def run_aided(core: NavCore, data: ImuData, fixes: list[Any], vels: list[Any],
              latency_s: float = 0.1, block: int = 30, temp_every: int = 30
              ) -> tuple[NDArray[np.bool_], Array, Array]:
    """Feed the IMU in blocks and each GPS measurement ``latency_s`` after its stamp (the IMU
    runs ahead, as on a live graph: the filter rolls back). Returns valid, out, cov rows."""
    imu = np.hstack([data.accel, data.rate])
    meas = sorted([(f.t_ns, 0, f) for f in fixes] + [(v.t_ns, 1, v) for v in vels],
                  key=lambda m: (m[0], m[1]))
    lat_ns = round(latency_s * 1e9)
    k = 0
    n = len(data.t_ns)
    valid = np.zeros(n, dtype=np.bool_)
    out = np.zeros((n, 22))
    cov = np.zeros((n, 83))
    for s in range(0, n, block):
        e = min(n, s + block)
        if data.temp_c is not None:
            for j in range(s, e, temp_every):
                core.add_temperature(int(data.t_ns[j]), float(data.temp_c[j]))
        b = core.add_imu_block(data.t_ns[s:e], imu[s:e])
        valid[s:e], out[s:e], cov[s:e] = b.valid, b.out, b.cov
        t_now = int(data.t_ns[e - 1])
        while k < len(meas) and meas[k][0] + lat_ns <= t_now:
            _, kind, m = meas[k]
            if kind == 0:
                core.add_gps_fix(m)
            else:
                core.add_gps_velocity(m)
            k += 1
    return valid, out, cov
