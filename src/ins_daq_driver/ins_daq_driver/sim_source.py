"""The simulated sensor board: a physical model of the paper's board (pure; no rclpy).

Truth (``ins_sim.trajectory``, imu_link) → board axes (the board file's axis map) → sensor
errors → analog chain (``signal_chain``: Butterworth, amplifier, clipping, 12-bit ADC).

Sensor errors of inertial channel j (sensor units g or °/s; board axes; per triad)::

    x   = M · x_true                                 misalignment, M = I + E, E_ij ~ N(0, σ_m²)
    u_j = (1 + s_j + c_s·(T_j − 25)) · x_j           scale factor (per seed) and its tempco
          + nl · FS · (x_j / FS)²                    bow nonlinearity (fraction of full scale)
          + b0_j + b_GM,j(t)                         turn-on bias (per seed), Gauss–Markov bias
          + (a1·(T_j − 25) + a2·(T_j − 25)² + a_d·dT_j/dt) · LSB / (gain · sensitivity)
          + w_j,  w ~ N(0, ND² · f_int / 2)          white noise of density ND (one-sided)

``T_j`` is the sensor's own temperature, a first-order lag (τ = ``thermal_tau_s``) behind the
board's air temperature; the temperature drift coefficients a1, a2, a_d are in ADC ticks as the
paper states them (§6.5). The temperature channel reads the air temperature (AD780) plus an
offset and white noise. Air-temperature profiles: ``constant``, ``warmup`` (exponential approach)
and ``chamber`` (the paper's climate-chamber steps 60, 50, …, 10 °C, each held, linear ramps).

Everything is deterministic for a seed: the random draws of a block are taken in sample order
from one generator, so generating N samples at once or in any split of blocks gives identical
output. :class:`SimBoard` generates as fast as possible; :class:`SimSource` paces it to the
monotonic clock (the node's backend).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from ins_common.errors import ConfigError
from ins_daq_driver.board import Board, SensorErrors
from ins_daq_driver.signal_chain import SignalChain, oversampling_factor
from ins_daq_driver.source import DaqBlock, DaqSource, SourceStats, sample_stamps_ns

__all__ = ["PROFILES", "SimBoard", "SimSource", "TemperatureProfile", "TruthLike", "TruthSampler"]

Array = NDArray[np.float64]
PROFILES = ("constant", "warmup", "chamber")
_REF_TEMP_C = 25.0


class TruthLike(Protocol):
    """What the simulator needs from a truth sample (``ins_sim.trajectory.TruthState``)."""

    @property
    def specific_force_b_m_s2(self) -> Array: ...

    @property
    def rate_b_rad_s(self) -> Array: ...


TruthSampler = Callable[[Array], TruthLike]


@dataclass(frozen=True)
class TemperatureProfile:
    """Board air temperature over simulated time.

    - ``constant``: ``start_c``.
    - ``warmup``: ``end_c + (start_c − end_c)·exp(−t/tau_s)``.
    - ``chamber``: from ``start_c`` (paper: 60 °C) down in ``step_c`` steps to ``end_c``
      (paper: 10 °C), each level held ``hold_s`` (paper: 20 min), ramps at ``ramp_c_per_min``.
    """

    kind: str = "constant"
    start_c: float = 25.0
    end_c: float = 40.0
    tau_s: float = 600.0
    step_c: float = 10.0
    hold_s: float = 1200.0
    ramp_c_per_min: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in PROFILES:
            raise ConfigError(
                f"temperature profile '{self.kind}' is not one of: {', '.join(PROFILES)}"
            )
        if self.tau_s <= 0 or self.hold_s <= 0 or self.ramp_c_per_min <= 0 or self.step_c <= 0:
            raise ConfigError("temperature profile: tau, hold, ramp and step must be > 0")

    def levels(self) -> list[float]:
        n = math.floor(abs(self.start_c - self.end_c) / self.step_c + 1e-9)
        sign = -1.0 if self.end_c < self.start_c else 1.0
        lv = [self.start_c + sign * self.step_c * i for i in range(n + 1)]
        if abs(lv[-1] - self.end_c) > 1e-9:
            lv.append(self.end_c)
        return lv

    def air_c(self, t_s: Array) -> Array:
        t = np.asarray(t_s, dtype=np.float64)
        if self.kind == "constant":
            return np.full_like(t, self.start_c)
        if self.kind == "warmup":
            out: Array = self.end_c + (self.start_c - self.end_c) * np.exp(-t / self.tau_s)
            return out
        # chamber: piecewise linear through (hold, ramp) knots
        lv = self.levels()
        knots_t = [0.0]
        knots_v = [lv[0]]
        for a, b in itertools.pairwise(lv):
            knots_t.append(knots_t[-1] + self.hold_s)
            knots_v.append(a)
            knots_t.append(knots_t[-1] + abs(b - a) / self.ramp_c_per_min * 60.0)
            knots_v.append(b)
        knots_t.append(knots_t[-1] + self.hold_s)
        knots_v.append(lv[-1])
        res: Array = np.interp(t, knots_t, knots_v)
        return res


def _gm_coeff(dt_s: float, tau_s: float) -> float:
    return math.exp(-dt_s / tau_s)


class SimBoard:
    """The simulated board generating consecutive samples as fast as possible.

    ``truth`` maps sample times (N,) in seconds to an object with ``specific_force_b_m_s2`` and
    ``rate_b_rad_s`` (N, 3) in imu_link, e.g. ``ins_sim.trajectory.make_trajectory(...).sample``.
    """

    def __init__(
        self,
        board: Board,
        truth: TruthSampler,
        rate_hz: float,
        seed: int,
        temperature: TemperatureProfile | None = None,
        min_internal_rate_hz: float = 2000.0,
        quantise: bool = True,
        errors: bool = True,
    ) -> None:
        if rate_hz <= 0:
            raise ConfigError(f"rate_hz must be > 0, got {rate_hz}")
        self.board = board
        self.truth = truth
        self.rate_hz = float(rate_hz)
        self.temperature = temperature or TemperatureProfile()
        self.errors_on = errors
        self.k = oversampling_factor(self.rate_hz, min_internal_rate_hz)
        self.internal_rate_hz = self.k * self.rate_hz
        self.chain = SignalChain(board, self.internal_rate_hz, quantise=quantise)
        self.n_done = 0  # output samples generated so far
        self._rng_noise = np.random.default_rng([seed, 1])
        rng_const = np.random.default_rng([seed, 0])

        inertial = board.channels[:6]
        missing = sorted({c.sensor for c in inertial} - board.sensors.keys())
        if missing:
            raise ConfigError(f"board file: no simulation truth under 'sensors' for: {missing}")
        tname = board.channels[6].sensor
        if tname not in board.temperature_sensors:
            raise ConfigError(f"board file: no 'temperature_sensor.{tname}' entry")
        self._temp_err = board.temperature_sensors[tname]
        self._sens: list[SensorErrors] = [board.sensors[c.sensor] for c in inertial]
        S = self._sens

        def vec(attr: str) -> Array:
            return np.array([float(getattr(s, attr)) for s in S])

        # Per-seed constants (drawn once, in a fixed order).
        z = rng_const.standard_normal((6,))
        self.turn_on_bias = vec("turn_on_bias_sigma") * z
        self.scale_error = vec("scale_factor_sigma") * rng_const.standard_normal((6,))
        self.misalign: list[Array] = []
        for triad in (slice(0, 3), slice(3, 6)):
            sig = np.radians(vec("misalignment_sigma_deg")[triad])
            E = rng_const.standard_normal((3, 3)) * sig[:, None]
            np.fill_diagonal(E, 0.0)
            self.misalign.append(np.eye(3) + E)
        gm_sigma = vec("bias_instability_sigma")
        self._gm_a = np.array([_gm_coeff(1.0 / self.internal_rate_hz, s.bias_instability_tau_s)
                               for s in S])
        self._gm_drive = gm_sigma * np.sqrt(1.0 - self._gm_a**2)
        self._gm_state = gm_sigma * rng_const.standard_normal((6,))
        self._noise_sigma = vec("noise_density") * math.sqrt(self.internal_rate_hz / 2.0)
        self._fs = vec("full_scale")
        self._nl = vec("nonlinearity_fs")
        self._sf_tc = vec("scale_factor_tempco_per_c")
        lsb_units = board.lsb_v / np.array([c.v_per_unit for c in inertial])
        self._a1 = vec("temp_static_ticks_per_c") * lsb_units
        self._a2 = vec("temp_static_ticks_per_c2") * lsb_units
        self._ad = vec("temp_dynamic_ticks_per_c_s") * lsb_units
        self._tau_th = vec("thermal_tau_s")
        self._th_a = np.exp(-1.0 / (self.internal_rate_hz * self._tau_th))
        self._th_state: Array | None = None  # sensor temperatures (6,)
        self._g = board.gravity_m_s2

    # -------------------------------------------------------------------------------------

    def _sensor_temps(self, air: Array) -> tuple[Array, Array]:
        """First-order lag of each sensor behind the air (exact discretisation) and its rate."""
        if self._th_state is None:
            self._th_state = np.full(6, air[0])
        Ts = np.empty((air.shape[0], 6))
        for j in range(6):
            a = self._th_a[j]
            y, _zf = signal.lfilter([1.0 - a], [1.0, -a], air, zi=[a * self._th_state[j]])
            Ts[:, j] = y
            self._th_state[j] = y[-1]
        dTs = (air[:, None] - Ts) / self._tau_th
        return Ts, dTs

    def _gauss_markov(self, w: Array) -> Array:
        out = np.empty_like(w)
        for j in range(6):
            a = self._gm_a[j]
            y, _ = signal.lfilter([self._gm_drive[j]], [1.0, -a], w[:, j],
                                  zi=[a * self._gm_state[j]])
            out[:, j] = y
            self._gm_state[j] = y[-1]
        return out

    def generate(self, n: int) -> tuple[Array, Array]:
        """The next ``n`` samples: simulated times (n,) in s and ADC voltages (n, 7)."""
        if n <= 0:
            return np.empty(0), np.empty((0, 7))
        k = self.k
        i0 = self.n_done * k
        m = n * k
        t_int = (i0 + np.arange(m, dtype=np.float64)) / self.internal_rate_hz
        truth = self.truth(t_int)
        f_board_g = self.board.imu_to_board(truth.specific_force_b_m_s2) / self._g
        w_board_dps = np.degrees(self.board.imu_to_board(truth.rate_b_rad_s))
        air = self.temperature.air_c(t_int)
        x = np.empty((m, 6))
        x[:, 0:3] = f_board_g
        x[:, 3:6] = w_board_dps
        draws = self._rng_noise.standard_normal((m, 13))
        u = np.empty((m, 7))
        if self.errors_on:
            x[:, 0:3] = x[:, 0:3] @ self.misalign[0].T
            x[:, 3:6] = x[:, 3:6] @ self.misalign[1].T
            Ts, dTs = self._sensor_temps(air)
            dT = Ts - _REF_TEMP_C
            scale = 1.0 + self.scale_error + self._sf_tc * dT
            u[:, :6] = (
                scale * x
                + self._nl * self._fs * (x / self._fs) ** 2
                + self.turn_on_bias
                + self._gauss_markov(draws[:, 6:12])
                + self._a1 * dT + self._a2 * dT**2 + self._ad * dTs
                + self._noise_sigma * draws[:, 0:6]
            )
            u[:, 6] = air + self._temp_err.offset_c + self._temp_err.noise_c * draws[:, 12]
        else:
            u[:, :6] = x
            u[:, 6] = air
        volts = self.chain.process(u)[::k]
        t_s = (self.n_done + np.arange(n, dtype=np.float64)) / self.rate_hz
        self.n_done += n
        return t_s, volts


class SimSource(DaqSource):
    """The simulated board paced to the monotonic clock: sample n becomes available at
    ``start + n / rate`` (so the delivered rate never drifts), in blocks of at most
    ``max_block_s`` (a stalled process catches up over several reads, losing nothing).

    The board is simulated ahead in blocks of ``gen_block_s`` (the simulation's cost is mostly
    per call, so a few large calls a second cost far less than one per read); the samples are
    still handed out only once they are due, and are the same for any block size (see
    :class:`SimBoard`)."""

    backend = "sim"

    def __init__(
        self,
        sim: SimBoard,
        max_block_s: float = 0.25,
        monotonic_ns: Callable[[], int] = time.monotonic_ns,
        gen_block_s: float = 0.25,
    ) -> None:
        self.sim = sim
        self.rate_hz = sim.rate_hz
        self._max_block = max(1, round(max_block_s * sim.rate_hz))
        self._gen_block = max(1, round(gen_block_s * sim.rate_hz))
        self._mono = monotonic_ns
        self._mono0: int | None = None
        self._t0_ns = 0
        self._stopped = False
        self._delivered = 0  # samples handed out by read()
        self._buf: Array = np.empty((0, 7))  # generated, not yet delivered (and a few before)
        self._buf_first = sim.n_done  # sample index of _buf[0]

    def start(self, t0_ns: int, mono0_ns: int | None = None) -> None:
        """Sample 0 is stamped ``t0_ns`` and becomes available at ``mono0_ns`` on the monotonic
        clock (default: now). A ``mono0_ns`` in the future delays the first sample until then;
        one in the past makes the samples due since then available at once."""
        if self._mono0 is not None:
            raise RuntimeError("SimSource.start called twice")
        self._t0_ns = int(t0_ns)
        self._mono0 = self._mono() if mono0_ns is None else int(mono0_ns)

    def now_ns(self) -> int:
        """The source's monotonic clock, ns (the clock ``start``'s ``mono0_ns`` refers to)."""
        return self._mono()

    @property
    def mono0_ns(self) -> int | None:
        """When sample 0 becomes available on :meth:`now_ns`'s clock (None before start): sample
        n then becomes available at ``mono0_ns + n · 1e9 / rate_hz``."""
        return self._mono0

    def due(self) -> int:
        """Samples that are due by now but not yet delivered."""
        if self._mono0 is None or self._stopped:
            return 0
        elapsed = self._mono() - self._mono0
        # sample n is available once its time has passed: n ≤ elapsed·rate
        total = math.floor(elapsed * self.rate_hz / 1e9) + 1
        return max(0, total - self._delivered)

    def read(self) -> DaqBlock | None:
        n = min(self.due(), self._max_block)
        if n <= 0:
            return None
        first = self._delivered
        missing = first + n - self.sim.n_done
        if missing > 0:
            _, volts = self.sim.generate(max(missing, self._gen_block))
            keep = self._buf[first - self._buf_first:]
            self._buf = np.concatenate([keep, volts]) if len(keep) else volts
            self._buf_first = first
        lo = first - self._buf_first
        self._delivered = first + n
        return DaqBlock(first, sample_stamps_ns(self._t0_ns, first, n, self.rate_hz),
                        self._buf[lo:lo + n])

    def stop(self) -> None:
        self._stopped = True

    def stats(self) -> SourceStats:
        return SourceStats(samples=self._delivered)
