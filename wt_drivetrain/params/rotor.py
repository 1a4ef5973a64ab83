"""Rotor parameters: the paper's Table I (SI units except angles in degrees and speed in rpm).

Geometry convention (used by :mod:`wt_drivetrain.aero`): the blade spans r = hub_radius .. R = diameter/2
(the blade root sits at the hub radius, which the paper does not give); chord and twist are linear in r,

    c(r)    = c_r + (c_t - c_r) * xi,        xi = (r - r_hub) / (R - r_hub)
    beta(r) = twist * (1 - xi)               (10 deg at the root, 0 deg at the tip)

and the local section pitch is theta_pitch + beta(r), so the angle of attack is
alpha = phi - (theta_pitch + beta(r)) (paper eq. 8).
"""
from __future__ import annotations

from dataclasses import dataclass

from .core import param


@dataclass(frozen=True, kw_only=True)
class RotorParams:
    """Three-bladed rotor with linear chord and twist, NACA 4412 section."""

    n_blades: int = param("-", ge=1, le=10, doc="N, number of blades")
    diameter: float = param("m", gt=0, doc="D, rotor diameter")
    hub_radius: float = param("m", gt=0, doc="blade root radius r_hub (not in the paper; config default 1.5 m)")
    root_chord: float = param("m", gt=0, doc="c_r, chord at the blade root (r = hub_radius)")
    tip_chord: float = param("m", gt=0, doc="c_t, chord at the tip (r = R)")
    twist: float = param("deg", ge=-45, le=45, doc="beta, linear twist: beta(r) = twist*(1 - xi), 0 at the tip")
    air_density: float = param("kg/m^3", gt=0, le=2, default=1.225, doc="rho")
    airfoil: str = param(default="naca4412",
                         doc="built-in polar name (wt_drivetrain/data/<name>.csv) or path to a polar CSV "
                             "(columns alpha_deg, cl, cd; '#' comment lines)")

    def _validate(self, where: str) -> None:
        from .core import ConfigError

        if not self.hub_radius < self.diameter / 2:
            raise ConfigError(
                f"{where}.hub_radius = {self.hub_radius!r} m: must be < diameter/2 = {self.diameter / 2:g} m"
            )

    @property
    def radius(self) -> float:
        """Tip radius R [m]."""
        return self.diameter / 2.0
