"""Rotor parameters: the paper's Table I (SI units except angles in degrees and speed in rpm)."""
from __future__ import annotations

from dataclasses import dataclass

from .core import param


@dataclass(frozen=True, kw_only=True)
class RotorParams:
    """Three-bladed rotor with linear chord and twist, NACA 4412 section."""

    n_blades: int = param("-", ge=1, le=10, doc="N, number of blades")
    diameter: float = param("m", gt=0, doc="D, rotor diameter")
    hub_radius: float = param("m", gt=0, doc="blade root radius (not in the paper)")
    root_chord: float = param("m", gt=0, doc="c_r, chord at the blade root")
    tip_chord: float = param("m", gt=0, doc="c_t, chord at the tip")
    twist: float = param("deg", ge=-45, le=45, doc="beta, linear twist root-to-tip")
    air_density: float = param("kg/m^3", gt=0, le=2, default=1.225, doc="rho")
    airfoil: str = param(default="naca4412", doc="built-in polar name or path to a polar CSV")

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
