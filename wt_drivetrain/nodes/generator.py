"""generator_node: induction generator (a thin wrapper over GeneratorComponent).

Subscribes ``drivetrain/speeds`` (generator speed); publishes ``generator/wrench`` (torque.x =
electromagnetic torque on the rotor [N*m], + along rotation) and ``generator/electrical``
(JointState named values in position: slip, stator_current [A], active_power [W],
reactive_power [var]), stamped with the state's time (values held over that step).

With a controller (``controller.kind != none``, ``generator.supply: converter_torque``): takes
``controller/torque_command`` (WrenchStamped ``torque.x`` braking [N*m] >= 0, stamped at the control
instants), checked per docs/control.md, and passes it to ``generator_step_kernel`` (converter torque mode);
answering state k the state first advances over step k-1 with the command of that step's control interval
(waiting for it at a control instant when ``controller.required``).  slip is NaN in this mode (undefined).

    ros2 run wt_drivetrain generator_node --ros-args --params-file config/paper.yaml
"""
from __future__ import annotations

import math
import sys

from .. import schema
from ..contract import GeneratorInput
from ..bags import CdrTemplate
from ._base import Stop, main_for
from ._responder import ResponderNode


NAME_KIND = "generator"
#: message types the launcher's gate loads before the go (besides launcher.GATE_MESSAGES)
MESSAGES = ("geometry_msgs/msg/WrenchStamped",)


def build(config):
    """The generator node's ROS-free set-up: :func:`wt_drivetrain.setup_builder.generator_setup`, or with a
    controller in the loop the closed loop's (:func:`._control.build_setup`), generator kernels only."""
    from ._control import build_setup, controlled

    if controlled(config):
        return build_setup(config, kernels=("generator",))
    from ..setup_builder import generator_setup

    return generator_setup(config)


def prepare(argv) -> bool:
    """Gate hook (``python -m wt_drivetrain.launcher gate``): build the set-up before the go."""
    from ..setup_builder import prepare as _prepare

    return _prepare(NAME_KIND, argv, build)


class GeneratorNode(ResponderNode):
    NAME = "generator_node"
    OUTPUTS = (("generator_wrench", schema.WRENCH_STAMPED, 1), ("electrical", schema.JOINT_STATE, 0))

    MEASUREMENTS = ("generator_wrench", "electrical")

    def build(self):
        from ..setup_builder import take

        return take(NAME_KIND, self.config, build)

    def setup(self) -> None:
        self.component = self.sim.generator
        self.torque_mode = self.component.torque_mode
        self.command = None
        if self.controlled:
            from geometry_msgs.msg import WrenchStamped

            from .. import bounds
            from ._base import step_qos
            from ._control import CommandInput, parse_torque_command

            self.command = CommandInput(self, "torque", self.topic("torque_command"), "N*m", parse_torque_command,
                                        0.0, self.config.generator.converter.max_torque,
                                        "braking, generator.converter.max_torque", self.sim.initial_brake,
                                        self.sim.N, bounds.torque_command_bound(self.config))
            self.command_sub = self.loop.add(self.topic("torque_command"), WrenchStamped, self.command.on_message, step_qos(), raw=True)
            self.prev_speed = math.nan

    def on_run_id(self) -> None:
        # pre-serialised messages patched in place (raw publish); header.frame_id = the run id
        rid = self.run_id
        self.c_wrench = CdrTemplate(schema.WRENCH_STAMPED, schema.wrench_stamped(0, 0.0, 0.0, frame_id=rid))
        self.v_torque = self.c_wrench.view("wrench.torque.x")
        names = schema.ELECTRICAL_NAMES
        self.c_elec = CdrTemplate(schema.JOINT_STATE, schema.joint_state(0, names, [0.0] * len(names), frame_id=rid))
        self.elec = self.c_elec.view("position")

    def answer(self, k, t_ns, velocity, position) -> None:
        if self.command is not None:
            # controller in the loop: the state advances over step k-1 with the torque command of that step's
            # control interval (waiting for it at a control instant when required), then the outputs at t_k
            # (from the state at t_k only: the command stamped t_k is not needed for them)
            from ..generator.models import generator_step_kernel

            c = self.component
            if k > 0:
                cmd = self.command.value_for(k - 1)
                generator_step_kernel(c.state, self.t_of(k - 1), self.dt, self.prev_speed, cmd, *c.kernel_args())
            speed = c._finite(velocity[1])
            out = c.outputs(self.t_of(k), speed)
            self.prev_speed = speed
        else:
            out = self.component.step(self.t_of(k), self.dt, GeneratorInput(speed=velocity[1]))
        vals = (out.slip, out.stator_current, out.active_power, out.reactive_power)
        # converter torque mode: slip is not defined (NaN by design, docs/control.md); everything else finite
        check = vals[1:] if self.torque_mode else vals
        if not (math.isfinite(out.torque) and all(math.isfinite(v) for v in check)):
            raise Stop(1, f"generator component returned a non-finite output at t={t_ns / 1e9:.6f} s "
                          f"(torque {out.torque!r}); refusing to publish it")
        self.v_torque[0] = out.torque
        self.c_wrench.stamp(t_ns)
        self.pubs["generator_wrench"].publish(self.c_wrench.data())
        self.elec[:] = vals
        self.c_elec.stamp(t_ns)
        self.pubs["electrical"].publish(self.c_elec.data())


def main(argv=None) -> int:
    return main_for(GeneratorNode, argv)


if __name__ == "__main__":
    sys.exit(main())
