"""ROS 2 nodes (rclpy): thin wrappers over the step contract's components; no physics here.

One module per node (``python -m wt_drivetrain.nodes.<name>`` or ``ros2 run wt_drivetrain <name>_node``):
:mod:`.aero`, :mod:`.drivetrain`, :mod:`.generator`, :mod:`.clock`, :mod:`.recorder`, :mod:`.player`;
shared start-up / parameters / diagnostics / lockstep machinery in :mod:`._base`.  See docs/ros.md.
"""
