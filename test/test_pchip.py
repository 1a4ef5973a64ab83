"""wt_drivetrain.aero.pchip equals scipy.interpolate.PchipInterpolator (extrapolate=True) bit for bit: the
polar grid, hence every aerodynamic torque, is unchanged by not importing scipy.interpolate in the nodes."""
import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from wt_drivetrain.aero import polar as P
from wt_drivetrain.aero.pchip import pchip

GRID = np.linspace(-180.0, 180.0, int(round(360.0 / P.GRID_STEP_DEG)) + 1)


def same_bits(a, b) -> bool:
    return a.shape == b.shape and bool(np.all(np.asarray(a).view(np.int64) == np.asarray(b).view(np.int64)))


def test_builtin_polar_grid_is_scipys_bit_for_bit():
    p = P.load_polar(P.DATA_DIR / "naca4412.csv")
    assert same_bits(p.grid_cl, PchipInterpolator(p.alpha_deg, p.cl, extrapolate=True)(GRID))
    assert same_bits(p.grid_cd, np.maximum(PchipInterpolator(p.alpha_deg, p.cd, extrapolate=True)(GRID), 0.0))


@pytest.mark.parametrize("seed", range(40))
def test_random_data_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    x = np.unique(rng.uniform(-200.0, 200.0, int(rng.integers(2, 80))))
    if len(x) < 2:
        x = np.array([-1.0, 1.0])
    y = rng.normal(size=len(x)) * rng.choice([1.0, 1e-3, 1e5])
    y[rng.random(len(x)) < 0.25] = 0.0          # flat pieces and sign changes: the zero-slope branches
    if seed % 5 == 0:
        y = np.cumsum(np.abs(y))                # monotone data
    xi = np.concatenate([GRID, x, rng.uniform(-260.0, 260.0, 400)])    # breakpoints and extrapolation too
    assert same_bits(pchip(x, y, xi), PchipInterpolator(x, y, extrapolate=True)(xi))


def test_monotone_data_stays_monotone():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    y = np.array([0.0, 0.1, 0.1, 5.0, 5.2])
    v = pchip(x, y, np.linspace(0.0, 4.0, 401))
    assert np.all(np.diff(v) >= 0.0)
    assert v[0] == 0.0 and v[-1] == 5.2


def test_bad_input_is_refused():
    with pytest.raises(ValueError):
        pchip([0.0, 0.0, 1.0], [1.0, 2.0, 3.0], [0.5])
