"""Coupled linearisation (issue 15): Jacobian vs a second method, an analytic case, and the eigenvalues
against the damped frequency and decay identified from simulated step responses (no model knowledge:
matrix pencil on the samples)."""
from __future__ import annotations

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from test.conftest import PAPER_YAML
from wt_drivetrain.linear import coupled_model, jacobian, jacobian_fd, linearize
from wt_drivetrain.linear.identify import matrix_pencil, nearest_pole
from wt_drivetrain.linear.modes import tooth_counts
from wt_drivetrain.linear.statespace import electromechanical_matrix
from wt_drivetrain.params import ConfigError, load_config

GENERATING = PAPER_YAML.parent / "generating.yaml"
CONTROLLED = PAPER_YAML.parent / "controlled.yaml"


def _cfg(files, **over):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_config(files, over)


CASES = {
    "consistent (full model)": ([PAPER_YAML, GENERATING], {}),
    "consistent, reduced model": ([PAPER_YAML, GENERATING], {"generator.model": "reduced"}),
    "paper set-up": ([PAPER_YAML], {"drivetrain.model": "paper"}),
    "damped train": ([PAPER_YAML, GENERATING], {"drivetrain.modal_damping_ratio": 0.02}),
    "controlled, region 2": ([PAPER_YAML, CONTROLLED], {}),
    "controlled, region 2, no damping filter": ([PAPER_YAML, CONTROLLED], {"controller.damping_filter": False}),
    "controlled, region 3 + damping filter": ([PAPER_YAML, CONTROLLED],
                                              {"operating.wind_speed": 14.0, "controller.damping_filter": True}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_analytic_jacobian_matches_central_differences(case):
    files, over = CASES[case]
    cm = coupled_model(_cfg(files, **over))
    A, B = jacobian(cm)
    Af, Bf = jacobian_fd(cm)
    # column-scaled error (states have units from V*s to rad/s)
    scale = np.maximum(np.abs(A).max(axis=0), np.abs(Af).max(axis=0)) + 1e-300
    assert np.max(np.abs(A - Af) / scale) < 1e-6
    assert np.max(np.abs(B - Bf)) <= 1e-6 * np.max(np.abs(B))
    # and the operating point is steady: every derivative but the angles' (steady rotation) vanishes,
    # relative to the terms that balance there
    from wt_drivetrain.linear import rhs

    f = rhs(cm, cm.x0)[8:]
    terms = np.abs(A[8:] * (np.abs(cm.x0) + 1e-3)).max(axis=1) + 1e-30
    assert np.max(np.abs(f) / terms) < 1e-6


def test_two_inertia_train_with_first_order_machine_has_the_closed_form_polynomial():
    # rotor J1 on a shaft (k, c) to a generator J2; aerodynamic damping B on the rotor; first-order machine
    # tau Te' = -K w2 - Te (slip-torque slope K through the flux lag tau)
    J1, J2, k, c, Bq, K, tau = 4.18e6, 3481.0, 7.19e7, 2.0e4, 5.8e4, 1.2e5, 0.11
    J = np.diag([J1, J2])
    C = k * np.array([[1.0, -1.0], [-1.0, 1.0]])
    D = c * np.array([[1.0, -1.0], [-1.0, 1.0]])
    A = electromechanical_matrix(J, C, D, 0, 1, -Bq, [[-1.0 / tau]], [-K / tau], [1.0])
    P = np.polynomial.polynomial
    m1 = [k, c + Bq, J1]             # J1 s^2 + (c + B) s + k   (ascending powers)
    m2 = [k, c, J2]
    cs = [k, c]
    bracket = P.polysub(P.polymul(m1, m2), P.polymul(cs, cs))
    closed = P.polyadd(P.polymul([1.0, tau], bracket), P.polymul([0.0, K], m1))
    closed = closed / closed[-1]
    np.testing.assert_allclose(np.poly(A)[::-1], closed, rtol=1e-7, atol=1e-9 * np.abs(closed).max())
    # one root at 0 (free rotation), the others stable
    lam = np.linalg.eigvals(A)
    assert np.sum(np.abs(lam) < 1e-9) == 1 and np.all(lam.real < 1e-9)


def _identified(result_t, y, t0, t1, dt_fit, order):
    sel = (result_t >= t0) & (result_t < t1)
    step = max(1, int(round(dt_fit / (result_t[1] - result_t[0]))))
    ys = y[sel][::step]
    return matrix_pencil(ys - ys.mean(), step * (result_t[1] - result_t[0]), order)


def test_consistent_setup_eigenvalues_match_the_simulated_step_response():
    """Wind step 6 -> 6.03 m/s at 1 s: the HSS torque rings at the coupled drivetrain mode (3.6 Hz, the
    1.83 Hz mechanical mode stiffened by the machine) and the train-against-machine mode (0.19 Hz)."""
    from wt_drivetrain.coupling.solver import Simulation

    base = _cfg([PAPER_YAML, GENERATING])
    lin = linearize(base)
    sim = Simulation(_cfg([PAPER_YAML, GENERATING], **{"wind.kind": "step", "wind.change_time": 1.0,
                                                         "wind.change": 0.03}), 6.0)
    # the simulation starts where the linearisation is taken
    np.testing.assert_allclose(sim.drivetrain.state[8:], lin.model.x0[8:16], rtol=1e-12)
    np.testing.assert_allclose(sim.generator.state, lin.model.x0[16:20], rtol=1e-12)
    r = sim.run()
    poles = _identified(r.t, r.load("hss"), 1.2, 5.0, 0.004, 7)
    checked = 0
    for m in lin.modes:
        if 0.1 < m.frequency_hz < 10:
            q = nearest_pole(poles, m.eigenvalue)
            assert abs(q.imag) / (2 * math.pi) == pytest.approx(m.frequency_hz, rel=0.01), m.label
            assert q.real == pytest.approx(m.sigma, rel=0.03), m.label
            checked += 1
    assert checked == 2


def test_paper_setup_eigenvalues_match_the_simulated_response_and_one_mode_grows():
    """Paper set-up (paper matrix, reduced machine beyond pull-out on 50 Hz): the torques applied at t = 0 ring
    the 2.51 Hz mode, which grows (negative electrical damping), and the 0.27 Hz mode."""
    from wt_drivetrain.coupling.solver import Simulation

    c = _cfg([PAPER_YAML], **{"drivetrain.model": "paper"})
    lin = linearize(c)
    unstable = [m for m in lin.modes if m.sigma > 1e-6]
    assert len(unstable) == 1 and unstable[0].frequency_hz == pytest.approx(2.506, abs=0.01)
    r = Simulation(c, 20.0).run()
    gen = r.deviation[:, 7]
    poles = _identified(r.t, gen, 0.0, 20.0, 0.02, 5)
    q = nearest_pole(poles, unstable[0].eigenvalue)
    assert abs(q.imag) / (2 * math.pi) == pytest.approx(unstable[0].frequency_hz, rel=0.01)
    assert q.real == pytest.approx(unstable[0].sigma, rel=0.03)
    hub = [m for m in lin.modes if 0.2 < m.frequency_hz < 0.3][0]
    q = nearest_pole(_identified(r.t, r.deviation[:, 1], 0.0, 20.0, 0.05, 3), hub.eigenvalue)
    assert abs(q.imag) / (2 * math.pi) == pytest.approx(hub.frequency_hz, rel=0.01)


def test_tooth_counts_are_whole_numbers_of_the_assumed_modules_and_assemble():
    p = _cfg([PAPER_YAML]).drivetrain
    z = tooth_counts(p)
    assert z == {"sun": 22, "planet": 32, "ring": 86, "gear1": 116, "gear2_stage2": 38, "gear2_stage3": 74, "gear3": 32}
    assert z["ring"] == z["sun"] + 2 * z["planet"] and (z["sun"] + z["ring"]) % p.n_planets == 0
    # the tooth ratios reproduce the gear ratio of Table II
    G = (1 + z["ring"] / z["sun"]) * z["gear1"] / z["gear2_stage2"] * z["gear2_stage3"] / z["gear3"]
    assert G == pytest.approx(34.654, abs=1e-3)


def test_operating_point_errors_name_the_input():
    with pytest.raises(ConfigError, match="wind"):
        linearize(_cfg([PAPER_YAML, GENERATING]), wind=-3.0)
    with pytest.raises(ConfigError, match="rosco"):
        linearize(_cfg([PAPER_YAML, CONTROLLED], **{"controller.kind": "rosco"}))


def test_cli_json_and_campbell(tmp_path):
    import json

    env_cmd = [sys.executable, "-m", "wt_drivetrain.cli", "linearize", str(PAPER_YAML), str(GENERATING)]
    out = subprocess.run(env_cmd + ["--json", "--fmax", "100"], capture_output=True, text=True, check=True)
    d = json.loads(out.stdout)
    f = [m["frequency_hz"] for m in d["modes"]]
    assert f == sorted(f) and d["operating_point"]["wind_speed_m_s"] == 6.0
    assert {"frequency_hz", "damping_ratio", "sigma", "label", "participation"} <= set(d["modes"][0])
    for m in d["modes"]:
        assert sum(m["participation"].values()) == pytest.approx(1.0, abs=0.02)
    png, csv = tmp_path / "c.png", tmp_path / "c.csv"
    subprocess.run(env_cmd + ["--campbell", "wind", "--range", "5", "7", "--points", "3", "--plot", str(png),
                              "--csv", str(csv)], capture_output=True, text=True, check=True)
    assert png.stat().st_size > 10000 and len(csv.read_text().splitlines()) > 3
    bad = subprocess.run(env_cmd + ["--rpm", "abc"], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    bad = subprocess.run(env_cmd + ["--wind", "500"], capture_output=True, text=True)
    assert bad.returncode == 2 and "wind" in bad.stderr and "Traceback" not in bad.stderr


def test_coupling_error_of_the_coupled_mode_damping_is_below_one_percent_at_the_default_step():
    """Issue 15 item 4: the decay rate of the coupled 3.6 Hz mode identified from runs at dt = 1 ms and
    0.25 ms (same fit, so its own bias cancels) differ by < 1 % (first-order exchange: 4.6 %)."""
    from wt_drivetrain.coupling.solver import Simulation

    lin = linearize(_cfg([PAPER_YAML, GENERATING]))
    mode = [m for m in lin.modes if 3 < m.frequency_hz < 4][0]
    sig = {}
    for dt in (0.001, 0.00025):
        r = Simulation(_cfg([PAPER_YAML, GENERATING], **{"wind.kind": "step", "wind.change_time": 1.0,
                                                          "wind.change": 0.03, "simulation.step": dt}), 5.0).run()
        sig[dt] = nearest_pole(_identified(r.t, r.load("hss"), 1.2, 5.0, 0.004, 7), mode.eigenvalue).real
    assert abs(sig[0.001] / sig[0.00025] - 1) < 0.01


def test_controlled_region2_drivetrain_mode_matches_the_closed_loop_simulation():
    """Reference controller below rated without the damping filter: the linearised drivetrain mode
    (slightly unstable through the filtered k*w^2 torque law) against the closed-loop run after a small
    wind step."""
    from wt_drivetrain.coupling.controlled import run_controlled

    off = {"controller.damping_filter": False}
    lin = linearize(_cfg([PAPER_YAML, CONTROLLED], **off))
    m = [m for m in lin.modes if 1.5 < m.frequency_hz < 2.0 and "drivetrain" in m.label][0]
    assert m.sigma > 0
    r = run_controlled(_cfg([PAPER_YAML, CONTROLLED], **{**off, "wind.change_time": 1.0, "wind.change": 0.05,
                                                          "simulation.duration": 60.0}))
    q = nearest_pole(_identified(r.t, r.hss_torque, 2.0, 60.0, 0.01, 12), m.eigenvalue)
    assert abs(q.imag) / (2 * math.pi) == pytest.approx(m.frequency_hz, rel=0.01)
    assert q.real == pytest.approx(m.sigma, rel=0.03)


def test_the_controlled_preset_damps_the_drivetrain_mode():
    """config/controlled.yaml turns the damping filter on: the linearised mode is stable, and in the
    closed-loop run after a wind step its band (1.5-2.2 Hz) in the HSS torque decays, where without the
    filter it grows (the unstable mode of the test above)."""
    from wt_drivetrain.coupling.controlled import run_controlled

    lin = linearize(_cfg([PAPER_YAML, CONTROLLED]))
    m = [m for m in lin.modes if 1.5 < m.frequency_hz < 2.0 and "drivetrain" in m.label][0]
    assert m.sigma < -0.1 and m.damping_ratio > 0.01

    def band(r, t0, t1):
        sel = (r.t >= t0) & (r.t < t1)
        x = r.hss_torque[sel] - r.hss_torque[sel].mean()
        f = np.fft.rfftfreq(sel.sum(), r.t[1] - r.t[0])
        return np.abs(np.fft.rfft(x * np.hanning(len(x))))[(f > 1.5) & (f < 2.2)].max()

    step = {"wind.change_time": 1.0, "wind.change": 0.05, "simulation.duration": 40.0}
    on = run_controlled(_cfg([PAPER_YAML, CONTROLLED], **step))
    off = run_controlled(_cfg([PAPER_YAML, CONTROLLED], **{**step, "controller.damping_filter": False}))
    assert band(on, 25.0, 40.0) < 0.5 * band(on, 2.0, 17.0)
    assert band(off, 25.0, 40.0) > band(off, 2.0, 17.0)
