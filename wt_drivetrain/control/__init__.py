"""Turbine control (issue 8): pitch actuator, reference controller, ROSCO wrapper, tuning (ROS-free).

See docs/control.md for the controller contract (topics, units, lockstep) and the tuning.
"""
