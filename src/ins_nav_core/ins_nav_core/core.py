"""The per-sample navigation pipeline shared by ``strapdown_node`` and ``ins replay`` (pure).

Per IMU sample, in the order of the paper's 'Espresso' data flow (Appendix A, §6):

1. checks: non-finite values are rejected and counted; dt comes from the sample stamps; a
   duplicate stamp is rejected, a backward jump or a gap above ``gap_threshold_s`` drops the
   solution and starts a new initialisation window;
2. temperature compensation relative to the reference taken at initialisation
   (:mod:`ins_nav_core.compensation`; none while the temperature stream is missing);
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

Units: SI, stamps in integer nanoseconds; vectors in ``imu_link`` (``_b``) or ENU (``_n``).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

from ins_nav_core.alignment import AlignmentConfig, AlignmentResult, AlignmentWindow
from ins_nav_core.attitude import Mat3, Quat, matrix_to_quat, quat_to_euler, quat_to_matrix
from ins_nav_core.compensation import CompensationModel, TemperatureTracker
from ins_nav_core.errors_model import ErrorModel, ErrorModelConfig
from ins_nav_core.mechanisation import Mechanisation, make_mechanisation
from ins_nav_core.righting import Righting, RightingConfig

__all__ = ["NavConfig", "NavCore", "NavOutput", "NavPhase"]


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
        self._clear_solution()

    # ------------------------------------------------------------------ control
    def request_initialize(self) -> tuple[bool, str]:
        """Start an initialisation window at the next sample (the ``ins/initialize`` service)."""
        if self.phase is NavPhase.INITIALISING:
            return False, "an initialisation is already running"
        self._clear_solution()
        self.phase = NavPhase.INITIALISING
        self._window = None
        return True, "initialisation started"

    def reset(self) -> None:
        """Drop the solution and wait for a new initialisation (the ``ins/reset`` service)."""
        self._clear_solution()
        self.phase = NavPhase.WAITING
        self._window = None
        self.last_event = "reset"

    def set_righting(self, enabled: bool) -> None:
        self.righting.enabled = enabled

    # ------------------------------------------------------------------ inputs
    def add_temperature(self, t_ns: int, temp_c: float) -> None:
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
        self.counters.samples += 1
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)
                and math.isfinite(wx) and math.isfinite(wy) and math.isfinite(wz)):
            self.counters.rejected_nonfinite += 1
            return None
        t_prev = self._t_prev_ns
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
        phase = self.phase
        if phase is NavPhase.NAVIGATING:
            return self._navigate(t_ns, t_prev, ax, ay, az, wx, wy, wz)
        if phase is NavPhase.INITIALISING:
            self._initialise(t_ns, ax, ay, az, wx, wy, wz)
        return None

    # ------------------------------------------------------------------ aiding hook
    def apply_correction(self, dx: list[float]) -> None:
        """Feed back an error-state correction (true − estimated, see errors_model)."""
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
        return self.mech.near_singularity

    @property
    def compensating(self) -> bool:
        return self._comp_ref is not None

    def status(self) -> dict[str, object]:
        """Key figures for ``/diagnostics`` (all plain values)."""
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
        return quat_to_matrix(self.mech.quat())
