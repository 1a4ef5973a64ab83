"""aero_node: rotor aerodynamics (a thin wrapper over AeroComponent).

Subscribes ``drivetrain/speeds`` (hub speed and azimuth); publishes ``aero/wrench`` (torque.x =
aerodynamic torque on the hub [N*m], force.x = thrust [N]) and ``aero/wind`` (vector.x = hub-height
wind [m/s]), stamped with the state's time (values held over that step).  Pitch: the configured
``operating.pitch`` (no pitch controller in the loop yet).

    ros2 run wt_drivetrain aero_node --ros-args --params-file config/paper.yaml
"""
from __future__ import annotations

import math
import sys

from .. import schema
from ..coupling.contract import AeroInput
from ..bags import CdrTemplate
from ._base import Stop, main_for
from ._responder import ResponderNode


class AeroNode(ResponderNode):
    NAME = "aero_node"
    OUTPUTS = (("aero_wrench", schema.WRENCH_STAMPED, 1), ("wind", schema.VECTOR3_STAMPED, 0))

    def setup(self) -> None:
        self.component = self.sim.aero
        self.pitch = self.sim.pitch
        # pre-serialised messages patched in place (raw publish)
        self.c_wrench = CdrTemplate(schema.WRENCH_STAMPED, schema.wrench_stamped(0, 0.0, 0.0))
        self.v_torque, self.v_thrust = self.c_wrench.view("wrench.torque.x"), self.c_wrench.view("wrench.force.x")
        self.c_wind = CdrTemplate(schema.VECTOR3_STAMPED, schema.vector3_stamped(0, 0.0))
        self.v_wind = self.c_wind.view("vector.x")

    def answer(self, k, t_ns, velocity, position) -> None:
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
