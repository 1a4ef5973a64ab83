"""generator_node: induction generator (a thin wrapper over GeneratorComponent).

Subscribes ``drivetrain/speeds`` (generator speed); publishes ``generator/wrench`` (torque.x =
electromagnetic torque on the rotor [N*m], + along rotation) and ``generator/electrical``
(JointState named values in position: slip, stator_current [A], active_power [W],
reactive_power [var]), stamped with the state's time (values held over that step).

    ros2 run wt_drivetrain generator_node --ros-args --params-file config/paper.yaml
"""
from __future__ import annotations

import math
import sys

from .. import schema
from ..coupling.contract import GeneratorInput
from ..bags import CdrTemplate
from ._base import Stop, main_for
from ._responder import ResponderNode


class GeneratorNode(ResponderNode):
    NAME = "generator_node"
    OUTPUTS = (("generator_wrench", schema.WRENCH_STAMPED, 1), ("electrical", schema.JOINT_STATE, 0))

    def setup(self) -> None:
        self.component = self.sim.generator
        # pre-serialised messages patched in place (raw publish)
        self.c_wrench = CdrTemplate(schema.WRENCH_STAMPED, schema.wrench_stamped(0, 0.0, 0.0))
        self.v_torque = self.c_wrench.view("wrench.torque.x")
        names = schema.ELECTRICAL_NAMES
        self.c_elec = CdrTemplate(schema.JOINT_STATE, schema.joint_state(0, names, [0.0] * len(names)))
        self.elec = self.c_elec.view("position")

    def answer(self, k, t_ns, velocity, position) -> None:
        out = self.component.step(self.t_of(k), self.dt, GeneratorInput(speed=velocity[1]))
        vals = (out.slip, out.stator_current, out.active_power, out.reactive_power)
        if not (math.isfinite(out.torque) and all(math.isfinite(v) for v in vals)):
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
