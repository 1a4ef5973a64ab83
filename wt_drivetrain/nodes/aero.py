"""aero_node: rotor aerodynamics (a thin wrapper over AeroComponent).

Subscribes ``drivetrain/speeds`` (hub speed and azimuth); publishes ``aero/wrench`` (torque.x =
aerodynamic torque on the hub [N*m], force.x = thrust [N]) and ``aero/wind`` (vector.x = hub-height
wind [m/s]), stamped with the state's time (values held over that step).  Pitch: the configured
``operating.pitch`` when no controller is configured (``controller.kind: none``).

With a controller (issue 8, docs/control.md): the node holds the pitch actuator's state
(``pitch_actuator_kernel``, as ``coupling.controlled.ControlledSimulation``), takes
``controller/pitch_command`` (JointState ``position[0]`` [rad], stamped at the control instants) and
publishes the measured pitch ``aero/pitch`` (JointState name ['pitch'], position [rad], velocity [rad/s])
every step.  Answering state k: first the actuator advances over step k-1 with the command of that step's
control interval (at a control instant with ``controller.required`` this waits for the command stamped
t_(k-1)), then the pitch at t_k (the angle held over step k) feeds the aero kernel.  The outputs at t_k
never depend on the command stamped t_k, so the controller can answer the measurements of t_k first.

    ros2 run wt_drivetrain aero_node --ros-args --params-file config/paper.yaml
"""
from __future__ import annotations

import math
import sys

from .. import schema
from ..contract import AeroInput
from ..bags import CdrTemplate
from ._base import Stop, main_for
from ._responder import ResponderNode


NAME_KIND = "aero"
#: message types the launcher's gate loads before the go (besides launcher.GATE_MESSAGES)
MESSAGES = ("geometry_msgs/msg/WrenchStamped", "geometry_msgs/msg/Vector3Stamped")


def build(config):
    """The aero node's ROS-free set-up (:func:`wt_drivetrain.setup_builder.aero_setup`: the values Simulation /
    ControlledSimulation give), only the aero and actuator kernels warmed up."""
    from ..setup_builder import aero_setup

    return aero_setup(config)


def prepare(argv) -> bool:
    """Gate hook (``python -m wt_drivetrain.launcher gate``): build the set-up before the go."""
    from ..setup_builder import prepare as _prepare

    return _prepare(NAME_KIND, argv, build)


class AeroNode(ResponderNode):
    NAME = "aero_node"
    OUTPUTS = (("aero_wrench", schema.WRENCH_STAMPED, 1), ("wind", schema.VECTOR3_STAMPED, 0))

    MEASUREMENTS = ("pitch", "wind")

    def outputs(self) -> tuple:
        return self.OUTPUTS + ((("pitch", schema.JOINT_STATE, 0),) if self.controlled else ())

    def build(self):
        from ..setup_builder import take

        return take(NAME_KIND, self.config, build)

    def setup(self) -> None:
        self.component = self.sim.aero
        self.pitch = self.sim.pitch
        if self.controlled:
            from sensor_msgs.msg import JointState

            from .. import bounds
            from ._base import step_qos
            from ._control import CommandInput, parse_pitch_command

            pa = self.config.pitch_actuator
            self.act_state = self.sim.act_state          # [angle deg, rate deg/s], advanced in place
            self.act_args = self.sim.act_args
            self.command = CommandInput(self, "pitch", self.topic("pitch_command"), "deg", parse_pitch_command,
                                        pa.min_angle, pa.max_angle, "pitch_actuator.min_angle/max_angle",
                                        self.sim.pitch0, self.sim.N, bounds.pitch_command_bound(self.config))
            self.command_sub = self.loop.add(self.topic("pitch_command"), JointState, self.command.on_message, step_qos(), raw=True)

    def on_run_id(self) -> None:
        # pre-serialised messages patched in place (raw publish); header.frame_id = the run id
        rid = self.run_id
        if self.controlled:
            self.c_pitch = CdrTemplate(schema.JOINT_STATE, schema.joint_state(0, ["pitch"], [0.0], [0.0], frame_id=rid))
            self.v_pitch, self.v_rate = self.c_pitch.view("position"), self.c_pitch.view("velocity")
        self.c_wrench = CdrTemplate(schema.WRENCH_STAMPED, schema.wrench_stamped(0, 0.0, 0.0, frame_id=rid))
        self.v_torque, self.v_thrust = self.c_wrench.view("wrench.torque.x"), self.c_wrench.view("wrench.force.x")
        self.c_wind = CdrTemplate(schema.VECTOR3_STAMPED, schema.vector3_stamped(0, 0.0, frame_id=rid))
        self.v_wind = self.c_wind.view("vector.x")

    def answer(self, k, t_ns, velocity, position) -> None:
        if self.controlled:
            from ..control.actuator import pitch_actuator_kernel

            if k > 0:           # the actuator over step k-1 (the in-process runner's order and arithmetic)
                cmd = self.command.value_for(k - 1)
                pitch_actuator_kernel(self.act_state, cmd, self.dt, *self.act_args)
            self.pitch = float(self.act_state[0])       # = the kernel's held angle over step k
            self.v_pitch[0] = schema.pitch_to_topic(self.act_state[0])      # SI on the topic: rad, rad/s
            self.v_rate[0] = schema.pitch_to_topic(self.act_state[1])
            self.c_pitch.stamp(t_ns)
            self.pubs["pitch"].publish(self.c_pitch.data())
        out = self.component.step(self.t_of(k), self.dt, AeroInput(rotor_speed=velocity[0],
                                                                   rotor_azimuth=position[0], pitch=self.pitch))
        if not (math.isfinite(out.torque) and math.isfinite(out.thrust) and math.isfinite(out.wind_speed)):
            raise Stop(1, f"aero component returned a non-finite output at t={t_ns / 1e9:.6f} s "
                          f"(torque {out.torque!r}, thrust {out.thrust!r}); refusing to publish it")
        self.v_torque[0] = out.torque
        self.v_thrust[0] = out.thrust
        self.c_wrench.stamp(t_ns)
        self.pubs["aero_wrench"].publish(self.c_wrench.data())
        self.v_wind[0] = out.wind_speed
        self.c_wind.stamp(t_ns)
        self.pubs["wind"].publish(self.c_wind.data())


def main(argv=None) -> int:
    return main_for(AeroNode, argv)


if __name__ == "__main__":
    sys.exit(main())
