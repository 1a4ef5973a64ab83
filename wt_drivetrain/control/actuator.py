"""Collective pitch actuator (aero path): first- or second-order lag with rate and angle limits.

Kernel API (``numba.njit(cache=True)``, the closed-loop runner fuses it with the physics kernels)::

    args = pitch_actuator_args(config.pitch_actuator)
    pitch_deg = pitch_actuator_kernel(state, command_deg, dt, *args)

* ``state`` float64[2] = [angle [deg], rate [deg/s]], advanced in place from t to t + dt;
* the returned pitch [deg] is the angle at ``t`` (held over the step, as every component of the
  step contract returns the output of its state at t);
* ``command_deg`` [deg] held over the step; NaN/inf = no demand (the actuator holds its current angle
  as target; the runner never passes one: it substitutes the last valid command and counts it).

Dynamics (order 2, e.g. ROSCO's ``PA_Mode = 2`` / OpenFAST ServoDyn's pitch actuator)::

    theta'' = wn^2 (theta_c - theta) - 2 zeta wn theta'

integrated *exactly* over the step with the command held (2x2 matrix exponential in closed form:
under-, critically and over-damped), then limited: |rate| <= rate_limit and the angle change over the
step <= rate_limit * dt, angle clamped to [min_angle, max_angle] (the rate is zeroed at a stop).
Order 1: ``theta' = (theta_c - theta)/tau`` exact, rate = its value at the step end, then the same limits.
The limits make the step non-linear but it stays stable for any dt (exact linear part + clamping).
"""
from __future__ import annotations

import math

import numba

from ..params import PitchActuatorParams


def pitch_actuator_args(p: PitchActuatorParams) -> tuple:
    """(order, tau [s], wn [rad/s], zeta [-], rate_limit [deg/s], min [deg], max [deg]) for the kernel."""
    return (float(p.order), float(p.time_constant), float(p.natural_frequency), float(p.damping),
            float(p.rate_limit), float(p.min_angle), float(p.max_angle))


@numba.njit(cache=True)
def _second_order_step(e, r, dt, wn, zeta):
    """Exact free response of e'' + 2 zeta wn e' + wn^2 e = 0 over dt: returns (e, e')."""
    a = zeta * wn
    s = zeta * zeta - 1.0
    decay = math.exp(-a * dt)
    if abs(s) < 1e-9:                       # critically damped: exp(At) = e^{-wn t}(I + t(A + wn I))
        c = 1.0
        sn = dt
    elif s < 0.0:                           # under-damped
        wd = wn * math.sqrt(-s)
        c = math.cos(wd * dt)
        sn = math.sin(wd * dt) / wd
    else:                                   # over-damped
        b = wn * math.sqrt(s)
        c = math.cosh(b * dt)
        sn = math.sinh(b * dt) / b
    # exp(A dt) = decay * (c I + sn (A + a I)),  A = [[0, 1], [-wn^2, -2a]]
    e1 = decay * (c * e + sn * (a * e + r))
    r1 = decay * (c * r + sn * (-wn * wn * e - a * r))
    return e1, r1


@numba.njit(cache=True)
def pitch_actuator_kernel(state, command_deg, dt, order, tau, wn, zeta, rate_limit, min_angle, max_angle):
    """Pitch [deg] held over [t, t+dt]; advances ``state`` = [angle deg, rate deg/s] to t + dt."""
    angle = state[0]
    rate = state[1]
    held = angle
    cmd = command_deg
    if not (cmd == cmd) or math.isinf(cmd):
        cmd = angle
    if cmd < min_angle:
        cmd = min_angle
    elif cmd > max_angle:
        cmd = max_angle
    if order == 1.0:
        new = cmd + (angle - cmd) * math.exp(-dt / tau)
        new_rate = (cmd - new) / tau
    else:
        e1, r1 = _second_order_step(angle - cmd, rate, dt, wn, zeta)
        new = cmd + e1
        new_rate = r1
    step_max = rate_limit * dt
    d = new - angle
    if d > step_max:
        new = angle + step_max
        if new_rate > rate_limit or new_rate < 0.0:
            new_rate = rate_limit
    elif d < -step_max:
        new = angle - step_max
        if new_rate < -rate_limit or new_rate > 0.0:
            new_rate = -rate_limit
    if new_rate > rate_limit:
        new_rate = rate_limit
    elif new_rate < -rate_limit:
        new_rate = -rate_limit
    if new <= min_angle:
        new = min_angle
        if new_rate < 0.0:
            new_rate = 0.0
    elif new >= max_angle:
        new = max_angle
        if new_rate > 0.0:
            new_rate = 0.0
    state[0] = new
    state[1] = new_rate
    return held
