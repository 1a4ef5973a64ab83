"""Machine constants of the d-q model: parameters (Table III) -> inductances and voltage amplitude.

Conventions
-----------
* Space vectors use the **amplitude-invariant** Clarke/Park transform
  ``x = (2/3) (x_a + a x_b + a^2 x_c)``, ``a = exp(j 2 pi / 3)``: the magnitude of a balanced set's
  space vector is the *phase peak* value.  Hence the stator voltage amplitude of eqs. (17)-(23) is
  ``sqrt(2) * U / sqrt(3)`` for a line-to-line RMS ``U`` (Krause, *Analysis of Electric Machinery*, ch. 3),
  and power / torque carry the factor 3/2: ``S = (3/2) u i*``, ``T = (3p/2) Im{psi_s* i_s}``, which is
  eq. (21) ``T = 3 p L_m / (2 D) Im{psi_s conj(psi_r)}`` once eq. (19) is substituted.
* Inductances from the reactances at the rated frequency f_net, as in the paper (under eq. 19):
  ``L_m = X_m / w_e``, ``L_ss = (X_m + X_s) / w_e``, ``L_rr = (X_m + X_r) / w_e``, ``D = L_ss L_rr - L_m^2``,
  ``w_e = 2 pi f_net``.  They stay fixed when the supply frequency differs (converter or a frequency step).
* Rotor quantities are referred to the stator (Table III gives referred values).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..params import GeneratorParams

TWO_PI = 2.0 * math.pi


def voltage_amplitude(voltage: float, kind: str) -> float:
    """Space-vector amplitude [V] (phase peak) of a stator voltage ``voltage`` [V] of the given kind.

    ``line_rms`` -> sqrt(2/3) U, ``phase_rms`` -> sqrt(2) U, ``phase_peak`` -> U.
    """
    if kind == "line_rms":
        return math.sqrt(2.0) * voltage / math.sqrt(3.0)
    if kind == "phase_rms":
        return math.sqrt(2.0) * voltage
    if kind == "phase_peak":
        return float(voltage)
    raise ValueError(f"voltage_kind = {kind!r}: must be one of 'line_rms', 'phase_rms', 'phase_peak'")


@dataclass(frozen=True)
class Machine:
    """Constants of eqs. (17)-(23) in SI units (ohm, H, rad/s, V)."""

    rs: float          # [ohm] stator resistance
    rr: float          # [ohm] rotor resistance (referred)
    lm: float          # [H] magnetising inductance
    lss: float         # [H] stator self inductance L_ss = L_m + L_sigma_s
    lrr: float         # [H] rotor self inductance L_rr = L_m + L_sigma_r
    pole_pairs: int    # [-] p
    f_rated: float     # [Hz] f_net, at which the reactances are given
    u_rated: float     # [V] space-vector amplitude of the rated voltage U at f_rated
    f_supply: float    # [Hz] supply frequency before any event (f_net or the converter frequency)
    u_supply: float    # [V] space-vector amplitude before any event (V/f-scaled for a converter)
    v_per_f: bool      # voltage follows the supply frequency (converter) during a frequency step

    @property
    def d(self) -> float:
        """D = L_ss L_rr - L_m^2 [H^2] (eq. 19)."""
        return self.lss * self.lrr - self.lm * self.lm

    @property
    def w_rated(self) -> float:
        return TWO_PI * self.f_rated

    @property
    def w_supply(self) -> float:
        return TWO_PI * self.f_supply

    @property
    def sync_speed(self) -> float:
        """Mechanical synchronous speed [rad/s] at the supply frequency before events."""
        return self.w_supply / self.pole_pairs

    def reactances(self, f: float) -> tuple[float, float, float]:
        """(X_s, X_m, X_r) [ohm] at frequency ``f`` [Hz] (fixed inductances)."""
        w = TWO_PI * f
        return (w * (self.lss - self.lm), w * self.lm, w * (self.lrr - self.lm))


def machine_from_params(g: GeneratorParams) -> Machine:
    """Inductances and supply amplitude from the validated parameters (see module docstring)."""
    w = TWO_PI * g.grid_frequency
    u_rated = voltage_amplitude(g.voltage, g.voltage_kind)
    if g.supply == "converter":
        f_supply = g.converter_frequency
        u_supply = u_rated * f_supply / g.grid_frequency
        vf = True
    else:
        f_supply = g.grid_frequency
        u_supply = u_rated
        vf = False
    return Machine(
        rs=g.stator_resistance,
        rr=g.rotor_resistance,
        lm=g.magnetizing_reactance / w,
        lss=(g.magnetizing_reactance + g.stator_leakage_reactance) / w,
        lrr=(g.magnetizing_reactance + g.rotor_leakage_reactance) / w,
        pole_pairs=g.pole_pairs,
        f_rated=g.grid_frequency,
        u_rated=u_rated,
        f_supply=f_supply,
        u_supply=u_supply,
        v_per_f=vf,
    )
