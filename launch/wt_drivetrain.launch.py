"""ros2 launch wt_drivetrain wt_drivetrain.launch.py [config:=...] [mode:=lockstep|realtime] [record:=FILE.mcap]

The same system as ``wt-drivetrain launch``: one process per node, the same parameter file for all,
the run ends when any node exits (as the launcher does on completion or a node's death).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory("wt_drivetrain")
    config = LaunchConfiguration("config")
    mode = LaunchConfiguration("mode")
    record = LaunchConfiguration("record")
    namespace = LaunchConfiguration("namespace")
    recording = PythonExpression(["'", record, "' != ''"])
    common = {"mode": mode, "namespace": namespace, "record": recording, "use_sim_time": True}
    nodes = [Node(package="wt_drivetrain", executable=exe, name=exe, output="screen",
                  parameters=[config, common])
             for exe in ("clock_node", "aero_node", "generator_node", "drivetrain_node")]
    nodes.append(Node(package="wt_drivetrain", executable="recorder_node", name="recorder_node", output="screen",
                      parameters=[config, common, {"output": record}], condition=IfCondition(recording)))
    stop_on_exit = [RegisterEventHandler(OnProcessExit(target_action=n, on_exit=[EmitEvent(event=Shutdown())]))
                    for n in nodes[3:4]]   # the drivetrain ends the run (also when a peer dies: timeout)
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=os.path.join(share, "config", "paper.yaml")),
        DeclareLaunchArgument("mode", default_value="lockstep", description="lockstep | realtime"),
        DeclareLaunchArgument("record", default_value="", description="MCAP file to record to ('' = none)"),
        DeclareLaunchArgument("namespace", default_value="/wt"),
        *nodes, *stop_on_exit,
    ])
