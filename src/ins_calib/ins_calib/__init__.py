"""Calibration and sensor characterisation of the INS sensor board from recorded bags.

Pure (no rclpy). Vocabulary: ``imu_link`` axes (x forward, y left, z up); specific force
``f`` in m/s², angular rate ``ω`` in rad/s, temperature in °C, times ``t_s`` in seconds from
the first IMU sample (``t_ns`` are header stamps). Modules: :mod:`.recording` (bags → arrays),
:mod:`.rest` (rest periods), :mod:`.accel` (tumble fit), :mod:`.gyro` (biases, rate table,
whole turns), :mod:`.thermal` (temperature compensation fit and file), :mod:`.allan` (Allan
deviation), :mod:`.simbag` (simulated recordings written offline); the ``ins`` subcommands are
:mod:`.calibrate`, :mod:`.allan_cli` and :mod:`.simulate`.
"""
