"""BEM solver options and wind-input parameters (owned by the aerodynamics module)."""
from __future__ import annotations

from dataclasses import dataclass

from .core import param


@dataclass(frozen=True, kw_only=True)
class AeroParams:
    """Blade-element-momentum options (paper §III)."""

    n_elements: int = param("-", ge=2, le=500, default=30, doc="blade elements per blade")


@dataclass(frozen=True, kw_only=True)
class WindParams:
    """Hub-height wind input."""

    kind: str = param(choices=("steady",), default="steady", doc="wind model")
