"""Pure truth trajectories (static, tilted, gyrating hand motion, turntable, car drive) shared by
the simulated sensor board and the simulated GPS receiver.
"""
