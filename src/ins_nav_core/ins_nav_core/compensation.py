"""Temperature compensation of the six inertial channels (paper §6.5; pure, no rclpy).

Every channel of ``imu_link`` (``accel_x`` … ``rate_z``) has a bias model

    b(T̄, Ṫ) = k · [ P(x(T̄)) + d · Ṫ ],      x(T) = x0 + x_per_c · T

with ``P`` a polynomial (``poly``, highest power first) in the model's own input unit ``x`` (°C
when x0 = 0 and x_per_c = 1, or e.g. raw temperature-channel ticks for the paper's ENV05 fit),
output in the model's unit (e.g. ADC ticks), scaled to SI by ``k`` (``si_per_unit``), ``T̄`` the
temperature averaged over ``mean_window_s`` (an exponential mean with τ = window/2, the same
mean delay as the paper's ~400 s box mean for the ENV05), ``Ṫ`` the rate of change of the board
temperature in °C/s: the derivative of a first-order lag with τ = ``dtdt_tau_s``, (T − T_lag)/τ,
which is the rate of change of a sensor that lags the board air by τ, smoothed over
``dtdt_smooth_s`` against the quantisation of the temperature channel, and ``d`` (``dtdt``)
the dynamic term the paper found for the ENC03 but did not model.

The compensation is applied **relative to the reference** taken at initialisation: the
subtracted correction is b(T̄, Ṫ) − b(T̄_ref, Ṫ_ref), so every constant term cancels and the
zero offsets measured in the initialisation window stay exact at T_ref.

Paper values (ticks of the 12-bit ADC; ``config/compensation_eth2000.yaml`` converts them):
ADXL210 a_comp = a_mess − 0.1·(T − T_ref) ticks; ENC03 ~150 ticks over 60 °C plus a dT/dt term
of similar size; ENV05 ω_comp = ω_mess + 2.608e-5·T³ − 0.0435·T² + 23.213·T − 1981.2 with T in
temperature-channel ticks (so b = −P).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ins_common.config import load_yaml
from ins_common.errors import ConfigError

__all__ = [
    "CHANNELS",
    "ChannelModel",
    "CompensationModel",
    "TemperatureReference",
    "TemperatureTracker",
    "fit_channel",
    "load_compensation",
]

CHANNELS = ("accel_x", "accel_y", "accel_z", "rate_x", "rate_y", "rate_z")


@dataclass(frozen=True, slots=True)
class ChannelModel:
    poly: tuple[float, ...] = ()
    x0: float = 0.0
    x_per_c: float = 1.0
    si_per_unit: float = 1.0
    dtdt: float = 0.0
    mean_window_s: float = 0.0
    dtdt_tau_s: float = 30.0

    def bias(self, t_mean_c: float, dtdt_c_s: float) -> float:
        x = self.x0 + self.x_per_c * t_mean_c
        p = 0.0
        for c in self.poly:
            p = p * x + c
        return self.si_per_unit * (p + self.dtdt * dtdt_c_s)


@dataclass(frozen=True, slots=True)
class CompensationModel:
    channels: tuple[ChannelModel, ...]  # in CHANNELS order
    dtdt_tau_s: float = 30.0
    dtdt_smooth_s: float = 5.0
    name: str = ""
    # 1-σ noise floor of the temperature channel (its quantisation step/√12 at least), °C, and
    # how many standard errors a change must exceed before it is compensated (see
    # TemperatureTracker.relative_biases).
    temperature_noise_floor_c: float = 0.0
    significance_sigma: float = 3.0

    def tracker(self) -> TemperatureTracker:
        """A tracker with this model's windows, time constants and noise figures."""
        return TemperatureTracker(self.windows_s, self.dtdt_taus_s, self.dtdt_smooth_s,
                                  self.temperature_noise_floor_c, self.significance_sigma)

    @property
    def windows_s(self) -> tuple[float, ...]:
        return tuple(sorted({c.mean_window_s for c in self.channels}))

    @property
    def dtdt_taus_s(self) -> tuple[float, ...]:
        return tuple(sorted({c.dtdt_tau_s for c in self.channels}))


