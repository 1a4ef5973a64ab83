"""ros2 launch wt_drivetrain wt_drivetrain.launch.py [config:=...] [mode:=lockstep|realtime] [record:=FILE.mcap]
    [split_size:=MiB] [split_duration:=S] [controller:=auto|true|false]

The same system as ``wt-drivetrain launch``: one process per node, the same parameter file(s) for all,
the run ends when the drivetrain exits (on completion, or when a peer died: timeout).  ``config`` may be a
comma-separated list of parameter files (later ones override earlier ones), e.g.
``config:=config/paper.yaml,config/controlled.yaml``.  controller_node (reference / ROSCO) is started when
``controller:=true``, or with ``auto`` (default) when the files set ``controller.kind`` to reference or rosco;
``controller.kind: external`` means your own controller node runs instead (docs/control.md).
"""
import os

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch_ros.actions import Node

EXES = ("clock_node", "aero_node", "generator_node", "drivetrain_node")


def _controller_kind(files):
    kind = "none"
    for f in files:
        with open(f) as fh:
            doc = yaml.safe_load(fh) or {}
        for entry in doc.values():
            params = (entry or {}).get("ros__parameters", {}) if isinstance(entry, dict) else {}
            kind = ((params.get("controller") or {}).get("kind", kind)
                    if isinstance(params.get("controller"), dict) else params.get("controller.kind", kind))
    return kind


def _nodes(context):
    files = [f.strip() for f in context.launch_configurations["config"].split(",") if f.strip()]
    record = context.launch_configurations["record"]
    ctrl = context.launch_configurations["controller"].lower()
    common = {"mode": context.launch_configurations["mode"], "namespace": context.launch_configurations["namespace"],
              "record": record != "", "use_sim_time": True}
    nodes = []
    if record:
        nodes.append(Node(package="wt_drivetrain", executable="recorder_node", name="recorder_node", output="screen",
                          parameters=[*files, common, {
                              "output": record,
                              "split_size": float(context.launch_configurations["split_size"]),
                              "split_duration": float(context.launch_configurations["split_duration"])}]))
    want = ctrl == "true" or (ctrl == "auto" and _controller_kind(files) in ("reference", "rosco"))
    exes = EXES[:1] + (("controller_node",) if want else ()) + EXES[1:]
    nodes += [Node(package="wt_drivetrain", executable=exe, name=exe, output="screen", parameters=[*files, common])
              for exe in exes]
    drivetrain = nodes[-1]      # the drivetrain ends the run (also when a peer dies: timeout)
    return nodes + [RegisterEventHandler(OnProcessExit(target_action=drivetrain,
                                                       on_exit=[EmitEvent(event=Shutdown())]))]


def generate_launch_description():
    share = get_package_share_directory("wt_drivetrain")
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=os.path.join(share, "config", "paper.yaml"),
                              description="parameter file(s), comma-separated"),
        DeclareLaunchArgument("mode", default_value="lockstep", description="lockstep | realtime"),
        DeclareLaunchArgument("record", default_value="", description="MCAP file to record to ('' = none)"),
        DeclareLaunchArgument("split_size", default_value="0",
                              description="with record: new file <stem>_N.mcap every that many MiB (0 = off)"),
        DeclareLaunchArgument("split_duration", default_value="0",
                              description="with record: new file <stem>_N.mcap every that many s of sim time (0 = off)"),
        DeclareLaunchArgument("namespace", default_value="/wt"),
        DeclareLaunchArgument("controller", default_value="auto", description="auto | true | false"),
        OpaqueFunction(function=_nodes),
    ])
