"""Induction-generator parameters: the paper's Table III (SI units: ohm, V, Hz)."""
from __future__ import annotations

from dataclasses import dataclass

from .core import param


@dataclass(frozen=True, kw_only=True)
class GeneratorParams:
    """Three-phase asynchronous (induction) machine, per-phase equivalent-circuit values."""

    stator_resistance: float = param("ohm", gt=0, doc="Rs")
    rotor_resistance: float = param("ohm", gt=0, doc="Rr (referred to the stator)")
    magnetizing_reactance: float = param("ohm", gt=0, doc="Xm at f_net")
    rotor_leakage_reactance: float = param("ohm", gt=0, doc="Xr at f_net")
    stator_leakage_reactance: float = param("ohm", gt=0, doc="Xs at f_net")
    voltage: float = param("V", gt=0, doc="U, stator voltage (RMS, see voltage_kind)")
    voltage_kind: str = param(choices=("line_rms", "phase_rms", "phase_peak"), default="line_rms",
                              doc="meaning of 'voltage'")
    grid_frequency: float = param("Hz", gt=0, le=1000, doc="f_net")
    pole_pairs: int = param("-", ge=1, le=64, doc="p, number of pole pairs")
