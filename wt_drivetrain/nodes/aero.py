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
from ._base import Stop, main_for
from ._responder import ResponderNode


class AeroNode(ResponderNode):
    NAME = "aero_node"
    OUTPUTS = (("aero_wrench", schema.WRENCH_STAMPED, 1), ("wind", schema.VECTOR3_STAMPED, 0))

    def setup(self) -> None:
        from geometry_msgs.msg import Vector3Stamped, WrenchStamped

        self.component = self.sim.aero
        self.pitch = self.sim.pitch
        self.m_wrench = WrenchStamped()
        self.m_wind = Vector3Stamped()

    def answer(self, k, t_ns, velocity, position) -> None:
        out = self.component.step(self.t_of(k), self.dt, AeroInput(rotor_speed=velocity[0],
                                                                   rotor_azimuth=position[0], pitch=self.pitch))
        if not (math.isfinite(out.torque) and math.isfinite(out.thrust) and math.isfinite(out.wind_speed)):
            raise Stop(1, f"aero component returned a non-finite output at t={t_ns / 1e9:.6f} s "
                          f"(torque {out.torque!r}, thrust {out.thrust!r}); refusing to publish it")
        w = self.m_wrench
        self.set_stamp(w.header, t_ns)
        w.wrench.torque.x = out.torque
        w.wrench.force.x = out.thrust
        self.pubs["aero_wrench"].publish(w)
        v = self.m_wind
        self.set_stamp(v.header, t_ns)
        v.vector.x = out.wind_speed
        self.pubs["wind"].publish(v)


def main(argv=None) -> int:
    return main_for(AeroNode, argv)


if __name__ == "__main__":
    sys.exit(main())
