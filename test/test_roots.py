"""wt_drivetrain.roots.brentq against scipy.optimize.brentq (the reference): the same root bit for bit."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq as scipy_brentq

from wt_drivetrain.roots import brentq


def _functions(rng):
    """(f, a, b) with a sign change on [a, b]: polynomials, transcendental, flat and steep ones."""
    out = []
    for _ in range(150):
        roots = np.sort(rng.uniform(-5, 5, rng.integers(1, 5)))
        scale = 10.0 ** rng.uniform(-6, 6)
        out.append((lambda x, r=roots, s=scale: s * float(np.prod(x - r)), roots[0] - rng.uniform(0.01, 3),
                    roots[0] + rng.uniform(0.001, 0.5) * (roots[1] - roots[0] if len(roots) > 1 else 1)))
    for _ in range(100):
        k, c = rng.uniform(0.1, 20), rng.uniform(-0.9, 0.9)
        out.append((lambda x, k=k, c=c: math.sin(k * x) - c, math.asin(c) / k - 0.3 / k, math.asin(c) / k + 0.4 / k))
    for _ in range(50):
        p = rng.uniform(0.5, 3)
        out.append((lambda x, p=p: math.copysign(abs(x - 0.3) ** p, x - 0.3), rng.uniform(-4, 0), rng.uniform(0.5, 4)))
    out.append((lambda x: math.exp(x) - 1e6, 0.0, 20.0))
    out.append((lambda x: math.tanh(50 * (x - 1.234567)), -3.0, 7.0))
    out.append((lambda x: x ** 3, -1.0, 2.0))
    return out


@pytest.mark.parametrize("xtol", [2e-12, 1e-12, 1e-6, 1e-2, 0.3])
def test_same_root_as_scipy_bit_for_bit(xtol):
    rng = np.random.default_rng(11)
    failed = total = 0
    for f, a, b in _functions(rng):
        for lo, hi in ((a, b), (b, a)):          # and the bracket given the other way round
            total += 1
            try:
                want = scipy_brentq(f, lo, hi, xtol=xtol)
            except RuntimeError:                  # a flat root at a tight tolerance: scipy gives up
                with pytest.raises(RuntimeError, match="converge"):
                    brentq(f, lo, hi, xtol=xtol)
                failed += 1
                continue
            assert brentq(f, lo, hi, xtol=xtol) == want, (lo, hi, want)
    assert failed <= 0.1 * total                  # the comparison is mostly of roots found


def test_root_within_tolerance_of_the_true_root():
    assert abs(brentq(lambda x: x * x - 2.0, 0.0, 2.0) - math.sqrt(2.0)) <= 2e-12 + 4 * 2.2e-16 * 1.5
    assert brentq(lambda x: x - 1.0, 1.0, 3.0) == 1.0            # a root at an end is returned as it is
    assert brentq(lambda x: x - 3.0, 1.0, 3.0) == 3.0


def test_errors_as_scipy():
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        brentq(lambda x: math.nan if x > 0.5 else -1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="xtol"):
        brentq(lambda x: x, -1.0, 1.0, xtol=0.0)
    with pytest.raises(ValueError, match="rtol"):
        brentq(lambda x: x, -1.0, 1.0, rtol=1e-17)
    f = lambda x: math.cos(x) - x  # noqa: E731
    with pytest.raises(RuntimeError, match="converge"):
        scipy_brentq(f, -10.0, 10.0, maxiter=3)
    with pytest.raises(RuntimeError, match="converge"):
        brentq(f, -10.0, 10.0, maxiter=3)