def _float(d: dict[str, Any], key: str, default: float, where: str) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where}: '{key}' must be a finite number, got {v!r}")
    return float(v)


def load_compensation(path: str | Path) -> CompensationModel:
    """Read a compensation file (see ``config/compensation_eth2000.yaml``)."""
    data = load_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get("channels"), dict):
        raise ConfigError(f"{path}: expected a mapping with 'channels'")
    chans = data["channels"]
    unknown = sorted(set(chans) - set(CHANNELS))
    if unknown:
        raise ConfigError(f"{path}: unknown channels {', '.join(unknown)}; use {CHANNELS}")
    models: list[ChannelModel] = []
    for name in CHANNELS:
        spec = chans.get(name) or {}
        where = f"{path}: channel {name}"
        if not isinstance(spec, dict):
            raise ConfigError(f"{where}: expected a mapping")
        poly = spec.get("poly", [])
        if not isinstance(poly, list) or not all(
            isinstance(c, (int, float)) and not isinstance(c, bool) for c in poly
        ):
            raise ConfigError(f"{where}: 'poly' must be a list of numbers")
        window = _float(spec, "mean_window_s", 0.0, where)
        if window < 0:
            raise ConfigError(f"{where}: 'mean_window_s' must be ≥ 0")
        ch_tau = _float(spec, "dtdt_tau_s", _float(data, "dtdt_tau_s", 30.0, str(path)), where)
        if ch_tau <= 0:
            raise ConfigError(f"{where}: 'dtdt_tau_s' must be > 0")
        models.append(ChannelModel(
            poly=tuple(float(c) for c in poly),
            x0=_float(spec, "x0", 0.0, where),
            x_per_c=_float(spec, "x_per_c", 1.0, where),
            si_per_unit=_float(spec, "si_per_unit", 1.0, where),
            dtdt=_float(spec, "dtdt", 0.0, where),
            mean_window_s=window,
            dtdt_tau_s=ch_tau,
        ))
    tau = _float(data, "dtdt_tau_s", 30.0, str(path))
    smooth = _float(data, "dtdt_smooth_s", 5.0, str(path))
    if tau <= 0 or smooth <= 0:
        raise ConfigError(f"{path}: 'dtdt_tau_s' and 'dtdt_smooth_s' must be > 0")
    floor = _float(data, "temperature_noise_floor_c", 0.0, str(path))
    z = _float(data, "significance_sigma", 3.0, str(path))
    if floor < 0 or z < 0:
        raise ConfigError(
            f"{path}: 'temperature_noise_floor_c' and 'significance_sigma' must be ≥ 0")
    return CompensationModel(tuple(models), tau, smooth, str(data.get("name", Path(path).stem)),
                             floor, z)


class _Ema:
    """An exponential mean that is unbiased from its first sample: while fewer than τ/dt samples
    have arrived it is their plain mean (gain max(1 − e^(−dt/τ), dt/(elapsed + dt))), so a first,
    quantised reading is not mistaken for a trend. ``var`` is Σw² of its sample weights: the
    variance of the mean of white noise of unit variance."""

    __slots__ = ("tau_s", "value", "var")

    def __init__(self, tau_s: float) -> None:
        self.tau_s = tau_s
        self.value = math.nan
        self.var = 1.0

    def first(self, x: float) -> None:
        self.value = x
        self.var = 1.0

    def add(self, x: float, dt_s: float, elapsed_s: float) -> float:
        k = 1.0 if self.tau_s <= 0.0 else 1.0 - math.exp(-dt_s / self.tau_s)
        g = max(k, dt_s / (elapsed_s + dt_s))
        self.value += g * (x - self.value)
        self.var = (1.0 - g) ** 2 * self.var + g * g
        return self.value


