# strapdown_node: the paper's 'Espresso' strapdown navigation (ins_nav_core).
# The single copy of every default (INTERFACE.md names the contract parameters; the rest are the
# node's own). Every key: meaning, unit, range. Override with --ros-args -p NAME:=VALUE or with
# `ins replay --set NAME=VALUE`.
/**:
  ros__parameters:
    # --- contract parameters (INTERFACE.md) ---------------------------------------------------
    # Attitude mechanisation: "euler" (the paper's heading-pitch-bank angles, singular at
    # pitch ±90°) or "quaternion" (no singularity, the paper's recommendation in §7.2.5).
    mechanisation: euler
    # Gravity-vector righting on at start (the paper's 'feedback'); switch at run time with
    # the ins/set_righting service. bool.
    righting: true
    # Initialise by itself on the first init_duration_s of data (as if ins/initialize had been
    # called at start); after a refused window it tries again. bool.
    auto_initialize: true
    # Length of the at-rest initialisation window, s, range 0.5 .. 600.
    init_duration_s: 5.0
    # "assume_level" (the paper's: flat and at rest) or "level_from_gravity" (bank and pitch from
    # the averaged accelerometers; needs factory_accel_bias_m_s2 from a calibration).
    init_mode: assume_level
    # assume_level: a window whose gravity shows more tilt than this is not level (the
    # accelerometer offsets cannot explain it): bank and pitch are then taken from gravity as
    # level_from_gravity does, and ins/initialize's answer says so. 90 = always level (the
    # paper's rule; the presets). degrees, range 0 .. 90.
    level_tolerance_deg: 5.0
    # ENU yaw of the board's forward axis at initialisation, degrees, range -360 .. 360
    # (90 = forward is north, the paper's definition; 0 = east).
    initial_heading_deg: 90.0
    # Magnitude of gravity used by the mechanisation, m/s², range 9.7 .. 9.9.
    gravity: 9.80665

    # --- righting (paper §6.3; Mahony-style complementary loop) ------------------------------
    # Proportional gain pulling bank and pitch toward the gravity vector, 1/s, range 0 .. 10.
    c_reg_phi: 0.2
    # Integral gain regulating the rate drift back to zero, 1/s², range 0 .. 10
    # (critically damped for c_reg_omega = c_reg_phi²/4).
    c_reg_omega: 0.01
    # Gate: righting is off while | |f| - g | exceeds this, m/s², range 0 .. 10.
    righting_accel_gate_m_s2: 0.3
    # Gate: righting is off while the rotation rate |ω| exceeds this, rad/s, range 0 .. 10.
    righting_rate_gate_rad_s: 0.35
    # Gate stays closed this long after the board is quiet again, s, range 0 .. 60.
    righting_holdoff_s: 0.5
    # Limit of the rate-drift estimate per axis, rad/s, range 0 .. 1.
    righting_max_bias_rad_s: 0.1

    # --- initialisation window tests (paper §6.4, §7.2.4) ------------------------------------
    # Largest accelerometer standard deviation in the window before "the board moved", m/s²,
    # range 0 .. 10 (ADXL210 noise ≈ 0.04 m/s² rms).
    init_max_accel_stddev_m_s2: 0.3
    # Largest gyro standard deviation in the window before "the board moved", rad/s,
    # range 0 .. 1.
    init_max_rate_stddev_rad_s: 0.03
    # Largest mean rate accepted as a gyro zero offset (more is a steady turn), rad/s,
    # range 0 .. 1.
    init_max_rate_mean_rad_s: 0.35
    # Largest | |mean f| - g | in the window, m/s², range 0 .. 10.
    init_max_gravity_error_m_s2: 1.0
    # Accelerometer zero offsets from a factory calibration (imu_link x, y, z), m/s²; used only
    # by init_mode level_from_gravity.
    factory_accel_bias_m_s2: [0.0, 0.0, 0.0]
    # Error of those offsets, m/s² (bank and pitch taken from gravity are off by it / g; the
    # covariance starts there). Uncalibrated ADXL210: 0.02 g zero-offset spread = 0.2; after
    # `ins calibrate accel`, its residual. range 0 .. 10.
    factory_accel_bias_stddev_m_s2: 0.2

    # --- temperature compensation (paper §6.5) ------------------------------------------------
    # Apply the temperature compensation (relative to the temperature at initialisation). bool.
    compensation: true
    # Compensation model file; empty = the installed compensation_eth2000.yaml of ins_nav_core.
    compensation_file: ""
    # No imu/temperature for this long: compensation off (with a diagnostic), s, range 0.1 .. 60.
    temperature_timeout_s: 2.0
    # Hold an IMU sample at most this long (wall time, steady clock) for the temperature sample
    # of its stamp, so that each temperature applies by its stamp whatever the arrival order of
    # imu/data_raw and imu/temperature (live == ins replay). Only while temperatures arrive and
    # compensation is on; 0 = never hold. Adds at most this latency to ins/odom. s, 0 .. 1.
    temperature_sync_wait_s: 0.05

    # --- robustness ---------------------------------------------------------------------------
    # A gap between IMU stamps above this resets the navigation and re-initialises, s,
    # range 0.01 .. 60.
    gap_threshold_s: 0.5
    # Plausibility of the inputs: a sample with an accelerometer reading above this (any axis)
    # is refused and counted, never integrated, m/s², range 1 .. 10000 (ADXL210: ±10 g = 98).
    plausible_accel_m_s2: 100.0
    # The same for the gyros, rad/s, range 0.1 .. 1000 (ENC03: ±300 °/s = 5.2 rad/s).
    plausible_rate_rad_s: 10.0
    # Temperatures below this are refused and counted, °C, range -273 .. 1000.
    plausible_temperature_min_c: -40.0
    # Temperatures above this are refused and counted, °C, range -273 .. 1000.
    plausible_temperature_max_c: 85.0
    # A temperature that moved faster than this from the last accepted one (plus 0.5 °C for
    # the channel's steps) is refused: a glitch is refused while it lasts, °C/s, 0 .. 1000.
    plausible_temperature_rate_c_s: 1.0
    # Euler mode: above this |pitch| the node reports the singularity and steps on a
    # quaternion, degrees, range 45 .. 89.9.
    singular_pitch_deg: 85.0

    # --- error model (covariances of ins/odom and imu/data) -----------------------------------
    # Accelerometer white noise density, m/s²/√Hz, range 0 .. 1 (ADXL210: 500 µg/√Hz).
    accel_noise_density: 0.005
    # Gyro white noise density, rad/s/√Hz, range 0 .. 1.
    gyro_noise_density: 0.0017
    # Accelerometer zero-offset uncertainty after initialisation, m/s², range 0 .. 10
    # (½ ADC step = 0.027 m/s²).
    accel_bias_stddev_m_s2: 0.03
    # Gyro zero-offset uncertainty after initialisation, rad/s, range 0 .. 1
    # (½ ADC step of the ENC03 = 0.0016 rad/s).
    gyro_bias_stddev_rad_s: 0.0016
    # Accelerometer zero-offset random walk, m/s²/√s, range 0 .. 1. The ADXL210's bias
    # instability as a first-order Gauss-Markov process (board file: σ 0.0005 g, τ 100 s)
    # is driven by σ·√(2/τ) = 0.0049·0.141 = 7e-4; less lets the zero-velocity updates explain
    # the offsets' real wander by a tilt (1.2° in 50 s at rest on a tilted board, 1e-4).
    accel_bias_walk: 0.0007
    # Gyro zero-offset random walk, rad/s/√s, range 0 .. 1.
    gyro_bias_walk: 0.0001
    # Gyro relative scale-factor uncertainty (1σ, a state of the filter: with GPS it is
    # estimated), fraction, range 0 .. 0.5 (ENC03 data sheet ±5 %, ENV05 ±2 %: the larger).
    gyro_scale_stddev: 0.05
    # Initial bank/pitch uncertainty (assume_level: how flat the board is), degrees, 0 .. 90.
    init_tilt_stddev_deg: 1.0
    # Initial heading uncertainty, degrees, range 0 .. 180.
    init_heading_stddev_deg: 5.0
    # Covariance propagation interval, s, range 0.001 .. 1.
    covariance_interval_s: 0.05

    # --- GPS-aided navigation (error-state Kalman filter, ins_nav_core/aiding.py) -------------
    # Contract parameter: fuse gps/fix and gps/vel whenever they arrive. bool.
    gps_aiding: true
    # Zero-velocity and zero-angular-rate updates whenever the rest detector fires (with or
    # without GPS). bool.
    zupt: true
    # What holds the righting loop off: "innovation" (| |f| - g | as the paper's, no rate gate,
    # and the measured vertical within righting_innovation_gate_deg of the estimated one, or
    # the rest detector says rest: works while the board turns about a fixed point, refuses a
    # vehicle's acceleration), "rest" (only while the rest detector says the board is still)
    # or "accel" (the paper's gate on | |f| - g | and |ω| alone; presets/paper_*.yaml).
    righting_gate: innovation
    # righting_gate innovation: largest angle between the measured and the estimated vertical,
    # degrees, range 0.1 .. 30 (widens to 3 σ of the tilt, at most 3×; 2 m/s² of horizontal
    # acceleration is 11.5°).
    righting_innovation_gate_deg: 2.0
    # Rest-detector step and state-snapshot interval (delayed GPS updates roll back to a
    # snapshot and re-navigate), s, range 0.01 .. 1.
    aiding_step_s: 0.1
    # Rest-detector window, s, range 0.05 .. 10.
    rest_window_s: 0.5
    # Rest: largest standard deviation of the raw accelerometers (root of the summed variances
    # of x, y, z) over the window, m/s², range 0 .. 10 (ADXL210 noise ≈ 0.04 m/s² rms per axis).
    rest_accel_stddev_m_s2: 0.1
    # Rest: largest standard deviation of the raw gyros (root sum over x, y, z), rad/s,
    # range 0 .. 1.
    rest_rate_stddev_rad_s: 0.01
    # Rest: largest estimated speed, m/s, range 0 .. 10 (a car at constant speed on a smooth
    # road is as quiet as a board on a table).
    rest_max_speed_m_s: 0.5
    # Rest: largest mean corrected rotation rate over the window, rad/s, range 0 .. 1 (a
    # turntable at a constant 30 °/s is as quiet as a board at rest, but turning).
    rest_max_rate_rad_s: 0.05
    # Rest: largest horizontal component of the mean corrected specific force over the window
    # (at rest it is gravity along the estimated vertical), m/s², widened by 3 g·σ of the tilt,
    # range 0 .. 10 (a car braking smoothly to a stop is as quiet as a board at rest, but
    # decelerating: a zero-velocity update there is wrong by its speed).
    rest_max_horizontal_accel_m_s2: 0.3
    # Zero-velocity update standard deviation, m/s, range 1e-4 .. 10.
    zupt_sigma_m_s: 0.02
    # Zero-rate update standard deviation, rad/s, range 1e-5 .. 1 (½ ADC step ≈ 0.0016).
    zaru_sigma_rad_s: 0.002
    # Innovation gate: a GPS update whose normalised innovation squared exceeds this is
    # rejected and counted (16.3 = chi-square, 3 degrees of freedom, 99.9 %), range 0.1 .. 1e6.
    gps_gate_chi2: 16.3
    # After this many rejections in a row (position fixes and velocities counted apart) the
    # position or the velocity is reset to the GPS, range 1 .. 1000.
    gps_max_rejections: 5
    # Position standard deviation of a fix whose covariance type is UNKNOWN, m,
    # range 0.01 .. 1000.
    gps_unknown_sigma_m: 5.0
    # Oldest measurement applied (length of the state history), s, range 0.1 .. 10.
    gps_max_age_s: 2.0
    # A measurement stamped further than this ahead of the newest IMU sample is refused, s,
    # range 0 .. 10.
    gps_max_future_s: 1.0
    # GPS antenna position in imu_link (x forward, y left, z up), m.
    gps_lever_arm_m: [0.0, 0.0, 0.0]
    # Coarse heading from the GPS course at the first motion (forward axis along the track):
    # a wrong initial_heading_deg is fixed once the vehicle moves. bool.
    heading_from_course: true
    # GPS ground speed above which the course gives the heading, m/s, range 0.5 .. 100.
    heading_min_speed_m_s: 3.0
    # Non-holonomic constraint for a ground vehicle (no lateral and no vertical velocity of
    # imu_link while moving; needs the board's forward axis along the vehicle's): bounds the
    # error growth without GPS. bool.
    nhc: true
    # Its standard deviation (sideslip, bumps, and the errors the filter does not model), m/s,
    # range 1e-3 .. 10 (0.3: best fused RMS and 2σ share on the simulated drive, bench_aiding).
    nhc_sigma_m_s: 0.3
    # Applied above this estimated speed, m/s, range 0 .. 100.
    nhc_min_speed_m_s: 1.0
    # Take the geodetic position of the odom origin from datum (else: the mean of the fixes in
    # the initialisation window, or the first fix moved by the solution's position). bool.
    use_datum: false
    # Geodetic position of the odom origin when use_datum: latitude deg, longitude deg,
    # ellipsoidal altitude m (as robot_localization's navsat_transform datum).
    datum: [0.0, 0.0, 0.0]
    # Rate of ins/fix (fused NavSatFix of base_link), Hz, range 0.1 .. 1000.
    fix_rate_hz: 10.0

    # --- ROS interface ------------------------------------------------------------------------
    # Subscribe imu/data_raw and imu/temperature best-effort (for drivers that publish
    # best-effort) instead of reliable. bool.
    best_effort: false
    # Queue depth of the subscriptions and of the output publishers, messages, range
    # 10 .. 100000: 5 s of data at 2 kHz (as ins record's), so a node stalled that long on a
    # loaded machine loses nothing; a longer stall drops the oldest samples, counted as
    # imu_input_lost on /diagnostics (with 2000, a 1.5 s stall lost 0.5 s of samples).
    queue_depth: 10000
    # Publish the outputs for every n-th IMU sample (1 = every sample), range 1 .. 1000.
    publish_every: 1
    # Highest rate of each output, Hz (0 = at every published solution). Of the solutions
    # published, a topic takes the first one in each period of the stamp grid, so the live node
    # and ins replay send the same messages. /tf follows ins/odom. ins/attitude is the display
    # topic (the cockpit draws at 20-30 Hz). ins/odom and /tf at 100 Hz: what robot stacks
    # consume (a /tf listener handles every transform), a third of the messages at 300 Hz, a
    # twentieth at 2 kHz (bench/README.md, graph.cpu_2khz); imu/data keeps every sample (the
    # REP-145 stream at the sensor's rate, a filter's prediction input). At a sample rate that
    # is not a multiple of a topic's rate the intervals alternate (150 Hz: 6.7 / 13.3 ms at
    # 100 Hz). range 0 .. 100000.
    odom_rate_hz: 100.0           # ins/odom and /tf, Hz (0 = every solution)
    imu_data_rate_hz: 0.0         # imu/data, Hz (0 = every solution)
    attitude_rate_hz: 50.0        # ins/attitude, Hz (0 = every solution)
    # Period of the /diagnostics status, s, range 0.1 .. 60.
    diagnostics_period_s: 1.0
    # ins/initialize answers "data stopped" when no IMU sample came for this long, s,
    # range 0.1 .. 60.
    data_timeout_s: 1.0
    # Broadcast odom_frame -> base_frame on /tf (tf2_msgs/TFMessage, reliable, volatile, depth
    # 100, one transform per ins/odom message, at its stamp). bool.
    publish_tf: true
    # Frame of ins/odom's pose and of ins/attitude: local ENU, origin at initialisation.
    # string, no leading '/' (prefix it for several robots: robot1/odom).
    odom_frame: odom
    # The vehicle's frame: ins/odom's child_frame_id and ins/fix's frame. string.
    base_frame: base_link
    # The board's frame: child of base_frame on /tf_static, and imu/data's frame when the input
    # carries none. string.
    imu_frame: imu_link
    # Mounting of the board on the vehicle, base_frame -> imu_frame (published on /tf_static):
    # [x, y, z] m (the board's origin in base_frame) and [roll, pitch, yaw] rad (fixed axes x, y,
    # z, REP-103). ins/odom, /tf and ins/fix are the vehicle's pose (the board's solution moved
    # through it); imu/data and ins/attitude stay the board's. 6 numbers; all 0 = coincident.
    mounting: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
