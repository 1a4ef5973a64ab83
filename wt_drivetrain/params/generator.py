"""Induction-generator parameters: the paper's Table III (SI units: ohm, V, Hz) plus model/supply options.

Conventions (see ``docs/generator.md``):

* reactances are per-phase values at the *rated* frequency ``grid_frequency`` (f_net); the model's
  inductances are ``L = X / (2*pi*f_net)`` as in the paper (text under eq. 19);
* ``voltage`` is line-to-line RMS unless ``voltage_kind`` says otherwise; the space-vector amplitude
  of eqs. (17)-(23) is the phase peak value (amplitude-invariant transform): sqrt(2)*U/sqrt(3);
* ``supply = grid``: the stator is on the grid (f = f_net, voltage U);
  ``supply = converter``: the stator is fed by a frequency converter at ``converter_frequency`` with
  V/f scaling (voltage U * f / f_net, i.e. rated flux) -- the physically consistent ``generating`` preset;
* ``supply = converter_torque``: a field-oriented full-scale converter makes the electromagnetic torque follow
  a torque command through a first-order lag with limits (``converter`` section, ``docs/control.md``).
"""
from __future__ import annotations

from dataclasses import dataclass

from .control import ConverterParams
from .core import ConfigError, param


@dataclass(frozen=True, kw_only=True)
class GridEventParams:
    """Supply events vs time: one rectangular voltage dip and one frequency step (both optional)."""

    dip_start: float = param("s", ge=0, default=1.0, doc="time the voltage dip begins")
    dip_duration: float = param("s", ge=0, default=0.0, doc="dip length (0 = no dip)")
    dip_depth: float = param("-", ge=0, le=1, default=0.0,
                             doc="fraction of the voltage lost during the dip (0.8 -> 20 % residual)")
    frequency_step_time: float = param("s", ge=0, default=1.0, doc="time of the supply-frequency step")
    frequency_step: float = param("Hz", ge=-1000, le=1000, default=0.0,
                                  doc="supply-frequency change applied at frequency_step_time (0 = none)")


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
    model: str = param(choices=("full", "reduced"), default="full",
                       doc="'full' = eq. (20) stator+rotor flux ODEs; 'reduced' = eqs. (22)-(23), stator flux algebraic")
    supply: str = param(choices=("grid", "converter", "converter_torque"), default="grid",
                        doc="'grid': stator at f_net and U; 'converter': stator at converter_frequency, V/f-scaled voltage; "
                            "'converter_torque': torque-controlled converter, torque follows the command (section converter)")
    converter_frequency: float = param("Hz", gt=0, le=1000, default=50.0,
                                       doc="stator frequency when supply = converter (voltage U*f/f_net)")
    events: GridEventParams = param(doc="voltage dip / frequency step of the supply")
    converter: ConverterParams = param(doc="torque loop of supply = converter_torque (docs/control.md)")

    def _validate(self, where: str) -> None:
        prefix = f"{where}." if where else ""
        f0 = self.converter_frequency if self.supply == "converter" else self.grid_frequency
        f1 = f0 + self.events.frequency_step
        if not f1 > 0:
            raise ConfigError(
                f"{prefix}events.frequency_step = {self.events.frequency_step!r} Hz: the supply frequency after "
                f"the step would be {f1:g} Hz; allowed > {-f0:g} Hz (frequency must stay > 0)"
            )
