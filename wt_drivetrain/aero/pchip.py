"""Shape-preserving piecewise cubic Hermite interpolation (PCHIP), numpy only.

Fritsch & Carlson (1980), "Monotone piecewise cubic interpolation", SIAM J. Numer. Anal. 17(2): interior
slopes by the weighted harmonic mean of the neighbouring secants (Fritsch & Butland), one-sided three-point
end slopes (Moler, *Numerical Computing with MATLAB*, sec. 3.6).  The same operations in the same order as
``scipy.interpolate.PchipInterpolator(x, y, extrapolate=True)(xi)`` (scipy 1.17): results equal bit for bit
(test/test_pchip.py compares them).  Why not scipy here: importing ``scipy.interpolate`` costs ~0.8 s
(scipy.special, scipy.optimize come with it) in every node process that builds the rotor's polar grid
(measured, docs/ros.md "Start-up and exit"); this is the only function the polar needs.
"""
from __future__ import annotations

import numpy as np


def _end_slope(h0: float, h1: float, m0: float, m1: float) -> float:
    """One-sided three-point end slope, shape-preserving (zero if its sign differs from the secant's,
    limited to 3x the secant where the secants change sign)."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > 3.0 * abs(m0):
        return 3.0 * m0
    return d


def pchip(x, y, xi) -> np.ndarray:
    """PCHIP interpolant of the points (``x`` strictly increasing, ``y``) at ``xi``; outside ``x`` the end
    cubics are extrapolated."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    xi = np.asarray(xi, float)
    if x.ndim != 1 or y.shape != x.shape or len(x) < 2 or not np.all(np.diff(x) > 0):
        raise ValueError("pchip: x must be 1-D, strictly increasing, at least 2 points, y of the same shape")
    hk = x[1:] - x[:-1]
    mk = (y[1:] - y[:-1]) / hk
    if len(x) == 2:                 # linear
        dk = np.array([mk[0], mk[0]])
    else:
        smk = np.sign(mk)
        flat = (smk[1:] != smk[:-1]) | (mk[1:] == 0) | (mk[:-1] == 0)
        w1 = 2 * hk[1:] + hk[:-1]
        w2 = hk[1:] + 2 * hk[:-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            whmean = (w1 / mk[:-1] + w2 / mk[1:]) / (w1 + w2)
        dk = np.zeros_like(y)
        dk[1:-1][~flat] = 1.0 / whmean[~flat]
        dk[0] = _end_slope(hk[0], hk[1], mk[0], mk[1])
        dk[-1] = _end_slope(hk[-1], hk[-2], mk[-1], mk[-2])
    # cubic Hermite coefficients per interval, power basis in s = xi - x[i]
    dx = np.diff(x)
    slope = np.diff(y) / dx
    t = (dk[:-1] + dk[1:] - 2 * slope) / dx
    c3, c2, c1, c0 = t / dx, (slope - dk[:-1]) / dx - t, dk[:-1], y[:-1]
    i = np.clip(np.searchsorted(x, xi, side="right") - 1, 0, len(x) - 2)
    s = xi - x[i]
    s2 = s * s
    return ((0.0 + c0[i]) + c1[i] * s) + c2[i] * s2 + c3[i] * (s2 * s)
