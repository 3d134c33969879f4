"""NMEA GPS bridge (pyserial + pynmea2) publishing sensor_msgs/NavSatFix, velocity and time
reference; includes a simulated u-blox receiver on a pseudo-terminal.
"""
