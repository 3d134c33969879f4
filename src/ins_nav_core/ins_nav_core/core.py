"""The per-sample navigation pipeline shared by ``strapdown_node`` and ``ins replay`` (pure).

Per IMU sample, in the order of the paper's 'Espresso' data flow (Appendix A, §6):

1. checks: non-finite values are rejected and counted; dt comes from the sample stamps; a
   duplicate stamp is rejected, a backward jump or a gap above ``gap_threshold_s`` drops the
   solution and starts a new initialisation window; a backward jump also restarts the
   temperature history (everything keyed on time starts again: a looped bag repeats its
   solution, compensation included);
2. temperature compensation relative to the reference taken at initialisation
   (:mod:`ins_nav_core.compensation`; none while the temperature stream is missing). Each
   temperature is applied **by its stamp**, not by its arrival: :meth:`NavCore.add_temperature`
   queues it and the sample at stamp t is processed with every queued temperature of stamp ≤ t
   applied (in stamp order) and none later, so the live node and ``ins replay`` give the same
   solution whatever the interleaving of the two topics, as long as a temperature is handed in
   before the first IMU sample at or after its stamp (the node holds IMU samples for that, see
   :class:`TemperatureHold`; the replay looks ahead in the bag);
3. zero-offset subtraction (the offsets of the initialisation window);
4. righting (:mod:`ins_nav_core.righting`): a rate correction toward the gravity vector;
5. attitude update with the mid-interval rate (:mod:`ins_nav_core.mechanisation`);
6. specific force to ENU, gravity removed, velocity and position by the trapezoidal rule
   (flat earth, ``a_n = C_nb·f_b − (0, 0, g)``);
7. every ``covariance_interval_s``, the error covariance (:mod:`ins_nav_core.errors_model`).

State design for later aiding: :class:`NavCore` keeps the whole-state solution (p_n, v_n,
attitude, sensor offsets, rate-drift estimate) and an :class:`ErrorModel` over the 15-element
error state; an aiding update (GPS, zero velocity) computes an error-state correction with
``ErrorModel.update`` and feeds it back with :meth:`NavCore.apply_correction`, without touching
the mechanisation.

Two entry points, one pipeline: :meth:`NavCore.add_imu` processes one sample in Python (the
reference implementation); :meth:`NavCore.add_imu_block` processes arrays of samples and runs
the navigating samples through the compiled loop of :mod:`ins_nav_core.kernel` (the same
equations; ``tests/nav/test_kernel.py`` shows both give the same solution to 1e-9), handing
every sample that needs a decision (initialisation, non-finite values, stamps going back, gaps)
to the reference path. ``strapdown_node`` hands it the samples waiting in its queue, ``ins
replay`` large blocks. While the compiled loop owns the solution, the Python attributes of the
solution (position, mechanisation, righting loop, covariance cache) are brought up to date by
:meth:`NavCore.sync`, which every public method that reads them calls.

Units: SI, stamps in integer nanoseconds; vectors in ``imu_link`` (``_b``) or ENU (``_n``).
"""

from __future__ import annotations

import bisect
import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_nav_core import kernel as _k
from ins_nav_core.alignment import AlignmentConfig, AlignmentResult, AlignmentWindow
from ins_nav_core.attitude import Mat3, Quat, matrix_to_quat, quat_to_euler, quat_to_matrix
from ins_nav_core.compensation import CompensationModel, TemperatureTracker
from ins_nav_core.errors_model import ErrorModel, ErrorModelConfig
from ins_nav_core.mechanisation import Mechanisation, make_mechanisation
from ins_nav_core.righting import Righting, RightingConfig

__all__ = ["NavBlock", "NavConfig", "NavCore", "NavOutput", "NavPhase", "TemperatureHold"]

_PENDING_MAX = 100_000  # queued temperatures at most (a stream far ahead of the IMU stamps)


class NavPhase(enum.Enum):
    WAITING = "waiting for initialisation"
    INITIALISING = "initialising"
    NAVIGATING = "navigating"


