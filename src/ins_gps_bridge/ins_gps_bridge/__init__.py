"""GPS bridge: NMEA 0183 and u-blox UBX from a serial port to sensor_msgs/NavSatFix, velocity
and time reference; includes a simulated receiver on a pseudo-terminal.

Modules: ``framing`` (bytes -> sentences and UBX frames), ``nmea_fields`` (sentence fields),
``epochs`` (where a receiver's epochs end), ``nmea`` (sentences -> epochs, the decoder),
``interpret`` (an epoch -> :class:`GpsFix`),
``ubx`` (NAV-PVT/NAV-COV), ``geoid`` (EGM2008 separation), ``fix`` (the output types),
``serial_source``, ``sim_receiver``, ``gps_node`` (the only module that imports rclpy).
Vocabulary: ``*_t_ns`` nanoseconds, ``*_enu_*`` east-north-up, ``*_m``, ``*_m_s``, ``*_m2``
SI units; ``tod`` UTC time of day in seconds.
"""