@dataclass(frozen=True, slots=True)
class TemperatureReference:
    """The tracker's estimates when the compensation reference was taken (initialisation)."""

    means: dict[float, float]
    mean_vars: dict[float, float]
    dtdt: dict[float, float]
    noise_c: float


class TemperatureTracker:
    """Board temperature state: latest value, window means and a smoothed dT/dt.

    ``update`` takes each temperature sample with its time; the exponential means use the
    actual spacing of the samples, so any temperature rate works. Every mean is unbiased from the
    first sample (:class:`_Ema`). ``means`` and ``dtdt`` are the raw estimates (what a fit of the
    model uses); :meth:`relative_biases` is what the navigation subtracts: only the part of the
    change since the reference and of dT/dt that is significant against the channel's noise (its
    measured noise, at least ``noise_floor_c``, e.g. the quantisation step/√12) counts, so noise
    and quantisation of the temperature channel cannot invent a drift.
    """

    def __init__(
        self, windows_s: tuple[float, ...], dtdt_taus_s: tuple[float, ...],
        dtdt_smooth_s: float = 5.0, noise_floor_c: float = 0.0, significance: float = 3.0,
    ) -> None:
        self.windows_s = windows_s
        self.dtdt_taus_s = dtdt_taus_s
        self.dtdt_smooth_s = dtdt_smooth_s
        self.noise_floor_c = noise_floor_c
        self.significance = significance
        self.reset()

    def reset(self) -> None:
        # (reference, model, b(T̄_ref, Ṫ_ref) per channel) of the last relative_biases call
        self._ref_biases: tuple[TemperatureReference, CompensationModel, list[float]] | None = None
        self.t_ns: int | None = None
        self._t0_ns = 0
        self.latest_c = math.nan
        self._means = {w: _Ema(0.5 * w) for w in self.windows_s}
        self._slow = {tau: _Ema(tau) for tau in self.dtdt_taus_s}
        self._dtdt = {tau: _Ema(self.dtdt_smooth_s) for tau in self.dtdt_taus_s}
        self._noise = _Ema(60.0)  # of (ΔT)²/2 between successive samples: σ² of white noise
        self._n = 0

    @property
    def valid(self) -> bool:
        return self.t_ns is not None

    @property
    def means(self) -> dict[float, float]:
        return {w: e.value for w, e in self._means.items()}

    @property
    def dtdt(self) -> dict[float, float]:
        return {tau: (0.0 if self.t_ns is None else e.value) for tau, e in self._dtdt.items()}

    @property
    def noise_c(self) -> float:
        """1-σ noise of the temperature channel (measured; at least ``noise_floor_c``), °C."""
        q = self._noise.value if self._n >= 2 else 0.0
        return max(math.sqrt(max(q, 0.0)), self.noise_floor_c)

    def update(self, t_ns: int, temp_c: float) -> bool:
        """Add one sample; returns False (and ignores it) when it is not finite or goes back."""
        if not math.isfinite(temp_c):
            return False
        if self.t_ns is None:
            self.t_ns = self._t0_ns = t_ns
            self.latest_c = temp_c
            for e in self._means.values():
                e.first(temp_c)
            for e in self._slow.values():
                e.first(temp_c)
            for e in self._dtdt.values():
                e.first(0.0)
            self._n = 1
            return True
        dt = (t_ns - self.t_ns) * 1e-9
        if dt <= 0.0:
            return False
        elapsed = (self.t_ns - self._t0_ns) * 1e-9
        d = temp_c - self.latest_c
        if self._n == 1:
            self._noise.first(0.5 * d * d)
        else:
            self._noise.add(0.5 * d * d, dt, elapsed)
        self._n += 1
        self.t_ns = t_ns
        self.latest_c = temp_c
        for e in self._means.values():
            e.add(temp_c, dt, elapsed)
        for tau, e in self._slow.items():
            # d/dt of a first-order lag is (T − T_lag)/τ: a smoothed derivative; smooth it again.
            slow = e.add(temp_c, dt, elapsed)
            self._dtdt[tau].add((temp_c - slow) / tau, dt, elapsed)
        return True

    def biases(self, model: CompensationModel) -> tuple[float, ...]:
        means, dtdt = self.means, self.dtdt
        return tuple(c.bias(means[c.mean_window_s], dtdt[c.dtdt_tau_s]) for c in model.channels)

    def reference(self) -> TemperatureReference:
        return TemperatureReference(
            self.means, {w: e.var for w, e in self._means.items()},
            self._significant_dtdt(self.noise_c), self.noise_c)

    def _significant_dtdt(self, noise_c: float) -> dict[float, float]:
        z = self.significance
        return {tau: _shrink(e.value, z * noise_c * math.sqrt(e.var) / tau)
                for tau, e in self._dtdt.items()}

    def relative_biases(
        self, model: CompensationModel, ref: TemperatureReference,
    ) -> tuple[float, ...]:
        """b(T̄, Ṫ) − b(T̄_ref, Ṫ_ref) with T̄ − T̄_ref and Ṫ shrunk toward zero by ``significance``
        standard errors of their estimates (soft threshold: a real change passes, less its
        noise margin)."""
        noise = max(self.noise_c, ref.noise_c)
        z = self.significance
        dtdt = self._significant_dtdt(noise)
        means: dict[float, float] = {}
        for w, e in self._means.items():
            sd = noise * math.sqrt(e.var + ref.mean_vars[w])
            means[w] = ref.means[w] + _shrink(e.value - ref.means[w], z * sd)
        cached = self._ref_biases
        if cached is None or cached[0] is not ref or cached[1] is not model:
            cached = self._ref_biases = (ref, model, [
                c.bias(ref.means[c.mean_window_s], ref.dtdt[c.dtdt_tau_s])
                for c in model.channels])
        out = []
        for c, b_ref in zip(model.channels, cached[2], strict=True):
            w, tau = c.mean_window_s, c.dtdt_tau_s
            m, d = means[w], dtdt[tau]
            # unchanged since the reference (the usual case at rest): exactly no correction
            out.append(0.0 if m == ref.means[w] and d == ref.dtdt[tau] else c.bias(m, d) - b_ref)
        return tuple(out)


