"""The board's analog signal chain per channel, streaming (pure; no rclpy).

Paper §4.2.2 and §5.2.4, DESIGN.md §3. Each channel k runs, in this order::

    u_k(t)  sensor output in its unit (after the sensor's own errors, see sim_source)
    s_k = sensitivity_k · (u_k − zero_value_k)                 sensor voltage swing, V
    y_k = H_k(s_k)                                             2nd-order Butterworth low-pass
    v_k = zero_v_k + gain_k · y_k                              amplifier / level matching, V
    v_k ← clip(v_k, v_min, v_max), quantised to the 12-bit grid of the ADC

``H_k`` has its −3 dB point at the channel's cut-off ``f_c``; its DC group delay is
``√2 / (2π f_c)`` (4.5 ms at 50 Hz, 9.0 ms at 25 Hz). The chain runs at an internal rate
``f_int = k · f_s`` (``k`` ≥ 1 chosen so that ``f_int`` ≥ ``min_internal_rate_hz``) and the ADC
takes every k-th value, so the analog filter also acts as the anti-alias filter it is on the
board. The filter is the bilinear transform of the analog prototype with the cut-off pre-warped,
so its −3 dB point is exact at any internal rate. Filter state is kept across calls: feeding a
signal in blocks gives the same samples as feeding it at once.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from ins_daq_driver.board import Board

__all__ = ["ButterworthLowpass", "SignalChain", "oversampling_factor"]

Array = NDArray[np.float64]


def oversampling_factor(rate_hz: float, min_internal_rate_hz: float) -> int:
    """Smallest integer k ≥ 1 with k · rate_hz ≥ min_internal_rate_hz."""
    return max(1, math.ceil(min_internal_rate_hz / rate_hz - 1e-9))


class ButterworthLowpass:
    """Streaming 2nd-order Butterworth low-pass of one channel (state kept between calls).

    The state starts at steady state for the first input value (the board has been switched on
    for a while), so a constant input passes unchanged from the first sample.
    """

    def __init__(self, fc_hz: float, fs_hz: float) -> None:
        if not 0.0 < fc_hz < fs_hz / 2.0:
            raise ValueError(f"cut-off {fc_hz} Hz must lie below Nyquist ({fs_hz / 2} Hz)")
        self.fc_hz = fc_hz
        self.fs_hz = fs_hz
        self.sos: Array = signal.butter(2, fc_hz, btype="low", fs=fs_hz, output="sos")
        self._zi_unit: Array = signal.sosfilt_zi(self.sos)
        self._zi: Array | None = None

    def process(self, x: Array) -> Array:
        x = np.asarray(x, dtype=np.float64)
        if x.size == 0:
            return x.copy()
        if self._zi is None:
            self._zi = self._zi_unit * x[0]
        y, self._zi = signal.sosfilt(self.sos, x, zi=self._zi)
        out: Array = y
        return out

    def reset(self) -> None:
        self._zi = None


class SignalChain:
    """Filter → amplifier → clipping → quantisation for the seven channels of a board."""

    def __init__(self, board: Board, internal_rate_hz: float, quantise: bool = True) -> None:
        self.board = board
        self.internal_rate_hz = internal_rate_hz
        self.quantise = quantise
        self.filters: list[ButterworthLowpass | None] = [
            None if c.filter_fc_hz is None else ButterworthLowpass(c.filter_fc_hz, internal_rate_hz)
            for c in board.channels
        ]
        self._sens = np.array([c.sensitivity_v_per_unit for c in board.channels])
        self._gain = np.array([c.gain for c in board.channels])
        self._zero_value = np.array([c.zero_value for c in board.channels])
        self._zero_v = board.zero_v()

    def process(self, sensor_units: Array) -> Array:
        """Sensor outputs (N, 7) in sensor units at the internal rate → ADC volts (N, 7).

        Volts are on the ADC code grid when ``quantise`` is set (clipped to the range always).
        """
        u = np.asarray(sensor_units, dtype=np.float64)
        s = self._sens * (u - self._zero_value)
        y = np.empty_like(s)
        for k, f in enumerate(self.filters):
            y[:, k] = s[:, k] if f is None else f.process(s[:, k])
        v = self._zero_v + self._gain * y
        if self.quantise:
            return self.board.quantise_volts(v)
        return np.clip(v, self.board.v_min, self.board.v_max)
