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

Aiding: :class:`NavCore` keeps the whole-state solution (p_n, v_n, attitude, sensor offsets,
rate-drift estimate) and an :class:`ErrorModel` over the 18-element error state; an aiding
update (GPS, zero velocity; :mod:`ins_nav_core.aiding`) computes an error-state correction with
``ErrorModel.update`` and feeds it back with :meth:`NavCore.apply_correction`, without touching
the mechanisation.

One pipeline, one step: the solution is one :data:`ins_nav_core.state.NAV_STATE` record and
the covariance one 18×18 array; steps 2–7 are :func:`ins_nav_core.step.nav_step`, run for
every navigating sample by the compiled :func:`ins_nav_core.step.navigate_block`. This class
does the decisions around it (step 1, initialisation, temperatures by stamp, services).
:meth:`NavCore.add_imu` takes one sample, :meth:`NavCore.add_imu_block` arrays of samples (the
same code: a block of one); ``strapdown_node`` hands it the samples waiting in its queue, ``ins
replay`` large blocks. :class:`ins_nav_core.hold.TemperatureHold` holds the node's samples for
the temperature of their stamp. The temperature queue is the mixin
:class:`ins_nav_core.temperatures.TemperatureInputs`, the read-only views and the status the
mixin :class:`ins_nav_core.views.NavViews`; the step's configuration record comes from
:meth:`ins_nav_core.params.NavConfig.step_record`.

