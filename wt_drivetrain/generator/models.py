"""Induction-machine d-q models of the paper's section IV and their exact per-step integration.

Synchronous frame (rotating with the supply voltage at ``w_e``), complex space vectors
(amplitude-invariant, see :mod:`.machine`), motor convention (currents into the machine):

* full model, eq. (20)::

      d/dt [psi_s]   [ -Rs Lrr/D - j w_e        Rs Lm/D                  ] [psi_s]   [u_s]
           [psi_r] = [  Rr Lm/D                -Rr Lss/D - j (w_e - w_r) ] [psi_r] + [u_r]

  currents eq. (19) ``i_s = (Lrr psi_s - Lm psi_r)/D``, ``i_r = (-Lm psi_s + Lss psi_r)/D``;
* reduced model, eqs. (22)-(23) (Thomsen's assumption ``d psi_s/dt = 0`` in the synchronous frame):
  with ``c = Rs Lrr/D + j w_e``::

      d psi_r/dt = [Rr Rs Lm^2/(D^2 c) - Rr Lss/D - j (w_e - w_r)] psi_r + Rr Lm/(D c) u_s + u_r
      psi_s      = Rs Lm/(D c) psi_r + u_s / c

* torque eq. (21): ``T = 3 p Lm / (2 D) Im{psi_s conj(psi_r)}`` [N m], positive = motoring.

``w_r = p * Omega`` with ``Omega`` the mechanical rotor speed [rad/s].

Integration: for a constant speed and a piecewise-constant supply (zero-order hold; events split the
step) the flux ODE is linear with constant coefficients, so the step is integrated *exactly*:
``x(t+h) = x_eq + exp(A h) (x(t) - x_eq)`` with ``x_eq = -A^{-1} b``.  The 2x2 complex exponential
uses Putzer's formula ``exp(A h) = e^{l1 h} I + r2 (A - l1 I)``, ``r2 = h e^{l2 h} phi1((l1 - l2) h)``,
``phi1(z) = (e^z - 1)/z`` (series near 0), which stays accurate for close or equal eigenvalues.
``A`` is Hurwitz for every constant speed (an unexcited induction machine cannot self-excite
without capacitors), so ``A`` is invertible; exact integration is unconditionally stable for any step.
"""
from __future__ import annotations

import cmath
import math

import numba
import numpy as np

from .grid import next_event, supply_at

FULL = 0.0
REDUCED = 1.0
TORQUE = 2.0   # supply = converter_torque: torque follows the command through a first-order lag

#: defaults of the converter arguments appended to every kernel's argument list (no converter)
_NO_LIMIT = 1e300


@numba.njit(cache=True)
def converter_torque_target(command, speed, max_torque, max_power):
    """Braking torque [N m] the converter applies for ``command`` [N m] at ``speed`` [rad/s]:
    clamped to [0, max_torque] and to max_power / |speed| (power limit [W])."""
    c = min(max(command, 0.0), max_torque)
    w = abs(speed)
    if w * c > max_power:
        c = max_power / w
    return c


@numba.njit(cache=True)
def converter_torque_step(state, dt, speed, torque_command, tau, max_torque, max_power):
    """Converter torque mode; ``state`` = [T (+ motoring) [N m], last valid braking command [N m], 0, 0].

    Returns the torque held over [t, t+dt] (the state at t), then advances the first-order lag exactly:
    ``T_b(t+dt) = T_b* + (T_b(t) - T_b*) exp(-dt/tau)`` (``tau = 0``: the target directly).
    A NaN/inf command keeps the last valid one (``state[1]``).
    """
    if torque_command == torque_command and not math.isinf(torque_command):
        state[1] = torque_command
    target = converter_torque_target(state[1], speed, max_torque, max_power)
    torque = state[0]
    brake = -state[0]
    if tau > 0.0:
        brake = target + (brake - target) * math.exp(-dt / tau)
    else:
        brake = target
    state[0] = -brake
    return torque


