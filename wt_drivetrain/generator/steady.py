"""Steady state from the per-phase equivalent circuit (an independent check of the d-q models).

Classic T circuit (Krause ch. 6; Kovacs), per phase, RMS phasors, motor convention, at supply
frequency ``f`` with the reactances scaled from f_net (fixed inductances)::

    V --Rs--jXs--+--jXr--Rr/s--+
                 |             |
                jXm            |
                 +-------------+

``s = (w_e - p Omega)/w_e``.  Air-gap power ``P_ag = 3 |E|^2 Re{1/(Rr/s + jXr)} = 3 |E|^2 Rr s/(Rr^2 + s^2 Xr^2)``
(smooth through s = 0), torque ``T = P_ag p / w_e`` [N m] (+ motoring), stator current ``I_s`` RMS.
Pull-out (Thevenin): ``s_max = +-Rr / sqrt(R_th^2 + (X_th + Xr)^2)``,
``T_max = 3 p V_th^2 / (2 w_e (+-R_th + sqrt(R_th^2 + (X_th + Xr)^2)))`` (+ motoring, - generating,
the generating pull-out torque being larger in magnitude).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .machine import Machine


@dataclass(frozen=True)
class SteadyPoint:
    """Equivalent-circuit steady state (SI; powers delivered to the supply, generator convention)."""

    slip: float               # [-]
    torque: float             # [N m] on the rotor, + along rotation (motoring)
    stator_current: float     # [A] RMS phase current
    rotor_current: float      # [A] RMS (referred)
    active_power: float       # [W] delivered to the supply (negative when motoring)
    reactive_power: float     # [var] delivered to the supply (negative: the machine absorbs vars)
    mechanical_power: float   # [W] T * Omega (+ = machine drives the shaft)


@dataclass(frozen=True)
class Pullout:
    slip_motoring: float      # [-] > 0
    torque_motoring: float    # [N m] > 0
    slip_generating: float    # [-] < 0
    torque_generating: float  # [N m] < 0


def _circuit(m: Machine, f: float, v_amp: float):
    w = 2 * math.pi * f
    xs, xm, xr = m.reactances(f)
    v = v_amp / math.sqrt(2.0)  # space-vector amplitude (phase peak) -> phase RMS
    return w, xs, xm, xr, v


def equivalent_circuit(m: Machine, slip: float, f: float | None = None, v_amp: float | None = None) -> SteadyPoint:
    """Steady state at ``slip`` [-]; supply frequency ``f`` [Hz] and amplitude ``v_amp`` [V] default to
    the pre-event supply of ``m``."""
    f = m.f_supply if f is None else f
    v_amp = m.u_supply if v_amp is None else v_amp
    w, xs, xm, xr, v = _circuit(m, f, v_amp)
    s = float(slip)
    zs = complex(m.rs, xs)
    zm = complex(0.0, xm)
    yr = s / complex(m.rr, s * xr)  # rotor branch admittance 1/(Rr/s + jXr), finite at s = 0
    ym = 1.0 / zm
    z_par = 1.0 / (ym + yr)
    i_s = v / (zs + z_par)
    e = i_s * z_par
    i_r = e * yr
    p_ag = 3.0 * abs(e) ** 2 * yr.real
    torque = p_ag * m.pole_pairs / w
    s_in = 3.0 * v * i_s.conjugate()
    omega = (1.0 - s) * w / m.pole_pairs
    return SteadyPoint(slip=s, torque=torque, stator_current=abs(i_s), rotor_current=abs(i_r),
                       active_power=-s_in.real, reactive_power=-s_in.imag, mechanical_power=torque * omega)


def pullout(m: Machine, f: float | None = None, v_amp: float | None = None) -> Pullout:
    """Pull-out slips and torques from the Thevenin equivalent seen by the rotor branch."""
    f = m.f_supply if f is None else f
    v_amp = m.u_supply if v_amp is None else v_amp
    w, xs, xm, xr, v = _circuit(m, f, v_amp)
    zs = complex(m.rs, xs)
    zm = complex(0.0, xm)
    vth = abs(v * zm / (zs + zm))
    zth = zs * zm / (zs + zm)
    rth, xth = zth.real, zth.imag
    root = math.hypot(rth, xth + xr)
    k = 3.0 * m.pole_pairs * vth ** 2 / (2.0 * w)
    return Pullout(slip_motoring=m.rr / root, torque_motoring=k / (rth + root),
                   slip_generating=-m.rr / root, torque_generating=-k / (root - rth))


def slip_of_speed(m: Machine, speed: float, f: float | None = None) -> float:
    """Slip [-] of the mechanical ``speed`` [rad/s] at supply frequency ``f`` [Hz]."""
    f = m.f_supply if f is None else f
    w = 2 * math.pi * f
    return (w - m.pole_pairs * speed) / w


def speed_of_slip(m: Machine, slip: float, f: float | None = None) -> float:
    """Mechanical speed [rad/s] at ``slip`` [-]."""
    f = m.f_supply if f is None else f
    return (1.0 - slip) * 2 * math.pi * f / m.pole_pairs


def torque_speed_curve(m: Machine, speeds: np.ndarray) -> np.ndarray:
    """Equivalent-circuit torque [N m] at each mechanical speed [rad/s]."""
    return np.array([equivalent_circuit(m, slip_of_speed(m, float(w))).torque for w in np.asarray(speeds)])


def eigenvalues(m: Machine, speed: float, model: str = "full") -> np.ndarray:
    """Eigenvalues [1/s] of the flux ODE at constant ``speed`` [rad/s]: eq. (20) (2) or eq. (22) (1).

    ``Im/(2 pi)`` are the oscillation frequencies of the free response in the synchronous frame
    (stator mode ~ -w_e, rotor mode ~ -(w_e - w_r)); ``-1/Re`` the time constants.
    """
    from .models import full_matrix, reduced_coefficients

    wr = m.pole_pairs * speed
    if model == "full":
        a11, a12, a21, a22 = full_matrix(m.rs, m.rr, m.lm, m.lss, m.lrr, m.w_supply, wr)
        return np.linalg.eigvals(np.array([[a11, a12], [a21, a22]]))
    a, *_ = reduced_coefficients(m.rs, m.rr, m.lm, m.lss, m.lrr, m.w_supply, wr)
    return np.array([a])


def settling_time(m: Machine, speed: float, model: str = "full", decades: float = 14.0) -> float:
    """Time [s] for the slowest flux mode to decay by 10**-decades (about 32 time constants)."""
    rate = float(np.abs(eigenvalues(m, speed, model).real).min())
    return decades * math.log(10.0) / rate