Units: SI, stamps in integer nanoseconds; vectors in ``imu_link`` (``_b``) or ENU (``_n``).
"""

from __future__ import annotations

import enum
import math

import numpy as np
from numpy.typing import NDArray

from ins_nav_core import step as _step
from ins_nav_core.aiding import Aiding, GpsFix, GpsVelocity
from ins_nav_core.alignment import AlignmentResult, AlignmentWindow
from ins_nav_core.blocks import NavBlock, NavCounters, NavOutput
from ins_nav_core.compensation import CompensationModel, TemperatureReference, TemperatureTracker
from ins_nav_core.errors_model import ErrorModel
from ins_nav_core.mechanisation import Mechanisation, make_mechanisation
from ins_nav_core.params import NavConfig
from ins_nav_core.righting import Righting
from ins_nav_core.state import N_COVARIANCE, N_SOLUTION, new_state
from ins_nav_core.temperatures import TemperatureInputs
from ins_nav_core.views import NavViews

__all__ = ["NavBlock", "NavConfig", "NavCore", "NavCounters", "NavOutput", "NavPhase"]



class NavPhase(enum.Enum):
    WAITING = "waiting for initialisation"
    INITIALISING = "initialising"
    NAVIGATING = "navigating"


class NavCore(TemperatureInputs, NavViews):
    """Streaming strapdown navigation: feed samples in stamp order, get a solution per sample."""

    def _navigating(self) -> bool:
        return self.phase is NavPhase.NAVIGATING

    def __init__(self, config: NavConfig, compensation: CompensationModel | None = None) -> None:
        self.config = config
        self.psi0 = math.radians(config.initial_heading_deg)
        self.comp_model = compensation if config.compensation else None
        self.temperature = (self.comp_model.tracker() if self.comp_model
                            else TemperatureTracker((0.0,), (30.0,), 5.0))
        self._st = new_state()  # the solution (one NAV_STATE record)
        self._cfg = config.step_record()  # what the compiled step reads
        self.righting = Righting(config.righting_config, self._st)
        self.righting.enabled = config.righting
        self.errors = ErrorModel(config.errors)
        self.counters = NavCounters()
        self.mech: Mechanisation = make_mechanisation(
            config.mechanisation, self.psi0, math.radians(config.singular_pitch_deg), self._st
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
        self._temp_last: tuple[int, float] | None = None  # last plausible temperature
        self.t_received_ns: int | None = None  # newest IMU stamp received (maybe held)
        self._comp_ref: TemperatureReference | None = None
        self.aiding = Aiding(config.aiding, self)
        self._aid = config.aiding.active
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
        """Drop the solution and wait for a new initialisation (the ``ins/reset`` service); the
        temperature history starts again too (every estimator state is cleared)."""
        self._clear_solution()
        self.temperature.reset()
        self._temp_last = None
        self._st[0]["has_temp"] = 0
        self.phase = NavPhase.WAITING
        self._window = None
        self.last_event = "reset"

    def set_righting(self, enabled: bool) -> None:
        self.righting.enabled = enabled

    def note_received(self, t_ns: int) -> None:
        """IMU samples up to ``t_ns`` have arrived (a hold may keep them a little): a GPS
        measurement is 'from the future' only against what arrived."""
        self.t_received_ns = int(t_ns)

    def add_gps_fix(self, fix: GpsFix) -> None:
        """A ``gps/fix``: applied at its stamp (:mod:`ins_nav_core.aiding`)."""
        self.aiding.add_fix(fix)

    def add_gps_velocity(self, vel: GpsVelocity) -> None:
        """A ``gps/vel`` (ENU): applied at its stamp."""
        self.aiding.add_velocity(vel)

    # ------------------------------------------------------------------ inputs
    def add_imu(
        self, t_ns: int, ax: float, ay: float, az: float, wx: float, wy: float, wz: float
    ) -> NavOutput | None:
        """Process one sample; returns the solution, or None while not navigating."""
        blk = self.add_imu_block(np.array([t_ns], dtype=np.int64),
                                 np.array([[ax, ay, az, wx, wy, wz]], dtype=np.float64))
        return blk.output(0) if blk.valid[0] else None

    def add_imu_block(self, t_ns: NDArray[np.int64], imu: NDArray[np.float64]) -> NavBlock:
        """Process samples ``t_ns`` (N,) with ``imu`` (N, 6) = (ax, ay, az, wx, wy, wz), in order.

        Navigating samples run through :func:`ins_nav_core.step.navigate_block` up to the next
        event or temperature stamp; each event sample is decided here (:meth:`_event`).
        """
        t_ns = np.ascontiguousarray(t_ns, dtype=np.int64)
        imu = np.ascontiguousarray(imu, dtype=np.float64).reshape(-1, 6)
        n = len(t_ns)
        if n:
            last, rec = int(t_ns[-1]), self.t_received_ns
            if rec is None or last > rec or int(t_ns[0]) < (self._t_prev_ns or 0):
                self.t_received_ns = last
        aid = self._aid
        if aid:  # a roll-back is asked for only by a GPS measurement (aiding active)
            self.aiding.flush()
        out = np.empty((n, N_SOLUTION))
        cov = np.empty((n, N_COVARIANCE))
        valid = np.zeros(n, dtype=np.bool_)
        monotone = n < 2 or bool(np.all(t_ns[1:] > t_ns[:-1]))
        st, cfg, P = self._st, self._cfg, self.errors.P
        i = 0
        while i < n:
            if self.phase is NavPhase.NAVIGATING:
                end = self._navigable_end(t_ns, i, monotone) if self._temp_pending else n
                if aid:
                    end = self._aiding_end(t_ns, i, end, monotone)
                j = _step.navigate_block(t_ns, imu, st, cfg, P, out, cov, valid, i, end)
                if j > i:
                    if aid:
                        self.aiding.after_block(t_ns[i:j], imu[i:j])
                    c = self.counters
                    c.samples += j - i
                    c.outputs += j - i
                    self._t_prev_ns = int(t_ns[j - 1])
                    i = j
                    if i >= n:
                        break
                    if j == end:
                        continue  # not an event: the next temperature is due at sample j
            valid[i] = self._event(int(t_ns[i]), imu[i], out[i], cov[i])
            i += 1
        return NavBlock(t_ns, valid, out, cov)

    def _aiding_end(self, t_ns: NDArray[np.int64], i: int, end: int, monotone: bool) -> int:
        """Measurements and steps of the aiding due at sample ``i``; the loop stops before the
        next one."""
        t_i, t_prev = int(t_ns[i]), int(self._st[0]["t_prev_ns"])  # the solution's time
        if not t_prev < t_i <= t_prev + self.config.gap_threshold_s * 1e9:
            return end  # an event: decided by _event first
        self.aiding.before_sample(t_i)
        stop = self.aiding.next_stop_ns()
        if monotone:
            k = int(np.searchsorted(t_ns, stop, side="left"))
        else:
            hit = t_ns[i:] >= stop
            k = i + int(np.argmax(hit)) if hit.any() else len(t_ns)
        return max(i + 1, min(end, k)) if end > i else end

    def renavigate(self, t_ns: NDArray[np.int64], imu: NDArray[np.float64],
                   comp_events: list[tuple[int, NDArray[np.float64], int, int, float]]) -> None:
        """Navigate samples again after a roll-back (:mod:`ins_nav_core.aiding`): the same loop,
        no counters, no outputs; ``comp_events`` (the temperature corrections as they were
        applied) are applied again before the first sample at or after their stamps."""
        n = len(t_ns)
        out = np.empty((n, N_SOLUTION))
        cov = np.empty((n, N_COVARIANCE))
        valid = np.zeros(n, dtype=np.bool_)
        s = self._st[0]
        ev = list(comp_events)
        i = 0
        while i < n:
            t_i = int(t_ns[i])
            while ev and ev[0][0] <= t_i:
                _, comp, t_temp, has_temp, comp_on = ev.pop(0)
                s["comp"], s["t_temp_ns"], s["has_temp"], s["comp_on"] = (comp, t_temp,
                                                                          has_temp, comp_on)
            end = n if not ev else int(np.searchsorted(t_ns, ev[0][0], side="left"))
            end = self._aiding_end(t_ns, i, max(end, i + 1), True)
            j = _step.navigate_block(t_ns, imu, self._st, self._cfg, self.errors.P, out, cov,
                                     valid, i, end)
            if j <= i:
                break  # cannot happen for samples navigated before; never loop forever
            self.aiding.after_block(t_ns[i:j], imu[i:j])
            i = j
        for _, comp, t_temp, has_temp, comp_on in ev:  # stamped after the last sample
            s["comp"], s["t_temp_ns"], s["has_temp"], s["comp_on"] = (comp, t_temp, has_temp,
                                                                      comp_on)

    def _navigable_end(self, t_ns: NDArray[np.int64], i: int, monotone: bool) -> int:
        """Apply the temperatures due at sample ``i``; the compiled loop may run up to the
        returned index (the first sample at or after the next queued temperature's stamp)."""
        pend = self._temp_pending
        if not pend:
            return len(t_ns)
        t_i, t_prev = int(t_ns[i]), self._t_prev_ns
        gap_ns = self.config.gap_threshold_s * 1e9
        if pend[0][0] <= t_i and t_prev is not None and t_prev < t_i and t_i - t_prev <= gap_ns:
            self._apply_temperatures(t_i)  # what the event path would do at sample i
        if not (pend := self._temp_pending):
            return len(t_ns)
        tp = pend[0][0]
        if monotone:
            end = int(np.searchsorted(t_ns, tp, side="left"))
        else:
            hit = t_ns[i:] >= tp
            end = i + int(np.argmax(hit)) if hit.any() else len(t_ns)
        return max(end, i)

    def _event(self, t_ns: int, row: NDArray[np.float64], out: NDArray[np.float64],
               cov: NDArray[np.float64]) -> bool:
        """Step 1 for one sample the compiled loop stopped at (or any sample while not
        navigating); returns whether it produced a solution (written to ``out``/``cov``)."""
        self.counters.samples += 1
        if not np.isfinite(row).all():
            self.counters.rejected_nonfinite += 1
            return False
        if (np.abs(row[0:3]) > self.config.plausible_accel_m_s2).any() or \
                (np.abs(row[3:6]) > self.config.plausible_rate_rad_s).any():
            self.counters.rejected_implausible += 1
            return False
        t_prev = self._t_prev_ns
        if t_prev is not None and t_ns < t_prev:
            self._temperature_epoch(t_prev)
        if t_prev is not None and self.phase is not NavPhase.WAITING:
            if t_ns == t_prev:
                self.counters.rejected_duplicate += 1
                return False
            if t_ns < t_prev:
                self.counters.resets_backwards += 1
                self._restart("time jumped backwards")
            elif (t_ns - t_prev) * 1e-9 > self.config.gap_threshold_s:
                self.counters.resets_gap += 1
                self._restart(f"gap of {(t_ns - t_prev) * 1e-9:.3f} s in the data")
        self._t_prev_ns = t_ns
        if self._temp_pending and self._temp_pending[0][0] <= t_ns:
            self._apply_temperatures(t_ns)
        if self.phase is NavPhase.NAVIGATING:  # t_prev < t_ns within the gap: a plain step
            _step.navigate_block(np.array([t_ns], dtype=np.int64), row.reshape(1, 6), self._st,
                                 self._cfg, self.errors.P, out.reshape(1, -1),
                                 cov.reshape(1, -1), np.zeros(1, dtype=np.bool_), 0, 1)
            self.counters.outputs += 1
            return True
        if self.phase is NavPhase.INITIALISING:
            v = row.tolist()
            self._initialise(t_ns, v[0], v[1], v[2], v[3], v[4], v[5])
        return False

    # ------------------------------------------------------------------ aiding hook
    def apply_correction(self, dx: list[float] | NDArray[np.float64]) -> None:
        """Feed back an error-state correction (true − estimated, see errors_model)."""
        _step.apply_correction(self._st, self._cfg, np.asarray(dx, dtype=np.float64))

    # ------------------------------------------------------------------ internals
    def _clear_solution(self) -> None:
        s = self._st[0]
        for name in ("pos_enu_m", "vel_enu_m_s", "accel_prev_enu_m_s2", "rate_prev_b_rad_s",
                     "accel_bias_m_s2", "gyro_bias_rad_s", "gyro_scale", "comp", "cov"):
            s[name] = 0.0
        s["comp_on"] = 0.0
        s["cov_dt_s"] = 0.0
        s["cov_fdt_enu"] = 0.0
        s["cov_wdt_b"] = 0.0
        s["has_cov"] = 0.0
        self._comp_ref = None
        self.righting.reset()
        self.errors.reset()
        self.mech.set_attitude(0.0, 0.0, 0.0)
        self.aiding.reset()
        s["righting_allowed"] = 1.0 if self.config.aiding.righting_gate == "accel" else 0.0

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
        s = self._st[0]
        s["accel_bias_m_s2"] = res.accel_bias_m_s2
        s["gyro_bias_rad_s"] = res.rate_bias_rad_s
        self.mech.set_attitude(*res.euler_rad)
        ec = self.errors.config
        if res.levelled_from_gravity:
            # Bank and pitch from gravity: their error is the factory offsets' error / g, one
            # unknown with the offsets (with or without zero-velocity updates).
            self.errors.seed_tilt(s["c_nb"], self.config.gravity_m_s2,
                                  (ec.factory_accel_bias_stddev_m_s2
                                   / self.config.gravity_m_s2) ** 2)
        elif not self.config.aiding.zupt:
            # Without zero-velocity updates: the tilt that the window's gravity shows (assume_level)
            # is uncertainty, correlated with the offsets. With them, that weakly observable
            # combination lets each update's feedback walk the tilt and the offsets together
            # (1° in 30 s at rest on the demo's bag), so the plain prior stays (a tilt beyond
            # level_tolerance_deg is levelled from gravity instead).
            tilt_var = ec.init_tilt_stddev_rad ** 2 + res.gravity_tilt_rad ** 2
            self.errors.seed_tilt(s["c_nb"], self.config.gravity_m_s2, tilt_var)
        if use_temp and self.comp_model is not None:
            self._comp_ref = self.temperature.reference()
        s["comp"] = 0.0
        s["comp_on"] = 0.0 if self._comp_ref is None else 1.0
        s["pos_enu_m"] = 0.0
        s["vel_enu_m_s"] = 0.0
        # The window's mean specific force, corrected, is g·up by construction: a_n starts at 0.
        s["accel_prev_enu_m_s2"] = 0.0
        s["rate_prev_b_rad_s"] = 0.0
        s["t_prev_ns"] = t_ns
        if self._aid:
            self.aiding.on_initialised(t_ns)
        self.phase = NavPhase.NAVIGATING
        self.last_event = res.reason + ("" if use_temp or self.comp_model is None else
                                        " without temperature compensation (no temperature)")
