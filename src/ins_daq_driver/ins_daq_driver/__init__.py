"""DAQ driver for the ETH low-cost INS sensor board: NI-DAQmx source and a simulated sensor board,
publishing sensor_msgs/Imu and sensor_msgs/Temperature.
"""