@dataclass(frozen=True, slots=True)
class NavConfig:
    """Everything the core needs; built from the node parameters by :meth:`from_params`."""

    mechanisation: str = "euler"
    righting: bool = True
    auto_initialize: bool = True
    initial_heading_deg: float = 90.0
    gravity_m_s2: float = 9.80665
    alignment: AlignmentConfig = field(default_factory=AlignmentConfig)
    righting_config: RightingConfig = field(default_factory=RightingConfig)
    errors: ErrorModelConfig = field(default_factory=ErrorModelConfig)
    compensation: bool = True
    gap_threshold_s: float = 0.5
    temperature_timeout_s: float = 2.0
    singular_pitch_deg: float = 85.0
    covariance_interval_s: float = 0.05

    @staticmethod
    def from_params(p: dict[str, Any]) -> NavConfig:
        """From a parameter mapping with the names of ``config/strapdown_node.yaml``."""
        g = float(p["gravity"])
        fb = p.get("factory_accel_bias_m_s2", [0.0, 0.0, 0.0])
        if len(fb) != 3:
            raise ValueError("factory_accel_bias_m_s2 must have 3 elements")
        return NavConfig(
            mechanisation=str(p["mechanisation"]),
            righting=bool(p["righting"]),
            auto_initialize=bool(p["auto_initialize"]),
            initial_heading_deg=float(p["initial_heading_deg"]),
            gravity_m_s2=g,
            alignment=AlignmentConfig(
                duration_s=float(p["init_duration_s"]),
                mode=str(p["init_mode"]),
                gravity_m_s2=g,
                max_accel_stddev_m_s2=float(p["init_max_accel_stddev_m_s2"]),
                max_rate_stddev_rad_s=float(p["init_max_rate_stddev_rad_s"]),
                max_rate_mean_rad_s=float(p["init_max_rate_mean_rad_s"]),
                max_gravity_error_m_s2=float(p["init_max_gravity_error_m_s2"]),
                factory_accel_bias_m_s2=(float(fb[0]), float(fb[1]), float(fb[2])),
            ),
            righting_config=RightingConfig(
                c_reg_phi=float(p["c_reg_phi"]),
                c_reg_omega=float(p["c_reg_omega"]),
                accel_gate_m_s2=float(p["righting_accel_gate_m_s2"]),
                rate_gate_rad_s=float(p["righting_rate_gate_rad_s"]),
                holdoff_s=float(p["righting_holdoff_s"]),
                gravity_m_s2=g,
                max_bias_rad_s=float(p["righting_max_bias_rad_s"]),
            ),
            errors=ErrorModelConfig(
                accel_noise_density=float(p["accel_noise_density"]),
                gyro_noise_density=float(p["gyro_noise_density"]),
                accel_bias_stddev_m_s2=float(p["accel_bias_stddev_m_s2"]),
                gyro_bias_stddev_rad_s=float(p["gyro_bias_stddev_rad_s"]),
                accel_bias_walk=float(p["accel_bias_walk"]),
                gyro_bias_walk=float(p["gyro_bias_walk"]),
                init_tilt_stddev_rad=math.radians(float(p["init_tilt_stddev_deg"])),
                init_heading_stddev_rad=math.radians(float(p["init_heading_stddev_deg"])),
            ),
            compensation=bool(p["compensation"]),
            gap_threshold_s=float(p["gap_threshold_s"]),
            temperature_timeout_s=float(p["temperature_timeout_s"]),
            singular_pitch_deg=float(p["singular_pitch_deg"]),
            covariance_interval_s=float(p["covariance_interval_s"]),
        )


@dataclass(frozen=True, slots=True)
class NavOutput:
    """The solution at one IMU sample (what ins/odom, imu/data and ins/attitude carry)."""

    t_ns: int
    pos_n_m: tuple[float, float, float]
    vel_n_m_s: tuple[float, float, float]
    vel_b_m_s: tuple[float, float, float]
    quat_nb: Quat
    euler_rad: tuple[float, float, float]
    rate_b_rad_s: tuple[float, float, float]
    accel_b_m_s2: tuple[float, float, float]
    pose_cov: list[float]
    twist_cov: list[float]
    attitude_cov: list[float]
    rate_cov: list[float]
    accel_cov: list[float]


@dataclass(frozen=True, slots=True)
class NavBlock:
    """Solutions of a block of samples (:meth:`NavCore.add_imu_block`), row ``i`` for input ``i``.

    ``valid[i]`` is False where the sample gave no solution (initialising, rejected). ``out``
    columns: p_n 0:3, v_n 3:6, v_b 6:9, q_nb (w, x, y, z) 9:13, paper Euler angles 13:16,
    bias-corrected rate 16:19, compensated specific force 19:22; ``cov`` columns: pose 6×6
    0:36, twist 6×6 36:72, attitude 3×3 72:81, rate variance 81, acceleration variance 82.
    """

    t_ns: NDArray[np.int64]
    valid: NDArray[np.bool_]
    out: NDArray[np.float64]
    cov: NDArray[np.float64]

    def output(self, i: int) -> NavOutput:
        """Row ``i`` as a :class:`NavOutput` (only where ``valid[i]``)."""
        o = self.out[i].tolist()
        c = self.cov[i].tolist()
        rv, av = c[81], c[82]
        return NavOutput(
            int(self.t_ns[i]), (o[0], o[1], o[2]), (o[3], o[4], o[5]), (o[6], o[7], o[8]),
            (o[9], o[10], o[11], o[12]), (o[13], o[14], o[15]), (o[16], o[17], o[18]),
            (o[19], o[20], o[21]), c[0:36], c[36:72], c[72:81],
            [rv, 0.0, 0.0, 0.0, rv, 0.0, 0.0, 0.0, rv],
            [av, 0.0, 0.0, 0.0, av, 0.0, 0.0, 0.0, av],
        )

    def outputs(self) -> list[NavOutput]:
        return [self.output(i) for i in np.flatnonzero(self.valid).tolist()]


