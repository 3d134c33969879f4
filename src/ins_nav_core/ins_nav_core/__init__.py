"""Strapdown inertial navigation core (temperature compensation, Euler and quaternion
mechanisation, gravity-vector righting, initialisation) and its ROS 2 node.
"""