@numba.njit(cache=True)
def phi1(z):
    """(e^z - 1) / z for complex z, accurate near 0."""
    if abs(z) < 1e-3:
        return 1.0 + z * (0.5 + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z / 120.0)))
    return (cmath.exp(z) - 1.0) / z


@numba.njit(cache=True)
def full_matrix(rs, rr, lm, lss, lrr, we, wr):
    """Entries (a11, a12, a21, a22) [1/s] of the eq. (20) system matrix."""
    d = lss * lrr - lm * lm
    a11 = complex(-rs * lrr / d, -we)
    a12 = complex(rs * lm / d, 0.0)
    a21 = complex(rr * lm / d, 0.0)
    a22 = complex(-rr * lss / d, -(we - wr))
    return a11, a12, a21, a22


@numba.njit(cache=True)
def full_equilibrium(a11, a12, a21, a22, us, ur):
    """x_eq = -A^{-1} b of eq. (20) for constant inputs: (psi_s, psi_r) [V s]."""
    det = a11 * a22 - a12 * a21
    ps = -(a22 * us - a12 * ur) / det
    pr = -(-a21 * us + a11 * ur) / det
    return ps, pr


@numba.njit(cache=True)
def full_advance(ps, pr, h, rs, rr, lm, lss, lrr, we, wr, us, ur):
    """Exact solution of eq. (20) after ``h`` [s] with constant w_e, w_r, u_s, u_r."""
    a11, a12, a21, a22 = full_matrix(rs, rr, lm, lss, lrr, we, wr)
    es, er = full_equilibrium(a11, a12, a21, a22, us, ur)
    ds = ps - es
    dr = pr - er
    half = 0.5 * (a11 + a22)
    disc = cmath.sqrt(0.25 * (a11 - a22) * (a11 - a22) + a12 * a21)
    l1 = half + disc
    l2 = half - disc
    e1 = cmath.exp(l1 * h)
    r2 = h * cmath.exp(l2 * h) * phi1((l1 - l2) * h)
    ns = e1 * ds + r2 * ((a11 - l1) * ds + a12 * dr)
    nr = e1 * dr + r2 * (a21 * ds + (a22 - l1) * dr)
    return es + ns, er + nr


@numba.njit(cache=True)
def reduced_coefficients(rs, rr, lm, lss, lrr, we, wr):
    """(a, b, g_r, g_u) of eqs. (22)-(23): d psi_r/dt = a psi_r + b u_s + u_r, psi_s = g_r psi_r + g_u u_s."""
    d = lss * lrr - lm * lm
    c = complex(rs * lrr / d, we)
    a = rr * rs * lm * lm / (d * d * c) - rr * lss / d - 1j * (we - wr)
    b = rr * lm / (d * c)
    g_r = rs * lm / (d * c)
    g_u = 1.0 / c
    return a, b, g_r, g_u


@numba.njit(cache=True)
def reduced_advance(pr, h, rs, rr, lm, lss, lrr, we, wr, us, ur):
    """Exact solution of eq. (22) after ``h`` [s]; returns psi_r [V s]."""
    a, b, g_r, g_u = reduced_coefficients(rs, rr, lm, lss, lrr, we, wr)
    eq = -(b * us + ur) / a
    return eq + cmath.exp(a * h) * (pr - eq)


@numba.njit(cache=True)
def reduced_stator_flux(pr, rs, rr, lm, lss, lrr, we, wr, us):
    """Eq. (23): the algebraic stator flux [V s]."""
    a, b, g_r, g_u = reduced_coefficients(rs, rr, lm, lss, lrr, we, wr)
    return g_r * pr + g_u * us


@numba.njit(cache=True)
def torque_eq21(ps, pr, lm, lss, lrr, p):
    """Eq. (21) electromagnetic torque [N m], + = motoring (along the rotation)."""
    d = lss * lrr - lm * lm
    return 1.5 * p * lm / d * (ps * pr.conjugate()).imag


@numba.njit(cache=True)
def currents_eq19(ps, pr, lm, lss, lrr):
    """Eq. (19): (i_s, i_r) [A] space vectors (phase peak), motor convention."""
    d = lss * lrr - lm * lm
    return (lrr * ps - lm * pr) / d, (-lm * ps + lss * pr) / d


