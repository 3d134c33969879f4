# daq_node (package ins_daq_driver): reads the sensor board's seven analog channels and publishes
# imu/data_raw (sensor_msgs/Imu, imu_link, SI, uncompensated), imu/temperature
# (sensor_msgs/Temperature, °C), imu/board_calibration (std_msgs/String, latched: the text of the
# board file used for the conversion) and /diagnostics. Contract: ../shared/INTERFACE.md.
/**:
  ros__parameters:
    # --- contract parameters ---
    backend: sim                  # data source: "sim" (simulated sensor board) or "nidaqmx" (NI card)
    rate_hz: 300.0                # sample rate per channel, Hz, 1.0 … 2000.0 (paper: 150, 300, 500)
    frame_id: imu_link            # frame of imu/data_raw and imu/temperature (non-empty string)
    sim_scenario: static_level    # sim truth: static_level, static_tilted, gyrating, turntable, drive,
                                  # tumble (12 poses held 10 s), rate_table (whole turns, 3 axes)
    sim_seed: 0                   # seed of the simulated board (errors and noise), integer 0 … 2^31-1

    # --- board and conversion ---
    board_file: board_eth2000.yaml  # board file: a name in share/ins_daq_driver/config or a path
    linear_acceleration_stddev: 0.05  # 1-σ put on the imu/data_raw diagonal, m/s², 0.0 … 100.0
    angular_velocity_stddev: 0.005    # 1-σ put on the imu/data_raw diagonal, rad/s, 0.0 … 10.0
    temperature_stddev: 0.1       # 1-σ put in imu/temperature variance (squared), °C, 0.0 … 100.0

    # --- publishing ---
    # longest wait from a sample's stamp to its publication, s, 0.0005 … 0.1: sets the batch,
    # the largest that keeps it (300 Hz: 1 sample per tick; 2 kHz: 4); larger = less CPU, more
    # latency (0.02 = the former fixed 20 ms batches)
    latency_budget_s: 0.002
    # rate of imu/temperature, Hz, 0.1 … 2000.0 (≥ rate_hz: every sample): the temperature of
    # every (rate_hz / this)-th sample, same stamp; keep it above 1 / strapdown_node's
    # temperature_timeout_s
    temperature_rate_hz: 5.0
    diagnostics_period_s: 1.0     # period of /diagnostics messages, s, 0.1 … 60.0
    # hold the first sample until imu/data_raw has this many matched subscribers (0 = never), at
    # most 10 s, then publish the samples due since at the catch-up rate: samples published
    # before a subscriber has matched never reach it (volatile QoS). 0 … 100; ins bringup sets it
    # to its subscribers (strapdown_node and the recorder)
    wait_for_subscribers: 0

    # --- NI-DAQmx backend ---
    device: Dev1                  # NI device name as in NI MAX (e.g. Dev1); channels from the board file
    ni_buffer_s: 10.0             # input buffer length, s of samples, 10.0 … 600.0
    ni_read_period_s: 0.05        # reader thread block length, s, 0.005 … 1.0
    ni_timeout_s: 2.0             # read timeout beyond the block length, s, 0.1 … 60.0

    # --- simulated board ---
    sim_min_internal_rate_hz: 2000.0  # the analog chain runs at k·rate_hz ≥ this, Hz, 100.0 … 20000.0
    sim_temperature_profile: constant # board air temperature: constant, warmup or chamber
    sim_temperature_c: 25.0       # constant value / warm-up start / chamber first level, °C, -40 … 85
    sim_temperature_end_c: 40.0   # warm-up end / chamber last level, °C, -40 … 85
    sim_temperature_tau_s: 600.0  # warm-up time constant, s, 1.0 … 100000.0
    sim_chamber_hold_s: 1200.0    # chamber: time held at each level, s, 1.0 … 100000.0 (paper 20 min)
    sim_chamber_step_c: 10.0      # chamber: step between levels, °C, 0.1 … 100.0
    sim_chamber_ramp_c_per_min: 1.0   # chamber: ramp rate between levels, °C/min, 0.01 … 100.0
    # rate of sim/truth (nav_msgs/Odometry odom -> base_link, at IMU sample instants), Hz,
    # 0.0 … 2000.0; 0.0 = off; above rate_hz: every sample
    sim_truth_rate_hz: 50.0
    # ROS time (epoch seconds) of simulated t = 0: sample n is stamped and published at
    # sim_start_time_s + n / rate_hz, so the simulated GPS can share the timeline. 0.0 = when the
    # node starts; at most 5 s in the past (else a one-line error), any time in the future.
    sim_start_time_s: 0.0
