# Temperature compensation model of the ETH 2000 sensor board (paper §6.5), read by
# ins_nav_core (strapdown_node parameter `compensation_file`, `ins replay`). Plain YAML, not a ROS
# parameter file.
#
# Per imu_link channel, the zero-offset (bias) model, in the channel's ADC ticks:
#     b = si_per_unit * ( P(x0 + x_per_c * T_mean) + dtdt * dT/dt )
#   poly          P, coefficients highest power first, ticks per (input unit)^k
#   x0, x_per_c   input of P: x = x0 + x_per_c * T, with T in °C (default x = T in °C)
#   si_per_unit   size of one tick in SI: m/s² (accelerometers) or rad/s (gyros), > 0
#   dtdt          dynamic term, ticks per (°C/s) of the board temperature's rate of change
#   mean_window_s T_mean = mean of the board temperature over this window, s (>= 0; the
#                 sensor's own temperature lags the board air: paper, ENV05 ~400 s)
# It is applied relative to the reference taken at initialisation, b(T) - b(T_ref), so constant
# terms cancel. imu_link y = -board x: the y channels carry the board x sensors with the sign
# flipped.
#
# Tick sizes (board calibration, config/board_eth2000.yaml; 1 LSB = 1.2207 mV):
#   ADXL210 5.549 mg = 0.054413 m/s²; ENC03 0.18219 °/s = 0.0031798 rad/s;
#   ENV05 0.046238 °/s = 0.00080701 rad/s.
# Static slopes from the paper's magnitudes: ADXL210 5 ticks over 60 °C (the paper's own fit,
# a_comp = a_mess - 0.1 (T - T_ref), rounds this to 0.1), ENC03 150 ticks over 60 °C, ENV05 30
# ticks over 60 °C. The paper states no sign for the gyros.
# Gyro static slopes and the dynamic (dT/dt) terms — the paper found none for the ENC03 — are
# fitted on the simulated board (seed 11, 100 Hz, at rest, climate-chamber profile 40 → 30 →
# 20 °C, 250 s holds, 2 °C/min ramps; least squares of the 1 s mean gyro output on
# (T_mean − T_mean,0, dT/dt − dT/dt_0), ins_nav_core.compensation.fit_channel); the fit is
# re-run and compared with these values by tests/nav/test_compensation.py. A pure ramp or a
# warm-up cannot separate the two terms (T and dT/dt are collinear for an exponential): the
# holds between the ramps do. ENC03: 2.35 ticks/°C (paper: ~150 ticks / 60 °C = 2.5) and
# ~3050 ticks per °C/s (at 1 °C/min, 51 ticks ≈ 9 °/s: "of similar size to the static part").
# dtdt_tau_s is the lag of the sensor behind the board air (ENV05: its large mass, ~200 s).
name: eth2000
# Lag of the sensor behind the board air for the dT/dt term, s (> 0; per channel override).
dtdt_tau_s: 30.0
# Smoothing time constant of the dT/dt estimate, s (> 0).
dtdt_smooth_s: 5.0
# 1-σ noise floor of the temperature channel, °C (>= 0): at least its quantisation step/√12
# (AD780 channel: 15.6 mV/°C, 1 LSB = 1.2207 mV = 0.078 °C, /√12 = 0.023 °C). The measured
# noise is used when larger.
temperature_noise_floor_c: 0.023
# A change of the mean temperature since the reference, and a dT/dt, is compensated only beyond
# this many standard errors of its estimate (soft threshold), so the channel's noise and steps
# cannot invent a drift (>= 0; 0 = compensate every change).
significance_sigma: 3.0
channels:
  accel_x: {poly: [0.0833, 0.0], si_per_unit: 0.054413, mean_window_s: 60.0}
  accel_y: {poly: [-0.0833, 0.0], si_per_unit: 0.054413, mean_window_s: 60.0}
  accel_z: {poly: [0.0833, 0.0], si_per_unit: 0.054413, mean_window_s: 60.0}
  rate_x: {poly: [2.35, 0.0], si_per_unit: 0.0031798, mean_window_s: 60.0, dtdt: 3045.0}
  rate_y: {poly: [-2.36, 0.0], si_per_unit: 0.0031798, mean_window_s: 60.0, dtdt: -3051.0}
  rate_z: {poly: [0.5, 0.0], si_per_unit: 0.00080701, mean_window_s: 400.0, dtdt: 308.0,
           dtdt_tau_s: 200.0}