@numba.njit(cache=True)
def generator_step_kernel(state, t, dt, speed, torque_command, model, rs, rr, lm, lss, lrr, p,
                          u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df,
                          conv_tau=0.0, conv_max_torque=_NO_LIMIT, conv_max_power=_NO_LIMIT, conv_efficiency=1.0):
    """One coupling step of the induction machine; returns the torque [N m] held over [t, t+dt].

    ``state`` (float64[4], updated in place) = [Re psi_s, Im psi_s, Re psi_r, Im psi_r] [V s] in the
    supply-synchronous frame.  ``speed`` [rad/s] is the generator's mechanical speed, held over the step.
    The returned torque is eq. (21) evaluated on the flux state at ``t`` (for the reduced model with
    psi_s from eq. (23) at the supply value at ``t``); + along rotation = motoring, generating < 0.
    Then the fluxes advance exactly to ``t + dt`` (supply piecewise constant, split at events).
    ``torque_command`` [N m, braking >= 0] is used only by ``model == TORQUE`` (2.0, converter torque mode,
    :func:`converter_torque_step`; NaN = hold the last command); the flux models ignore it.
    Remaining arguments: see :meth:`GeneratorComponent.kernel_args`.
    """
    if not (speed == speed) or math.isinf(speed):
        raise ValueError("generator_step_kernel: speed is not finite (NaN/inf) [rad/s]")
    if model == 2.0:
        return converter_torque_step(state, dt, speed, torque_command, conv_tau, conv_max_torque, conv_max_power)
    wr = p * speed
    ur = 0j
    ps = complex(state[0], state[1])
    pr = complex(state[2], state[3])
    u, we = supply_at(t, u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df)
    us = complex(u, 0.0)
    if model != 0.0:
        ps = reduced_stator_flux(pr, rs, rr, lm, lss, lrr, we, wr, us)
    torque = torque_eq21(ps, pr, lm, lss, lrr, p)
    t_end = t + dt
    ta = t
    while ta < t_end:
        tb = next_event(ta, t_end, dip_start, dip_end, fstep_time)
        u, we = supply_at(ta, u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df)
        us = complex(u, 0.0)
        h = tb - ta
        if model == 0.0:
            ps, pr = full_advance(ps, pr, h, rs, rr, lm, lss, lrr, we, wr, us, ur)
        else:
            pr = reduced_advance(pr, h, rs, rr, lm, lss, lrr, we, wr, us, ur)
        ta = tb
    if model != 0.0:
        u, we = supply_at(t_end, u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df)
        ps = reduced_stator_flux(pr, rs, rr, lm, lss, lrr, we, wr, complex(u, 0.0))
    state[0] = ps.real
    state[1] = ps.imag
    state[2] = pr.real
    state[3] = pr.imag
    return torque


@numba.njit(cache=True)
def generator_steady_state_kernel(state, t, speed, model, rs, rr, lm, lss, lrr, p,
                                  u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df,
                                  conv_tau=0.0, conv_max_torque=_NO_LIMIT, conv_max_power=_NO_LIMIT,
                                  conv_efficiency=1.0):
    """Set ``state`` to the flux equilibrium at constant ``speed`` [rad/s] and the supply at ``t``.

    The full and reduced models share this equilibrium (at steady state d psi_s/dt = 0 in eq. 20).
    Converter torque mode: the torque settles on the (limited) held command ``state[1]``.
    """
    if not (speed == speed) or math.isinf(speed):
        raise ValueError("generator_steady_state_kernel: speed is not finite (NaN/inf) [rad/s]")
    if model == 2.0:
        state[0] = -converter_torque_target(state[1], speed, conv_max_torque, conv_max_power)
        state[2] = 0.0
        state[3] = 0.0
        return
    wr = p * speed
    u, we = supply_at(t, u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df)
    us = complex(u, 0.0)
    if model == 0.0:
        a11, a12, a21, a22 = full_matrix(rs, rr, lm, lss, lrr, we, wr)
        ps, pr = full_equilibrium(a11, a12, a21, a22, us, 0j)
    else:
        a, b, g_r, g_u = reduced_coefficients(rs, rr, lm, lss, lrr, we, wr)
        pr = -(b * us) / a
        ps = g_r * pr + g_u * us
    state[0] = ps.real
    state[1] = ps.imag
    state[2] = pr.real
    state[3] = pr.imag


