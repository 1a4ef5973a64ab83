"""wt_drivetrain: torsional oscillations of a wind-turbine drive train.

ROS-free core (``params``, ``drivetrain``, ``aero``, ``generator``, ``coupling``, ``analysis``,
``bags``) wrapped thinly by rclpy nodes (``wt_drivetrain.nodes``).
"""
__version__ = "0.1.0"