def _fill_row(o: NavOutput, out: NDArray[np.float64], cov: NDArray[np.float64]) -> None:
    out[:] = (*o.pos_n_m, *o.vel_n_m_s, *o.vel_b_m_s, *o.quat_nb, *o.euler_rad,
              *o.rate_b_rad_s, *o.accel_b_m_s2)
    cov[0:36] = o.pose_cov
    cov[36:72] = o.twist_cov
    cov[72:81] = o.attitude_cov
    cov[81] = o.rate_cov[0]
    cov[82] = o.accel_cov[0]


@dataclass
class NavCounters:
    samples: int = 0
    outputs: int = 0
    rejected_nonfinite: int = 0
    rejected_duplicate: int = 0
    resets_gap: int = 0
    resets_backwards: int = 0
    initialisations: int = 0
    init_failures: int = 0
    temperature_rejected: int = 0


class NavCore:
    """Streaming strapdown navigation: feed samples in stamp order, get a solution per sample."""

    _p: list[float]
    _v: list[float]
    _accel_bias: tuple[float, float, float]
    _rate_bias: tuple[float, float, float]

    def __init__(self, config: NavConfig, compensation: CompensationModel | None = None) -> None:
        self.config = config
        self.psi0 = math.radians(config.initial_heading_deg)
        self.comp_model = compensation if config.compensation else None
        windows = self.comp_model.windows_s if self.comp_model else (0.0,)
        tau = self.comp_model.dtdt_taus_s if self.comp_model else (30.0,)
        smooth = self.comp_model.dtdt_smooth_s if self.comp_model else 5.0
        self.temperature = TemperatureTracker(windows, tau, smooth)
        self.righting = Righting(config.righting_config, config.righting)
        self.errors = ErrorModel(config.errors)
        self.counters = NavCounters()
        self.mech: Mechanisation = make_mechanisation(
            config.mechanisation, self.psi0, math.radians(config.singular_pitch_deg)
        )
        self.phase = NavPhase.INITIALISING if config.auto_initialize else NavPhase.WAITING
        self.last_init: AlignmentResult | None = None
        self.init_generation = 0  # +1 every time an initialisation window ends
        self.last_event = ""
        self._window: AlignmentWindow | None = None
        self._t_prev_ns: int | None = None
        # Temperatures waiting for the first IMU sample at or after their stamp, sorted.
        self._temp_pending: list[tuple[int, float]] = []
        self._temp_newest_ns: int | None = None  # newest stamp handed in since the last restart
        # The compiled loop's arrays (kernel.py); _k_live: they hold the solution now.
        self._k_live = False
        self._kst = np.zeros(_k.N_STATE)
        self._kints = np.zeros(3, dtype=np.int64)
        self._kinp = np.zeros(_k.N_INP)
        self._kcfg = self._kernel_config()
        self._clear_solution()

    # ------------------------------------------------------------------ control
    def request_initialize(self) -> tuple[bool, str]:
        """Start an initialisation window at the next sample (the ``ins/initialize`` service)."""
        if self.phase is NavPhase.INITIALISING:
            return False, "an initialisation is already running"
        self.sync()
        self._clear_solution()
        self.phase = NavPhase.INITIALISING
        self._window = None
        return True, "initialisation started"

    def reset(self) -> None:
        """Drop the solution and wait for a new initialisation (the ``ins/reset`` service)."""
        self.sync()
        self._clear_solution()
        self.phase = NavPhase.WAITING
        self._window = None
        self.last_event = "reset"

    def set_righting(self, enabled: bool) -> None:
        self.righting.enabled = enabled

    # ------------------------------------------------------------------ inputs
    def add_temperature(self, t_ns: int, temp_c: float) -> None:
        """Queue a temperature sample: it applies from the first IMU sample with stamp ≥ t_ns."""
        if not math.isfinite(temp_c):
            self.counters.temperature_rejected += 1
            return
        t_ns = int(t_ns)
        pend = self._temp_pending
        if not pend or t_ns >= pend[-1][0]:
            pend.append((t_ns, temp_c))
        else:
            bisect.insort(pend, (t_ns, temp_c))
        if self._temp_newest_ns is None or t_ns > self._temp_newest_ns:
            self._temp_newest_ns = t_ns
        if len(pend) > _PENDING_MAX:
            self._apply_temperature(*pend.pop(0))

    @property
    def temperature_newest_ns(self) -> int | None:
        """The newest temperature stamp handed in since the last backward jump (or None)."""
        return self._temp_newest_ns

    def temperature_ready_count(self, t_ns: NDArray[np.int64]) -> int:
        """How many leading samples of ``t_ns`` (the next IMU stamps, in order) already have
        every temperature of stamp ≤ theirs handed in, judged by the newest temperature stamp of
        their epoch (after a backward jump: of the temperatures queued at stamps before it)."""
        n = len(t_ns)
        prev = self._t_prev_ns
        newest = self._temp_newest_ns
        start = 0
        while start < n:
            t0 = int(t_ns[start])
            if prev is not None and t0 < prev:  # a new epoch starts here
                cand = [t for t, _ in self._temp_pending if t <= prev]
                newest = max(cand) if cand else None
            seg = t_ns[start:]
            back = np.flatnonzero(seg[1:] < seg[:-1])
            end = n if len(back) == 0 else start + int(back[0]) + 1
            if newest is None:
                return start
            ok = t_ns[start:end] <= newest
            if not ok.all():
                return start + int(np.argmin(ok))
            prev = int(t_ns[end - 1])
            start = end
        return n

    def _apply_temperatures(self, upto_ns: int) -> None:
        pend = self._temp_pending
        k = 0
        while k < len(pend) and pend[k][0] <= upto_ns:
            k += 1
        done, self._temp_pending = pend[:k], pend[k:]
        for t, c in done:
            self._apply_temperature(t, c)

    def _temperature_epoch(self, t_prev_ns: int) -> None:
        """The IMU stamps jumped back from ``t_prev_ns``: the temperature history restarts;
        queued temperatures stamped after ``t_prev_ns`` belong to the old pass and are dropped,
        those before it (handed in ahead of the jump) to the new one."""
        self.temperature.reset()
        self._temp_pending = [p for p in self._temp_pending if p[0] <= t_prev_ns]
        self._temp_newest_ns = self._temp_pending[-1][0] if self._temp_pending else None

    def _apply_temperature(self, t_ns: int, temp_c: float) -> None:
        if not self.temperature.update(t_ns, temp_c):
            self.counters.temperature_rejected += 1
            return
        if self._comp_ref is not None and self.comp_model is not None:
            b = self.temperature.biases(self.comp_model)
            r = self._comp_ref
            self._comp = (b[0] - r[0], b[1] - r[1], b[2] - r[2],
                          b[3] - r[3], b[4] - r[4], b[5] - r[5])

    def temperature_ok(self, t_ns: int) -> bool:
        tt = self.temperature.t_ns
        return tt is not None and abs(t_ns - tt) * 1e-9 <= self.config.temperature_timeout_s

    def add_imu(
        self, t_ns: int, ax: float, ay: float, az: float, wx: float, wy: float, wz: float
    ) -> NavOutput | None:
        """Process one sample; returns the solution, or None while not navigating."""
        if self._k_live:
            self.sync()
        self.counters.samples += 1
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)
                and math.isfinite(wx) and math.isfinite(wy) and math.isfinite(wz)):
            self.counters.rejected_nonfinite += 1
            return None
        t_prev = self._t_prev_ns
        if t_prev is not None and t_ns < t_prev:
            self._temperature_epoch(t_prev)
        if t_prev is not None and self.phase is not NavPhase.WAITING:
            if t_ns == t_prev:
                self.counters.rejected_duplicate += 1
                return None
            if t_ns < t_prev:
                self.counters.resets_backwards += 1
                self._restart("time jumped backwards")
            elif (t_ns - t_prev) * 1e-9 > self.config.gap_threshold_s:
                self.counters.resets_gap += 1
                self._restart(f"gap of {(t_ns - t_prev) * 1e-9:.3f} s in the data")
        self._t_prev_ns = t_ns
        if self._temp_pending and self._temp_pending[0][0] <= t_ns:
            self._apply_temperatures(t_ns)
        phase = self.phase
        if phase is NavPhase.NAVIGATING:
            return self._navigate(t_ns, t_prev, ax, ay, az, wx, wy, wz)
        if phase is NavPhase.INITIALISING:
            self._initialise(t_ns, ax, ay, az, wx, wy, wz)
        return None

    # ------------------------------------------------------------------ aiding hook
    def apply_correction(self, dx: list[float]) -> None:
        """Feed back an error-state correction (true − estimated, see errors_model)."""
        self.sync()
        self._p = [self._p[i] + dx[i] for i in range(3)]
        self._v = [self._v[i] + dx[3 + i] for i in range(3)]
        px, py, pz = dx[6], dx[7], dx[8]
        c = self.mech.matrix()
        # (I + [φ×])·C, re-orthonormalised through the quaternion.
        rows = [
            (c[0] - pz * c[3] + py * c[6], c[1] - pz * c[4] + py * c[7],
             c[2] - pz * c[5] + py * c[8]),
            (c[3] + pz * c[0] - px * c[6], c[4] + pz * c[1] - px * c[7],
             c[5] + pz * c[2] - px * c[8]),
            (c[6] - py * c[0] + px * c[3], c[7] - py * c[1] + px * c[4],
             c[8] - py * c[2] + px * c[5]),
        ]
        m: Mat3 = (*rows[0], *rows[1], *rows[2])
        a, b, g = quat_to_euler(matrix_to_quat(m), self.psi0)
        self.mech.set_attitude(a, b, g)
        ab, gb = self._accel_bias, self._rate_bias
        self._accel_bias = (ab[0] + dx[9], ab[1] + dx[10], ab[2] + dx[11])
        self._rate_bias = (gb[0] + dx[12], gb[1] + dx[13], gb[2] + dx[14])

    # ------------------------------------------------------------------ internals
    def _clear_solution(self) -> None:
        self._p = [0.0, 0.0, 0.0]
        self._v = [0.0, 0.0, 0.0]
        self._a_prev = (0.0, 0.0, 0.0)
        self._w_prev = (0.0, 0.0, 0.0)
        self._accel_bias = (0.0, 0.0, 0.0)
        self._rate_bias = (0.0, 0.0, 0.0)
        self._comp_ref: tuple[float, ...] | None = None
        self._comp = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._cov_dt = 0.0
        self._cov_cache: tuple[list[float], list[float], list[float], list[float],
                               list[float]] | None = None
        self.righting.reset()
        self.errors.reset()
        self.mech.set_attitude(0.0, 0.0, 0.0)

    def _restart(self, why: str) -> None:
        self._clear_solution()
        self.phase = NavPhase.INITIALISING
        self._window = None
        self.last_event = why + ": navigation reset, initialising again"

    def _initialise(
        self, t_ns: int, ax: float, ay: float, az: float, wx: float, wy: float, wz: float
    ) -> None:
        if self._window is None:
            self._window = AlignmentWindow(self.config.alignment, t_ns)
        if not self._window.add(t_ns, (ax, ay, az, wx, wy, wz)):
            return
        use_temp = self.comp_model is not None and self.temperature_ok(t_ns)
        t_ref = self.temperature.latest_c if self.temperature.valid else None
        res = self._window.finish(t_ref)
        self._window = None
        self.last_init = res
        self.init_generation += 1
        if not res.ok:
            self.counters.init_failures += 1
            self.last_event = "initialisation refused: " + res.reason
            self.phase = NavPhase.INITIALISING if self.config.auto_initialize else NavPhase.WAITING
            return
        self.counters.initialisations += 1
        self._accel_bias = res.accel_bias_m_s2
        self._rate_bias = res.rate_bias_rad_s
        self.mech.set_attitude(*res.euler_rad)
        if use_temp and self.comp_model is not None:
            self._comp_ref = self.temperature.biases(self.comp_model)
        self._comp = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._p = [0.0, 0.0, 0.0]
        self._v = [0.0, 0.0, 0.0]
        # The window's mean specific force, corrected, is g·up by construction: a_n starts at 0.
        self._a_prev = (0.0, 0.0, 0.0)
        self._w_prev = (0.0, 0.0, 0.0)
        self.phase = NavPhase.NAVIGATING
        self.last_event = "initialised" + ("" if use_temp or self.comp_model is None else
                                           " without temperature compensation (no temperature)")

    def _navigate(
        self, t_ns: int, t_prev: int | None, ax: float, ay: float, az: float,
        wx: float, wy: float, wz: float,
    ) -> NavOutput:
        dt = (t_ns - t_prev) * 1e-9 if t_prev is not None else 0.0
        # 2.+3. compensation (relative to T_ref) and zero offsets.
        if self._comp_ref is not None and self.temperature_ok(t_ns):
            k = self._comp
        else:
            k = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        ab, gb = self._accel_bias, self._rate_bias
        fx, fy, fz = ax - ab[0] - k[0], ay - ab[1] - k[1], az - ab[2] - k[2]
        wx, wy, wz = wx - gb[0] - k[3], wy - gb[1] - k[4], wz - gb[2] - k[5]
        mech = self.mech
        # 4. righting
        cx, cy, cz = self.righting.correction(mech.matrix(), fx, fy, fz, wx, wy, wz, dt)
        rb = self.righting.bias_rad_s
        rate_out = (wx - rb[0], wy - rb[1], wz - rb[2])  # bias-corrected, without the pull
        wx, wy, wz = wx + cx, wy + cy, wz + cz
        # 5. attitude with the mid-interval rate
        wp = self._w_prev
        mech.step(0.5 * (wx + wp[0]), 0.5 * (wy + wp[1]), 0.5 * (wz + wp[2]), dt)
        self._w_prev = (wx, wy, wz)
        # 6. transformation, gravity, trapezoidal integration
        c = mech.matrix()
        anx = c[0] * fx + c[1] * fy + c[2] * fz
        any_ = c[3] * fx + c[4] * fy + c[5] * fz
        anz = c[6] * fx + c[7] * fy + c[8] * fz - self.config.gravity_m_s2
        a0 = self._a_prev
        p, v = self._p, self._v
        h = 0.5 * dt
        v0x, v0y, v0z = v
        v[0] = v0x + (a0[0] + anx) * h
        v[1] = v0y + (a0[1] + any_) * h
        v[2] = v0z + (a0[2] + anz) * h
        p[0] += (v0x + v[0]) * h
        p[1] += (v0y + v[1]) * h
        p[2] += (v0z + v[2]) * h
        self._a_prev = (anx, any_, anz)
        # 7. covariance, decimated
        self._cov_dt += dt
        cache = self._cov_cache
        if cache is None or self._cov_dt >= self.config.covariance_interval_s:
            cache = self._update_covariance(c, (anx, any_, anz + self.config.gravity_m_s2), dt)
        self.counters.outputs += 1
        vbx = c[0] * v[0] + c[3] * v[1] + c[6] * v[2]
        vby = c[1] * v[0] + c[4] * v[1] + c[7] * v[2]
        vbz = c[2] * v[0] + c[5] * v[1] + c[8] * v[2]
        return NavOutput(
            t_ns, (p[0], p[1], p[2]), (v[0], v[1], v[2]), (vbx, vby, vbz), mech.quat(),
            mech.euler(), rate_out, (fx, fy, fz), *cache,
        )

    def _update_covariance(
        self, c: Mat3, f_n: tuple[float, float, float], dt: float
    ) -> tuple[list[float], list[float], list[float], list[float], list[float]]:
        em = self.errors
        cfg = self.config.errors
        em.propagate(c, f_n, self._cov_dt)
        self._cov_dt = 0.0
        if self.righting.enabled and self.righting.active:
            rc = self.config.righting_config
            sig = cfg.accel_noise_density / self.config.gravity_m_s2
            floor = (cfg.accel_bias_stddev_m_s2 / self.config.gravity_m_s2) ** 2
            em.bound_tilt(sig * sig * rc.c_reg_phi * 0.5 + floor)
        bw = 0.5 / dt if dt > 0 else 150.0  # Nyquist bandwidth of the samples
        rate_var = cfg.gyro_noise_density ** 2 * bw + cfg.gyro_bias_stddev_rad_s ** 2
        accel_var = cfg.accel_noise_density ** 2 * bw + cfg.accel_bias_stddev_m_s2 ** 2
        self._cov_cache = (
            em.pose_covariance(),
            em.twist_covariance(c, rate_var),
            em.attitude_covariance(),
            [rate_var, 0.0, 0.0, 0.0, rate_var, 0.0, 0.0, 0.0, rate_var],
            [accel_var, 0.0, 0.0, 0.0, accel_var, 0.0, 0.0, 0.0, accel_var],
        )
        return self._cov_cache

    # ------------------------------------------------------------------ views
    @property
    def near_singularity(self) -> bool:
        self.sync()
        return self.mech.near_singularity

    @property
    def compensating(self) -> bool:
        return self._comp_ref is not None

    def status(self) -> dict[str, object]:
        """Key figures for ``/diagnostics`` (all plain values)."""
        self.sync()
        c = self.counters
        res = self.last_init
        return {
            "phase": self.phase.value,
            "mechanisation": self.mech.name,
            "righting": self.righting.enabled,
            "righting_active": self.righting.active,
            "rate_drift_estimate_rad_s": tuple(round(b, 6) for b in self.righting.bias_rad_s),
            "near_singularity": self.mech.near_singularity,
            "temperature_compensation": self.compensating,
            "samples": c.samples,
            "outputs": c.outputs,
            "rejected_nonfinite": c.rejected_nonfinite,
            "rejected_duplicate": c.rejected_duplicate,
            "resets_gap": c.resets_gap,
            "resets_backwards": c.resets_backwards,
            "initialisations": c.initialisations,
            "init_failures": c.init_failures,
            "last_init": res.reason if res else "",
            "temperature_ref_c": res.temperature_ref_c if res else None,
            "last_event": self.last_event,
        }

    def quat_matrix(self) -> Mat3:
        self.sync()
        return quat_to_matrix(self.mech.quat())

    # ------------------------------------------------------------------ blocks (compiled loop)
    def add_imu_block(self, t_ns: NDArray[np.int64], imu: NDArray[np.float64]) -> NavBlock:
        """Process samples ``t_ns`` (N,) with ``imu`` (N, 6) = (ax, ay, az, wx, wy, wz), in order.

        The same solution as N calls of :meth:`add_imu`; navigating samples run compiled.
        """
        t_ns = np.ascontiguousarray(t_ns, dtype=np.int64)
        imu = np.ascontiguousarray(imu, dtype=np.float64)
        n = len(t_ns)
        out = np.empty((n, _k.N_OUT))
        cov = np.empty((n, _k.N_COV))
        valid = np.zeros(n, dtype=np.bool_)
        monotone = n < 2 or bool(np.all(t_ns[1:] > t_ns[:-1]))
        gap_ns = self.config.gap_threshold_s * 1e9
        i = 0
        while i < n:
            if self.phase is NavPhase.NAVIGATING:
                pend = self._temp_pending
                end = n
                if pend:
                    t_i, t_prev = int(t_ns[i]), self._t_prev_ns
                    if pend[0][0] <= t_i and t_prev is not None and t_prev < t_i \
                            and t_i - t_prev <= gap_ns:
                        self._apply_temperatures(t_i)  # what add_imu would do at sample i
                    if pend := self._temp_pending:
                        # the compiled loop stops before the next temperature's stamp
                        tp = pend[0][0]
                        if monotone:
                            end = int(np.searchsorted(t_ns, tp, side="left"))
                        else:
                            hit = t_ns[i:] >= tp
                            end = i + int(np.argmax(hit)) if hit.any() else n
                        end = max(end, i)
                if not self._k_live:
                    self._push()
                j = _k.navigate_block(t_ns[:end], imu[:end], self._kst, self._kints,
                                      self._kernel_inputs(), self._kcfg, self.errors.P, out,
                                      cov, i)
                if j > i:
                    valid[i:j] = True
                    self.counters.samples += j - i
                    self.counters.outputs += j - i
                    self._t_prev_ns = int(t_ns[j - 1])
                    i = j
                    if i >= n:
                        break
                    if j == end:
                        continue  # not an event: the next temperature is due at sample j
            row = imu[i].tolist()
            o = self.add_imu(int(t_ns[i]), row[0], row[1], row[2], row[3], row[4], row[5])
            if o is not None:
                _fill_row(o, out[i], cov[i])
                valid[i] = True
            i += 1
        return NavBlock(t_ns, valid, out, cov)

    def sync(self) -> None:
        """Bring the Python attributes of the solution up to date with the compiled loop."""
        if not self._k_live:
            return
        self._k_live = False
        st = self._kst.tolist()
        self._p = st[_k.S_P:_k.S_P + 3]
        self._v = st[_k.S_V:_k.S_V + 3]
        self._a_prev = tuple(st[_k.S_APREV:_k.S_APREV + 3])  # type: ignore[assignment]
        self._w_prev = tuple(st[_k.S_WPREV:_k.S_WPREV + 3])  # type: ignore[assignment]
        r = self.righting
        r.bias_rad_s = st[_k.S_RBIAS:_k.S_RBIAS + 3]
        r._holdoff_left_s = st[_k.S_HOLDOFF]
        r.gated_for_s = st[_k.S_GATED]
        r.active = st[_k.S_ACTIVE] != 0.0
        r.error_rad = tuple(st[_k.S_ERR:_k.S_ERR + 3])  # type: ignore[assignment]
        m: Any = self.mech
        c = tuple(st[_k.S_C:_k.S_C + 9])
        if self.mech.name == "euler":
            m.alpha, m.beta, m.gamma = st[_k.S_EUL:_k.S_EUL + 3]
            m.near_singularity = st[_k.S_NEARSING] != 0.0
        else:
            m.q = tuple(st[_k.S_QUAT:_k.S_QUAT + 4])
        m._c = c
        self._cov_dt = st[_k.S_COVDT]
        if st[_k.S_HASCOV] != 0.0:
            cv = st[_k.S_COV:_k.S_COV + _k.N_COV]
            rv, av = cv[81], cv[82]
            self._cov_cache = (cv[0:36], cv[36:72], cv[72:81],
                               [rv, 0.0, 0.0, 0.0, rv, 0.0, 0.0, 0.0, rv],
                               [av, 0.0, 0.0, 0.0, av, 0.0, 0.0, 0.0, av])
        else:
            self._cov_cache = None
        self._t_prev_ns = int(self._kints[_k.I_TPREV])

    def _push(self) -> None:
        """Hand the solution to the compiled loop (it owns it until :meth:`sync`)."""
        st = self._kst
        st[_k.S_P:_k.S_P + 3] = self._p
        st[_k.S_V:_k.S_V + 3] = self._v
        st[_k.S_APREV:_k.S_APREV + 3] = self._a_prev
        st[_k.S_WPREV:_k.S_WPREV + 3] = self._w_prev
        r = self.righting
        st[_k.S_RBIAS:_k.S_RBIAS + 3] = r.bias_rad_s
        st[_k.S_HOLDOFF] = r._holdoff_left_s
        st[_k.S_GATED] = r.gated_for_s
        st[_k.S_ACTIVE] = 1.0 if r.active else 0.0
        st[_k.S_ERR:_k.S_ERR + 3] = r.error_rad
        m: Any = self.mech
        if self.mech.name == "euler":
            st[_k.S_EUL:_k.S_EUL + 3] = (m.alpha, m.beta, m.gamma)
            st[_k.S_NEARSING] = 1.0 if m.near_singularity else 0.0
        else:
            st[_k.S_QUAT:_k.S_QUAT + 4] = m.q
        st[_k.S_C:_k.S_C + 9] = self.mech.matrix()
        st[_k.S_COVDT] = self._cov_dt
        cache = self._cov_cache
        st[_k.S_HASCOV] = 0.0 if cache is None else 1.0
        if cache is not None:
            st[_k.S_COV:_k.S_COV + 36] = cache[0]
            st[_k.S_COV + 36:_k.S_COV + 72] = cache[1]
            st[_k.S_COV + 72:_k.S_COV + 81] = cache[2]
            st[_k.S_COV + 81] = cache[3][0]
            st[_k.S_COV + 82] = cache[4][0]
        assert self._t_prev_ns is not None  # navigating
        self._kints[_k.I_TPREV] = self._t_prev_ns
        self._k_live = True

    def _kernel_inputs(self) -> NDArray[np.float64]:
        """The Python-owned inputs of the compiled loop, packed for this call."""
        inp = self._kinp
        ab, gb, k = self._accel_bias, self._rate_bias, self._comp
        inp[0], inp[1], inp[2] = ab
        inp[3], inp[4], inp[5] = gb
        inp[6], inp[7], inp[8], inp[9], inp[10], inp[11] = k
        inp[_k.I_COMPON] = 0.0 if self._comp_ref is None else 1.0
        inp[_k.I_RIGHTING] = 1.0 if self.righting.enabled else 0.0
        tt = self.temperature.t_ns
        ints = self._kints
        ints[_k.I_HASTEMP] = 0 if tt is None else 1
        ints[_k.I_TTEMP] = 0 if tt is None else tt
        return inp

    def _kernel_config(self) -> NDArray[np.float64]:
        cfg, rc, ec = self.config, self.config.righting_config, self.config.errors
        c = np.zeros(_k.N_CFG)
        c[_k.C_G] = cfg.gravity_m_s2
        c[_k.C_KP], c[_k.C_KI] = rc.c_reg_phi, rc.c_reg_omega
        c[_k.C_AGATE], c[_k.C_RGATE] = rc.accel_gate_m_s2, rc.rate_gate_rad_s
        c[_k.C_HOLD], c[_k.C_MAXB] = rc.holdoff_s, rc.max_bias_rad_s
        c[_k.C_GAP], c[_k.C_TTIMEOUT] = cfg.gap_threshold_s, cfg.temperature_timeout_s
        c[_k.C_COVINT] = cfg.covariance_interval_s
        c[_k.C_COSLIM] = math.cos(math.radians(cfg.singular_pitch_deg))
        c[_k.C_PSI0] = self.psi0
        c[_k.C_MECH] = 0.0 if cfg.mechanisation == "euler" else 1.0
        c[_k.C_AND], c[_k.C_GND] = ec.accel_noise_density, ec.gyro_noise_density
        c[_k.C_ABSD], c[_k.C_GBSD] = ec.accel_bias_stddev_m_s2, ec.gyro_bias_stddev_rad_s
        c[_k.C_ABW], c[_k.C_GBW] = ec.accel_bias_walk, ec.gyro_bias_walk
        return c


