"""Coupled solver: physics checks (issue 5 acceptance) against independent expectations."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from test.conftest import PAPER_YAML
from wt_drivetrain import analysis
from wt_drivetrain.coupling.solver import Simulation, StepSizeWarning, check_duration
from wt_drivetrain.drivetrain import DrivetrainComponent, discretize, modal_analysis
from wt_drivetrain.params import ConfigError, load_config

GENERATING = PAPER_YAML.parent / "generating.yaml"


def cfg(**over):
    return load_config([PAPER_YAML, GENERATING], over)


@pytest.fixture(scope="module")
def steady_run():
    sim = Simulation(cfg(), 2.0)
    return sim, sim.run()


def test_steady_state_torque_balance_through_gear_ratio(steady_run):
    sim, r = steady_run
    G = sim.model.gear_ratio
    # no damping, no losses: aero torque = ratio x generator braking torque, all along the run
    np.testing.assert_allclose(r.aero_torque, -G * r.generator_torque, rtol=2e-4)
    # and the train stays at its steady speed (no start-up transient)
    assert np.ptp(r.speed[:, 0]) / r.speed[0, 0] < 1e-6
    assert np.ptp(r.load("lss")) / abs(r.load("lss").mean()) < 1e-4
    # the LSS carries the aero torque
    assert r.load("lss").mean() == pytest.approx(r.aero_torque.mean(), rel=1e-6)


def test_fused_and_stepwise_paths_identical():
    a = Simulation(cfg(**{"wind.kind": "turbulent"}), 0.3).run(method="fused")
    b = Simulation(cfg(**{"wind.kind": "turbulent"}), 0.3).run(method="stepwise")
    np.testing.assert_array_equal(a.speed, b.speed)
    np.testing.assert_array_equal(a.generator_torque, b.generator_torque)


def test_progress_bar_chunking_does_not_change_the_numbers():
    c = cfg(**{"wind.kind": "turbulent"})
    a = Simulation(c, 12.0).run(progress=False)
    b = Simulation(c, 12.0).run(progress=True)   # run in pieces of 5000 steps
    np.testing.assert_array_equal(a.speed, b.speed)
    np.testing.assert_array_equal(a.loads, b.loads)


def _energy(model, x):
    phi, phid = x[..., :8], x[..., 8:]
    J, C = np.asarray(model.J), np.asarray(model.C)
    return 0.5 * np.einsum("...i,ij,...j", phid, J, phid) + 0.5 * np.einsum("...i,ij,...j", phi, C, phi)


@pytest.mark.parametrize("variant", ["paper", "kinematic"])
def test_free_vibration_conserves_energy_and_rings_at_modal_frequencies(variant):
    c = cfg(**{"drivetrain.model": variant})
    d = DrivetrainComponent(c)
    rng = np.random.default_rng(3)
    f = rng.normal(size=8) * 1e3
    s = np.asarray(d.model.speed_ratios)
    if d.model.rigid_body_shape is not None:  # a self-equilibrated load (s.f = 0): pure elastic deflection
        f -= s * (s @ f) / (s @ s)
    phi0 = np.linalg.pinv(np.asarray(d.model.C)) @ f
    d.state[:8] = phi0
    dt, n = 1e-4, 40000
    from wt_drivetrain.drivetrain.component import drivetrain_step_kernel

    Ad, ba, bg = d.matrices(dt)
    xs = np.empty((n, 16))
    for k in range(n):
        xs[k] = d.state
        drivetrain_step_kernel(d.state, Ad, ba, bg, 0.0, 0.0)
    e = _energy(d.model, xs)
    assert np.ptp(e) / e[0] < 1e-9  # exact ZOH of an undamped system: energy to round-off
    # spectral peaks of the free response sit on the natural frequencies (within one bin)
    f, A = analysis.amplitude_spectrum(xs[:, 8 + 3], 1 / dt)  # sun speed sees the high modes
    res = modal_analysis(d.model)
    peaks = analysis.spectral_peaks(f, A, n=4, fmin=5.0)
    bin_hz = f[1]
    for p in peaks:
        assert np.min(np.abs(res.frequencies_hz - p.frequency_hz)) <= 1.5 * bin_hz


def _peak_lss(step, duration=3.0):
    c = cfg(**{"simulation.step": step, "wind.kind": "step", "wind.change_time": 0.2})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StepSizeWarning)
        r = Simulation(c, duration).run()
    x = r.load("lss")
    return np.max(np.abs(x - x[0])), r


def test_halving_the_step_changes_shaft_torque_peaks_by_less_than_one_percent():
    p1, _ = _peak_lss(1e-3)
    p2, _ = _peak_lss(5e-4)
    assert p1 > 0
    assert abs(p1 - p2) / p2 < 0.01


def test_bad_duration_and_step():
    with pytest.raises(ConfigError, match="duration = -1"):
        check_duration(-1.0, 1e-3)
    with pytest.raises(ConfigError, match="does not divide"):
        check_duration(1.0005, 1e-3)
    with pytest.raises(ConfigError, match=r"simulation.step = 0.1 s: above the bound 1/\(10 f\) = 0.05\d* s"):
        Simulation(cfg(**{"simulation.step": 0.1}), 1.0)
    with pytest.warns(StepSizeWarning, match="445"):
        Simulation(cfg(**{"simulation.step": 0.002}), 1.0)


def test_mcap_output_reads_back_identically(tmp_path, steady_run):
    _, r = steady_run
    path = r.write_mcap(tmp_path / "run.mcap", every=10)
    run = analysis.load_run(path)
    np.testing.assert_array_equal(run.speed, r.speed[::10])
    np.testing.assert_array_equal(run.loads, r.loads[::10])
    np.testing.assert_allclose(run.t, r.t[::10], atol=1e-9)
    assert run.load_names == r.load_names


def test_agrees_with_independent_solve_ivp_integration_of_the_same_equations():
    """Reference: test/reference_model.py (eqs. (2), (17)-(21) written out, Radau at rtol 1e-10)."""
    from test.reference_model import solve_reference

    c = cfg(**{"wind.kind": "step", "wind.change_time": 0.2, "wind.change": 2.0})
    T = 1.5
    sim = Simulation(c, T)
    ref = solve_reference(sim, T, np.arange(int(round(T / sim.dt)) + 1) * sim.dt)
    ours = sim.run()
    model = sim.model
    lss_ref = model.element("lss").load(ref.y[:8].T)
    gen_speed_ref = ref.y[15]
    dyn_lss = np.max(np.abs(lss_ref - lss_ref[0]))
    dyn_speed = np.max(np.abs(gen_speed_ref - gen_speed_ref[0]))
    assert dyn_lss > 1e3 and dyn_speed > 1e-3  # the step really excites the train
    err_lss = np.max(np.abs(ours.load("lss") - lss_ref)) / dyn_lss
    err_speed = np.max(np.abs(ours.speed[:, 7] - gen_speed_ref)) / dyn_speed
    print(f"max error vs solve_ivp: LSS torque {err_lss:.2e}, generator speed {err_speed:.2e} of the dynamic range")
    assert err_lss < 0.005
    assert err_speed < 0.005