#: layout of :func:`generator_electrical_kernel`'s result
ELECTRICAL_FIELDS = ("torque", "slip", "is_re", "is_im", "ir_re", "ir_im", "us", "omega_e",
                     "active_power", "reactive_power")


@numba.njit(cache=True)
def generator_electrical_kernel(state, t, speed, model, rs, rr, lm, lss, lrr, p,
                                u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df,
                                conv_tau=0.0, conv_max_torque=_NO_LIMIT, conv_max_power=_NO_LIMIT,
                                conv_efficiency=1.0):
    """Electrical outputs at ``t`` from the state (not on the hot path); float64[10], see ELECTRICAL_FIELDS.

    torque [N m] (+ motoring), slip [-] = (w_e - p Omega)/w_e, stator / rotor current space vectors
    [A] (phase peak, motor convention), stator voltage amplitude [V], w_e [rad/s], active and reactive
    power DELIVERED to the supply [W], [var] (generator convention: -(3/2) u_s conj(i_s)).

    Converter torque mode (model 2.0): torque from the state; slip NaN (the converter sets the flux);
    P = efficiency * T_brake * Omega when generating (mechanical / efficiency when motoring), Q = 0
    (unity power factor at the grid), is_re = P / (1.5 U0) the grid-side current amplitude at U0,
    us = U0, omega_e = p Omega; rotor current 0.
    """
    if model == 2.0:
        out = np.empty(10)
        pm = -state[0] * speed
        pe = pm * conv_efficiency if pm >= 0.0 else pm / conv_efficiency
        out[0] = state[0]
        out[1] = math.nan
        out[2] = pe / (1.5 * u0)
        out[3] = 0.0
        out[4] = 0.0
        out[5] = 0.0
        out[6] = u0
        out[7] = p * speed
        out[8] = pe
        out[9] = 0.0
        return out
    wr = p * speed
    u, we = supply_at(t, u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df)
    us = complex(u, 0.0)
    ps = complex(state[0], state[1])
    pr = complex(state[2], state[3])
    if model != 0.0:
        ps = reduced_stator_flux(pr, rs, rr, lm, lss, lrr, we, wr, us)
    i_s, i_r = currents_eq19(ps, pr, lm, lss, lrr)
    s_in = 1.5 * us * i_s.conjugate()
    out = np.empty(10)
    out[0] = torque_eq21(ps, pr, lm, lss, lrr, p)
    out[1] = (we - wr) / we
    out[2] = i_s.real
    out[3] = i_s.imag
    out[4] = i_r.real
    out[5] = i_r.imag
    out[6] = u
    out[7] = we
    out[8] = -s_in.real
    out[9] = -s_in.imag
    return out


@numba.njit(cache=True)
def simulate_constant_speed(state, t0, dt, n, speed, model, rs, rr, lm, lss, lrr, p,
                            u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df,
                            conv_tau=0.0, conv_max_torque=_NO_LIMIT, conv_max_power=_NO_LIMIT,
                            conv_efficiency=1.0):
    """Run ``n`` steps at constant ``speed`` [rad/s]; returns the held torques float64[n] [N m].

    Torque k is held over [t0 + k dt, t0 + (k+1) dt]; ``state`` ends at t0 + n dt.
    """
    out = np.empty(n)
    for k in range(n):
        out[k] = generator_step_kernel(state, t0 + k * dt, dt, speed, math.nan, model, rs, rr, lm, lss, lrr,
                                       p, u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df,
                                       conv_tau, conv_max_torque, conv_max_power, conv_efficiency)
    return out
