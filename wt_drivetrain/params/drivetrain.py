"""Drive-train parameters: the paper's Table II (SI units: kg, kg·m², N·m/rad, N/m, m)."""
from __future__ import annotations

from dataclasses import dataclass

from .core import ConfigError, param


@dataclass(frozen=True, kw_only=True)
class DrivetrainParams:
    """10 bodies / 8 torsional DOF: hub, carrier, planets, sun, gear 1, gear 2, gear 3, generator."""

    model: str = param(choices=("paper", "kinematic"), default="kinematic",
                       doc="stiffness matrix variant: 'paper' (as published) or 'kinematic' (ring fixed)")
    n_planets: int = param(ge=1, le=12, default=3, doc="number of identical planets")
    inertia_hub: float = param("kg*m^2", gt=0, doc="J1, rotor (hub + blades)")
    inertia_carrier: float = param("kg*m^2", gt=0, doc="J2, planet carrier")
    planet_mass: float = param("kg", gt=0, doc="m3, mass of one planet")
    inertia_planet: float = param("kg*m^2", gt=0, doc="J3, one planet about its own axis")
    inertia_sun: float = param("kg*m^2", gt=0, doc="J4, sun")
    inertia_gear1: float = param("kg*m^2", gt=0, doc="J5, gear 1 (large wheel, 2nd stage)")
    inertia_gear2: float = param("kg*m^2", gt=0, doc="J6, gear 2 (intermediate shaft, both wheels)")
    inertia_gear3: float = param("kg*m^2", gt=0, doc="J7, gear 3 (pinion, 3rd stage)")
    inertia_generator: float = param("kg*m^2", gt=0, doc="J8, generator rotor")
    stiffness_lss: float = param("N*m/rad", gt=0, doc="C1, low-speed shaft")
    stiffness_internal: float = param("N*m/rad", gt=0, doc="C2, internal shaft sun - gear 1")
    stiffness_hss: float = param("N*m/rad", gt=0, doc="C3, high-speed shaft")
    mesh_stiffness_planetary: float = param("N/m", gt=0, doc="Cg1, one planet mesh (sun and ring)")
    mesh_stiffness_stage2: float = param("N/m", gt=0, doc="Cg2, gear 1 - gear 2 mesh")
    mesh_stiffness_stage3: float = param("N/m", gt=0, doc="Cg3, gear 2 - gear 3 mesh")
    radius_carrier: float = param("m", gt=0, doc="rC1, carrier radius (sun centre to planet centre)")
    radius_planet: float = param("m", gt=0, doc="r3, planet pitch radius")
    radius_sun: float = param("m", gt=0, doc="r4, sun pitch radius")
    radius_gear1: float = param("m", gt=0, doc="r5, gear 1 pitch radius")
    radius_gear2_stage2: float = param("m", gt=0, doc="r61, gear 2 wheel meshing gear 1")
    radius_gear2_stage3: float = param("m", gt=0, doc="r62, gear 2 wheel meshing gear 3")
    radius_gear3: float = param("m", gt=0, doc="r7, gear 3 pitch radius")
    pressure_angle: float = param("deg", ge=0, lt=45, default=20.0, doc="alpha, tooth pressure angle")
    modal_damping_ratio: float = param("-", ge=0, lt=1, default=0.0,
                                       doc="modal damping ratio applied to every elastic mode")
    rayleigh_alpha: float = param("1/s", ge=0, default=0.0, doc="Rayleigh mass-proportional damping")
    rayleigh_beta: float = param("s", ge=0, default=0.0, doc="Rayleigh stiffness-proportional damping")

    def _validate(self, where: str) -> None:
        """The planets must fit between sun and ring: rC1 = r4 + r3 (within 0.1 %)."""
        prefix = f"{where}." if where else ""
        expected = self.radius_sun + self.radius_planet
        if abs(self.radius_carrier - expected) > 1e-3 * expected:
            raise ConfigError(
                f"{prefix}radius_carrier = {self.radius_carrier!r} m: must equal radius_sun + radius_planet "
                f"= {expected:g} m (within 0.1 %), the planet centre lies on the sun-planet line of centres")

    @property
    def radius_ring(self) -> float:
        """Ring-gear pitch radius [m] = carrier radius + planet radius (rC1 + r3)."""
        return self.radius_carrier + self.radius_planet

    @property
    def gear_ratio(self) -> float:
        """Overall speed ratio generator/hub [-] with the ring fixed: (1 + r_ring/r4)(r5/r61)(r62/r7)."""
        return ((1.0 + self.radius_ring / self.radius_sun)
                * (self.radius_gear1 / self.radius_gear2_stage2)
                * (self.radius_gear2_stage3 / self.radius_gear3))