class TemperatureHold:
    """Holds IMU samples until the temperature of their stamp has been handed in (the node).

    The live node receives ``imu/data_raw`` and ``imu/temperature`` on two topics, in any
    interleaving. A sample whose stamp is beyond the newest temperature stamp (of its epoch,
    :meth:`NavCore.temperature_ready_count`) is held for at most ``wait_s`` on the caller's
    arrival clock, then processed with the latest temperature there is. Nothing is held while
    compensation is off or no temperature arrived for ``temperature_timeout_s`` (a missing
    stream: no compensation, no added latency). Time is an argument (``now_ns``, the node's
    monotonic clock); ``tag`` is the caller's per-sample value (the node: its frame id index).
    """

    def __init__(self, core: NavCore, wait_s: float) -> None:
        self.core = core
        self.wait_ns = int(wait_s * 1e9)
        self.alive_ns = int(core.config.temperature_timeout_s * 1e9)
        self._last_temp_ns: int | None = None
        self._t: list[NDArray[np.int64]] = []
        self._imu: list[NDArray[np.float64]] = []
        self._tag: list[NDArray[np.int64]] = []
        self._arr: list[NDArray[np.int64]] = []

    @property
    def held(self) -> int:
        return sum(len(t) for t in self._t)

    def add_temperature(self, t_ns: int, temp_c: float, now_ns: int) -> None:
        self.core.add_temperature(t_ns, temp_c)
        self._last_temp_ns = now_ns

    def add_imu(self, t_ns: NDArray[np.int64], imu: NDArray[np.float64],
                tag: NDArray[np.int64], now_ns: int) -> None:
        self._t.append(np.asarray(t_ns, dtype=np.int64))
        self._imu.append(np.asarray(imu, dtype=np.float64).reshape(-1, 6))
        self._tag.append(np.asarray(tag, dtype=np.int64))
        self._arr.append(np.full(len(t_ns), now_ns, dtype=np.int64))

    def release(self, now_ns: int) -> list[tuple[NDArray[np.int64], NavBlock]]:
        """Process every sample that may go now; returns (tags, solutions) per processed run."""
        if not self._t:
            return []
        t = np.concatenate(self._t) if len(self._t) > 1 else self._t[0]
        imu = np.concatenate(self._imu) if len(self._imu) > 1 else self._imu[0]
        tag = np.concatenate(self._tag) if len(self._tag) > 1 else self._tag[0]
        arr = np.concatenate(self._arr) if len(self._arr) > 1 else self._arr[0]
        core = self.core
        hold = (core.comp_model is not None and self.wait_ns > 0
                and self._last_temp_ns is not None
                and now_ns - self._last_temp_ns <= self.alive_ns)
        done: list[tuple[NDArray[np.int64], NavBlock]] = []
        i, n = 0, len(t)
        while i < n:
            if hold:
                ready = core.temperature_ready_count(t[i:])
                expired = int(np.searchsorted(arr[i:], now_ns - self.wait_ns, side="right"))
                c = max(ready, expired)
            else:
                c = n - i
            if c == 0:
                break
            done.append((tag[i:i + c], core.add_imu_block(t[i:i + c], imu[i:i + c])))
            i += c
        if i >= n:
            self._t, self._imu, self._tag, self._arr = [], [], [], []
        else:
            self._t, self._imu, self._tag, self._arr = [t[i:]], [imu[i:]], [tag[i:]], [arr[i:]]
        return done
