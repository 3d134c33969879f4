# gps_node (package ins_gps_bridge): NMEA 0183 from a serial port to gps/fix (NavSatFix),
# gps/vel (TwistWithCovarianceStamped, ENU) and gps/time_reference (TimeReference).
# ROS 2 parameter-file layout; the wildcard key applies to the node under any name/namespace.
# Every value here is the single copy of the default; override with
#   gps_node --ros-args -p port:=/dev/ttyACM0 -p baud:=38400
/**:
  ros__parameters:
    # Serial port path (string). A stable path such as /dev/serial/by-id/... survives
    # re-plugging a USB adapter. The node keeps running while the port is missing and
    # reconnects when it returns.
    port: "/dev/ttyUSB0"
    # Line speed in baud (integer, 8N1). One of 4800, 9600, 19200, 38400, 57600, 115200,
    # 230400, 460800, 921600. u-blox 6/M8 default 9600, F9 38400, old SiRF 4800.
    baud: 9600
    # frame_id of every GPS message (string): the antenna's frame.
    frame_id: "gps"
    # User equivalent range error, m, (0, 100]. Position standard deviation = DOP x UERE
    # when the receiver sends no GST (covariance type APPROXIMATED).
    uere_m: 4.0
    # VDOP used as this factor x HDOP when there is no GSA sentence (dimensionless, [1, 10]).
    vdop_fallback_factor: 2.0
    # Standard deviation of each horizontal velocity component on gps/vel, m/s, (0, 10].
    velocity_stddev_m_s: 0.1
    # Below this speed an empty course over ground means standing still (velocity 0);
    # above it the velocity is not published, m/s, [0, 5].
    course_min_speed_m_s: 0.2
    # An epoch (the sentences with one time stamp) ends when the line has been quiet this
    # long, s, [0, 2]. 0 = automatic: twice the time of one 82-character line at the baud
    # rate, at least 0.05 s. Epochs also end when a new time or a repeated sentence arrives.
    epoch_gap_s: 0.0
    # Longest accepted sentence, characters, [82, 1024]; longer lines are dropped and counted
    # (NMEA 0183 allows 82 including CR/LF; some receivers send longer proprietary lines).
    max_line_length: 120
    # First reconnect delay after the port failed or vanished, s, [0.05, 60]; the delay
    # doubles on every failed attempt up to reconnect_max_s and resets after a good open.
    reconnect_min_s: 0.5
    # Longest reconnect delay, s, [0.05, 60], not below reconnect_min_s.
    reconnect_max_s: 8.0
    # No bytes for this long while connected is reported (WARN on /diagnostics), s, [0.5, 600].
    data_timeout_s: 3.0
    # Period of the timer that drains the reader thread's queue and publishes, s, [0.005, 0.5].
    poll_period_s: 0.02
    # Period of the /diagnostics status, s, [0.1, 60].
    diagnostics_period_s: 1.0
    # At most one log warning per kind of bad input (checksum, truncated, ...) per period, s,
    # [0, 3600]. Everything is counted on /diagnostics regardless.
    warn_throttle_s: 10.0
    # TimeReference.source (string).
    time_ref_source: "gps"
