"""Scalar root bracketing (Brent's method) without importing :mod:`scipy.optimize`.

Why not scipy here: ``from scipy.optimize import brentq`` imports all of ``scipy.optimize`` (linprog and with
it ``scipy.linalg.interpolative``, ``scipy.fft``, ``scipy.special``): 0.4 s measured, paid by every
``analyze`` and ``simulate`` summary (the coupled modes' operating point), ``linearize`` and the controller
node's start-up, for a loop of twenty lines.  :func:`brentq` takes the steps of ``scipy.optimize.brentq``
(Brent 1973, "Algorithms for Minimization without Derivatives", ch. 4: inverse quadratic / linear
interpolation guarded by bisection) in the same floating-point order, so it returns the same root bit for
bit (``test/test_roots.py`` compares the two on many functions and brackets; scipy stays the reference).
"""
from __future__ import annotations

import math
from typing import Callable

#: scipy.optimize's defaults: absolute and relative tolerance, iterations
XTOL = 2e-12
RTOL = 4 * 2.220446049250313e-16
MAXITER = 100


def brentq(f: Callable[[float], float], a: float, b: float, xtol: float = XTOL, rtol: float = RTOL,
           maxiter: int = MAXITER) -> float:
    """A root of ``f`` in ``[a, b]`` (``f(a)``, ``f(b)`` of opposite signs or zero), to within
    ``xtol + rtol |x|``.  Raises ``ValueError`` for an unbracketed root, a NaN value of ``f`` or bad
    tolerances, ``RuntimeError`` if ``maxiter`` iterations do not converge (as scipy does)."""
    if not xtol > 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < RTOL:
        raise ValueError(f"rtol too small ({rtol:g} < {RTOL:g})")

    def value(x: float) -> float:
        fx = float(f(x))
        if math.isnan(fx):
            raise ValueError(f"The function value at x={x} is NaN; solver cannot continue.")
        return fx

    x_old, x = float(a), float(b)            # previous and current estimate
    f_old, fx = value(x_old), value(x)
    if f_old * fx > 0:
        raise ValueError("f(a) and f(b) must have different signs")
    if f_old == 0:
        return x_old
    if fx == 0:
        return x
    x_far = f_far = 0.0                      # the bracket's other end (f_far of the sign opposite to fx)
    step_old = step = 0.0
    for _ in range(int(maxiter)):
        if f_old != 0 and fx != 0 and math.copysign(1.0, f_old) != math.copysign(1.0, fx):
            x_far, f_far = x_old, f_old      # the root lies between x_old and x: a new bracket
            step_old = step = x - x_old
        if abs(f_far) < abs(fx):             # keep the better end as the current estimate
            x_old, x, x_far = x, x_far, x
            f_old, fx, f_far = fx, f_far, fx
        tol = (xtol + rtol * abs(x)) / 2
        half = (x_far - x) / 2               # the bisection step
        if fx == 0 or abs(half) < tol:
            return x
        if abs(step_old) > tol and abs(fx) < abs(f_old):
            if x_old == x_far:               # secant through the two ends
                trial = -fx * (x - x_old) / (fx - f_old)
            else:                            # inverse quadratic through the three points
                d_old = (f_old - fx) / (x_old - x)
                d_far = (f_far - fx) / (x_far - x)
                trial = -fx * (f_far * d_far - f_old * d_old) / (d_far * d_old * (f_far - f_old))
            if 2 * abs(trial) < min(abs(step_old), 3 * abs(half) - tol):
                step_old, step = step, trial           # an interpolation step short enough: taken
            else:
                step_old = step = half
        else:
            step_old = step = half
        x_old, f_old = x, fx
        x += step if abs(step) > tol else (tol if half > 0 else -tol)
        fx = value(x)
    raise RuntimeError(f"Failed to converge after {int(maxiter)} iterations, value is {x}.")