def _shrink(x: float, margin: float) -> float:
    """Soft threshold: 0 inside ±margin, x ∓ margin outside."""
    if x > margin:
        return x - margin
    if x < -margin:
        return x + margin
    return 0.0


def fit_channel(
    t_ns: list[int], temp_c: list[float], offset_si: list[float], mean_window_s: float,
    dtdt_tau_s: float, dtdt_smooth_s: float = 5.0, skip_s: float = 0.0,
) -> tuple[float, float]:
    """Least-squares fit of a channel's zero offset on (T̄ − T̄₀, Ṫ − Ṫ₀).

    ``offset_si`` is the channel's output at rest (e.g. 1 s means of a gyro at rest) at the
    times of the temperature samples. Returns (static slope, SI per °C; dynamic coefficient,
    SI per °C/s), the values of a linear ``poly`` and ``dtdt`` times ``si_per_unit``.
    ``skip_s`` drops the start, where the filters are still settling.
    """
    import numpy as np

    tr = TemperatureTracker((mean_window_s,), (dtdt_tau_s,), dtdt_smooth_s)
    rows: list[tuple[float, float, float]] = []
    t_first = t_ns[0]
    for t, T, y in zip(t_ns, temp_c, offset_si, strict=True):
        if not tr.update(t, T):
            continue
        if (t - t_first) * 1e-9 >= skip_s:
            rows.append((tr.means[mean_window_s], tr.dtdt[dtdt_tau_s], y))
    a = np.array(rows)
    A = np.column_stack([a[:, 0] - a[0, 0], a[:, 1] - a[0, 1], np.ones(len(a))])
    coef, *_ = np.linalg.lstsq(A, a[:, 2], rcond=None)
    return float(coef[0]), float(coef[1])
