"""Supply (grid or converter) voltage amplitude and frequency as functions of time.

The d-q frame of eqs. (17)-(23) rotates with the supply voltage vector, whose angle is the integral
of the instantaneous supply angular frequency; the stator voltage is then real in that frame,
``u_s(t) = U(t) + j0`` with ``U`` the space-vector amplitude [V] (phase peak), and the frame speed is
``w_e(t) = 2 pi f(t)`` [rad/s].  A frequency step is thus phase-continuous.

Events (piecewise constant, so each coupling step is split at event instants and integrated exactly):

* voltage dip: on ``[dip_start, dip_end)`` the amplitude is multiplied by ``dip_residual = 1 - depth``;
* frequency step: from ``fstep_time`` on, ``f = f0 + fstep_df``; with V/f scaling (converter supply)
  the amplitude follows ``f / f0``.

Inactive events carry time ``+inf``.  Values switch at the event instant (``t >= t_event``).
"""
from __future__ import annotations

import math

import numba

from ..params import GeneratorParams

TWO_PI = 2.0 * math.pi


@numba.njit(cache=True)
def supply_at(t, u0, f0, vf, dip_start, dip_end, dip_residual, fstep_time, fstep_df):
    """(U [V] space-vector amplitude, w_e [rad/s]) of the supply at time ``t`` [s]."""
    f = f0
    u = u0
    if t >= fstep_time:
        f = f0 + fstep_df
        if vf != 0.0:
            u = u0 * f / f0
    if t >= dip_start and t < dip_end:
        u = u * dip_residual
    return u, TWO_PI * f


@numba.njit(cache=True)
def next_event(ta, t_end, dip_start, dip_end, fstep_time):
    """First event instant strictly inside ``(ta, t_end)``, else ``t_end`` [s]."""
    tb = t_end
    if dip_start > ta and dip_start < tb:
        tb = dip_start
    if dip_end > ta and dip_end < tb:
        tb = dip_end
    if fstep_time > ta and fstep_time < tb:
        tb = fstep_time
    return tb


def event_args(g: GeneratorParams) -> tuple[float, float, float, float, float]:
    """(dip_start, dip_end, dip_residual, fstep_time, fstep_df) for the kernels; inactive -> inf."""
    e = g.events
    inf = math.inf
    if e.dip_duration > 0.0 and e.dip_depth > 0.0:
        dip = (float(e.dip_start), float(e.dip_start + e.dip_duration), float(1.0 - e.dip_depth))
    else:
        dip = (inf, inf, 1.0)
    if e.frequency_step != 0.0:
        fs = (float(e.frequency_step_time), float(e.frequency_step))
    else:
        fs = (inf, 0.0)
    return dip + fs
