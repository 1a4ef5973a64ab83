"""Drive-train model: matrices, elements, exact discretisation, component kernel, steady state, bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from test.conftest import PAPER_YAML
from wt_drivetrain.coupling.contract import DrivetrainInput
from wt_drivetrain.drivetrain import (DOF_NAMES, DrivetrainComponent, DrivetrainModel, assemble, discretize,
                                      drivetrain_step_kernel, element_loads, steady_state, torsional_deviation)
from wt_drivetrain.drivetrain.elements import ground, mesh, shaft
from wt_drivetrain.params import ConfigError, load_config, to_mapping

# Table II, typed in again here (independent of the loader and of the model code)
T2 = dict(J1=4.18e6, J2=57.72, m3=57.79, J3=1.12, J4=0.86, J5=14.32, J6=1.62, J7=0.20, J8=93.22,
          C1=7.19e7, C2=1.40e7, C3=0.15e7, Cg1=0.73e8, Cg2=2.02e8, Cg3=0.11e8,
          rC1=.270, r3=.160, r4=.110, r5=.290, r61=.095, r62=.185, r7=.080)
CA = math.cos(math.radians(20.0))


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_YAML)


@pytest.fixture(scope="module", params=["paper", "kinematic"])
def model(request, config):
    return assemble(config, request.param)


def _section():
    return yaml.safe_load(PAPER_YAML.read_text())["/**"]["ros__parameters"]["drivetrain"]


# ---------------------------------------------------------------- matrices
def test_matrices_symmetric_and_definite(model):
    J, C = model.J, model.C
    assert J.shape == C.shape == (8, 8) and model.dof_names == DOF_NAMES
    np.testing.assert_array_equal(J, J.T)
    np.testing.assert_allclose(C, C.T, rtol=0, atol=1e-12 * np.abs(C).max())
    assert np.linalg.eigvalsh(J).min() > 0
    # C is PSD: eigenvalues of J^-1/2 C J^-1/2 are >= 0 (to round-off)
    Jm = np.diag(np.diag(J) ** -0.5)
    lam = np.linalg.eigvalsh(Jm @ C @ Jm)
    assert lam.min() >= -1e-9 * lam.max()


def test_inertia_matrix_is_eq2(config):
    m = assemble(config, "paper")
    expected = [T2["J1"], T2["J2"] + 3 * T2["m3"] * T2["rC1"] ** 2, 3 * T2["J3"], T2["J4"], T2["J5"],
                T2["J6"], T2["J7"], T2["J8"]]
    np.testing.assert_allclose(np.diag(m.J), expected, rtol=1e-14)


def test_paper_stiffness_matrix_entries(config):
    """The reconstructed eq. (2) entry by entry (see docs/drivetrain.md)."""
    C = assemble(config, "paper").C
    p = T2
    exp = np.zeros((8, 8))
    exp[0, 0] = p["C1"]; exp[0, 1] = -p["C1"]
    exp[1, 1] = p["C1"] + 6 * p["Cg1"] * p["rC1"] ** 2 * CA ** 2; exp[1, 3] = -3 * p["Cg1"] * p["rC1"] * p["r4"] * CA
    exp[2, 2] = 6 * p["Cg1"] * p["r3"] ** 2
    exp[3, 3] = 3 * p["Cg1"] * p["r4"] ** 2 + p["C2"]; exp[3, 4] = -p["C2"]
    exp[4, 4] = p["C2"] + p["Cg2"] * p["r5"] ** 2; exp[4, 5] = -p["Cg2"] * p["r5"] * p["r61"]
    exp[5, 5] = p["Cg2"] * p["r61"] ** 2 + p["Cg3"] * p["r62"] ** 2; exp[5, 6] = -p["Cg3"] * p["r62"] * p["r7"]
    exp[6, 6] = p["Cg3"] * p["r7"] ** 2 + p["C3"]; exp[6, 7] = -p["C3"]
    exp[7, 7] = p["C3"]
    exp = np.triu(exp) + np.triu(exp, 1).T
    np.testing.assert_allclose(C, exp, rtol=1e-12, atol=1e-6)


def test_stiffness_is_sum_of_elements(model):
    names = model.element_names
    assert {"lss", "internal_shaft", "hss", "sun_planet_mesh", "ring_planet_mesh", "stage2_mesh",
            "stage3_mesh"} <= set(names)
    assert ("planet_spin" in names) == (model.variant == "paper")
    total = sum(e.n * e.k * np.outer(e.b, e.b) for e in model.elements)
    np.testing.assert_allclose(model.C, total, rtol=1e-13, atol=1e-6)
    assert model.element("sun_planet_mesh").n == 3 and model.element("lss").kind == "shaft"


def test_kinematic_null_vector_is_the_gear_ratio_motion(config):
    m = assemble(config, "kinematic")
    p = T2
    rR = p["rC1"] + p["r3"]
    sun = 1 + rR / p["r4"]                        # textbook planetary ratio, ring fixed
    s = np.array([1, 1, p["rC1"] / p["r3"], sun, sun, sun * p["r5"] / p["r61"],
                  sun * p["r5"] / p["r61"] * p["r62"] / p["r7"], sun * p["r5"] / p["r61"] * p["r62"] / p["r7"]])
    assert sun == pytest.approx(4.909, abs=5e-4) and s[-1] == pytest.approx(34.654, abs=5e-4)
    np.testing.assert_allclose(m.speed_ratios, s, rtol=1e-12)
    assert m.gear_ratio == pytest.approx(config.drivetrain.gear_ratio, rel=1e-12)
    assert np.all(s > 0)                          # contract: every DOF positive in its own direction
    np.testing.assert_allclose(m.C @ s, 0.0, atol=1e-12 * np.abs(m.C).max())
    # every element (shafts and meshes) is undeformed by the rigid motion
    for name, load in element_loads(m, 0.7 * s).items():
        assert load == pytest.approx(0.0, abs=1e-6), name
    # ...and the planet contact point on the ring is at rest: carrier pin speed = planet spin * r3
    assert p["rC1"] * s[1] == pytest.approx(p["r3"] * s[2])


def test_paper_variant_has_no_rigid_body_mode(config):
    m = assemble(config, "paper")
    assert m.rigid_body_shape is None
    assert np.linalg.eigvalsh(m.C).min() > 0      # tied to ground by the ring contact


def test_element_loads_under_static_torque(config):
    """Hub torque T, generator held: shafts carry T, T/ratio; tooth forces from the lever arms."""
    m = assemble(config, "kinematic")
    T = 1.0e5
    ss = steady_state(m, T)
    loads = element_loads(m, ss.state[:8])
    G = m.gear_ratio
    sun_ratio = 2 * T2["rC1"] / T2["r4"]
    assert loads["lss"] == pytest.approx(T, rel=1e-9)
    assert loads["hss"] == pytest.approx(T / G, rel=1e-9)
    assert loads["internal_shaft"] == pytest.approx(T / sun_ratio, rel=1e-9)
    # carrier torque split on 3 planets x 2 contacts, lever rC1 cos(a)
    assert loads["sun_planet_mesh"] == pytest.approx(T / (6 * T2["rC1"] * CA), rel=1e-9)
    assert loads["ring_planet_mesh"] == pytest.approx(T / (6 * T2["rC1"] * CA), rel=1e-9)
    assert loads["stage2_mesh"] == pytest.approx(T / sun_ratio / (T2["r5"] * CA), rel=1e-9)
    assert loads["stage3_mesh"] == pytest.approx(T / G / (T2["r7"] * CA), rel=1e-9)


def test_damping_variants(config):
    base = to_mapping(config.drivetrain)
    m0 = assemble(base)
    np.testing.assert_array_equal(m0.D, 0.0)
    m = assemble(dict(base, rayleigh_alpha=0.5, rayleigh_beta=1e-4))
    np.testing.assert_allclose(m.D, 0.5 * m.J + 1e-4 * m.C)
    zeta = 0.02
    mz = assemble(dict(base, modal_damping_ratio=zeta))
    from wt_drivetrain.drivetrain import continuous
    s = mz.speed_ratios
    # rigid-body mode stays undamped: no damping torque on the rigid rotation
    np.testing.assert_allclose(mz.D @ s, 0.0, atol=1e-12 * np.abs(mz.D).max() * np.abs(s).max())
    lam = np.linalg.eigvals(continuous(mz)[0])
    rigid = np.abs(lam) < 1e-3                  # double 0 (Jordan block: eigvals only to ~sqrt(eps))
    assert rigid.sum() == 2
    np.testing.assert_allclose(-lam[~rigid].real / np.abs(lam[~rigid]), zeta, rtol=1e-6)
    # every elastic natural frequency is unchanged in magnitude |lambda| = w
    from wt_drivetrain.drivetrain import modal_analysis
    w = modal_analysis(m0).omega[1:]
    np.testing.assert_allclose(np.sort(np.abs(lam[~rigid]))[::2], w, rtol=1e-6)


# ---------------------------------------------------------------- discretisation
def _oscillator(k=4.0e4, J=2.5, c=0.0):
    return DrivetrainModel.from_elements(np.array([[J]]), (ground("spring", k, 1, {0: 1.0}, n_dof=1),),
                                         D=np.array([[c]]))


def test_zoh_equals_free_vibration_of_1dof():
    k, J, dt = 4.0e4, 2.5, 0.0137
    w = math.sqrt(k / J)
    Ad, Bd = discretize(_oscillator(k, J), dt)
    exp = np.array([[math.cos(w * dt), math.sin(w * dt) / w], [-w * math.sin(w * dt), math.cos(w * dt)]])
    np.testing.assert_allclose(Ad, exp, rtol=1e-12, atol=1e-14)
    # held torque: static deflection T/k approached as 1 - cos
    np.testing.assert_allclose(Bd[:, 0], [(1 - math.cos(w * dt)) / k, math.sin(w * dt) / (J * w)], rtol=1e-11)


def test_zoh_damped_1dof_decay():
    k, J, zeta, dt = 1.0e4, 1.0, 0.05, 0.003
    w = math.sqrt(k / J)
    c = 2 * zeta * w * J
    Ad, _ = discretize(_oscillator(k, J, c), dt)
    wd = w * math.sqrt(1 - zeta ** 2)
    x = np.array([1.0, 0.0])
    for _ in range(100):
        x = Ad @ x
    t = 100 * dt
    exact = math.exp(-zeta * w * t) * (math.cos(wd * t) + zeta * w / wd * math.sin(wd * t))
    assert x[0] == pytest.approx(exact, rel=1e-10)


def test_zoh_rigid_body_acceleration_is_exact(config):
    """Net hub torque on the free train: the rigid coordinate moves as T t^2 / (2 J_eq), any dt."""
    m = assemble(config, "kinematic")
    s = np.array(m.speed_ratios)
    p = T2
    # J_eq: every inertia referred to the hub with the square of its speed ratio (by hand)
    J_eq = (p["J1"] + p["J2"] + 3 * p["m3"] * p["rC1"] ** 2 + 3 * p["J3"] * s[2] ** 2
            + (p["J4"] + p["J5"]) * s[3] ** 2 + p["J6"] * s[5] ** 2 + (p["J7"] + p["J8"]) * s[7] ** 2)
    assert m.rigid_body_inertia == pytest.approx(J_eq, rel=1e-12)
    T, t_end = 3.0e5, 0.5
    for dt, n in ((t_end, 1), (1e-3, 500)):
        Ad, Bd = discretize(m, dt)
        u = np.zeros(8); u[0] = T
        x = np.zeros(16)
        for _ in range(n):
            x = Ad @ x + Bd @ u
        q = s @ m.J @ x[:8] / (s @ m.J @ s)      # J-weighted rigid coordinate
        qd = s @ m.J @ x[8:] / (s @ m.J @ s)
        assert q == pytest.approx(0.5 * T / J_eq * t_end ** 2, rel=1e-9)
        assert qd == pytest.approx(T / J_eq * t_end, rel=1e-9)


def test_discretize_rejects_bad_step(model):
    for dt in (0.0, -1e-3, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="dt"):
            discretize(model, dt)


# ---------------------------------------------------------------- component
def test_kernel_matches_matrix_product(config):
    c = DrivetrainComponent(config)
    Ad, b_aero, b_gen = c.matrices(1e-3)
    _, Bd = discretize(c.model, 1e-3)
    rng = np.random.default_rng(1)
    x = rng.normal(size=16)
    expected = Ad @ x + Bd[:, 0] * 1.2e5 + Bd[:, 7] * -3.4e3
    drivetrain_step_kernel(x, Ad, b_aero, b_gen, 1.2e5, -3.4e3)
    np.testing.assert_allclose(x, expected, rtol=1e-13, atol=1e-15)


def test_component_starts_in_steady_state_without_transient(config):
    c = DrivetrainComponent(config, "kinematic")
    omega = 18.0 * 2 * math.pi / 60
    T = 1.5e5
    ss = c.initialise(T, omega)
    assert ss.generator_torque == pytest.approx(-T / c.model.gear_ratio)
    dev0 = torsional_deviation(c.model, c.phi).copy()
    for k in range(2000):
        out = c.step(k * 1e-3, 1e-3, DrivetrainInput(T, ss.generator_torque))
    assert out.rotor_speed == pytest.approx(omega, rel=1e-10)
    assert out.generator_speed == pytest.approx(omega * c.model.gear_ratio, rel=1e-10)
    assert out.rotor_azimuth == pytest.approx(2.0 * omega, rel=1e-10)
    np.testing.assert_allclose(torsional_deviation(c.model, c.phi), dev0, rtol=0, atol=1e-9)
    assert c.loads()["lss"] == pytest.approx(T, rel=1e-7)


def test_component_step_response_oscillates_at_generator_mode(config):
    """A torque step on the generator excites mainly the 'generator against gearbox' mode."""
    c = DrivetrainComponent(config, "kinematic")
    dt, n = 1e-3, 4000
    hss = np.empty(n)
    for k in range(n):
        c.step(k * dt, dt, DrivetrainInput(0.0, -1.0e3))
        hss[k] = c.loads()["hss"]
    spec = np.abs(np.fft.rfft(hss - hss.mean()))
    f = np.fft.rfftfreq(n, dt)
    from wt_drivetrain.drivetrain import modal_analysis
    f_gen = modal_analysis(c.model).frequencies_hz[1]
    assert abs(f[np.argmax(spec)] - f_gen) < 2 / (n * dt)


def test_steady_state_rejected_for_paper_variant(config):
    with pytest.raises(ConfigError, match="rigid-body"):
        steady_state(assemble(config, "paper"), 1e5)


def test_torsional_deviation_zero_for_rigid_motion(config):
    m = assemble(config, "kinematic")
    phis = np.outer([0.0, 1.3, -40.0], m.speed_ratios)
    np.testing.assert_allclose(torsional_deviation(m, phis), 0.0, atol=1e-12)


# ---------------------------------------------------------------- analytic chain through elements
def test_reflected_inertia_gear_pair():
    """Two wheels on one mesh: w^2 = k (r1^2/J1 + r2^2/J2) = (k r1^2) (1/J1 + 1/(J2 (r1/r2)^2))."""
    from wt_drivetrain.drivetrain import modal_analysis
    J1, J2, r1, r2, k = 3.0, 0.4, 0.3, 0.1, 2.0e8
    m = DrivetrainModel.from_elements(np.diag([J1, J2]), (mesh("pair", k, 1, {0: r1, 1: -r2}, n_dof=2),),
                                      rigid_body_shape=np.array([1.0, r1 / r2]))
    f = modal_analysis(m).frequencies_hz
    J2_reflected = J2 * (r1 / r2) ** 2
    assert f[0] == 0.0
    assert f[1] == pytest.approx(math.sqrt(k * r1 ** 2 * (1 / J1 + 1 / J2_reflected)) / (2 * math.pi), rel=1e-12)


def test_two_inertias_on_a_shaft():
    from wt_drivetrain.drivetrain import modal_analysis
    J1, J2, k = 4.18e6, 57.72, 7.19e7
    m = DrivetrainModel.from_elements(np.diag([J1, J2]), (shaft("lss", k, 0, 1, n_dof=2),),
                                      rigid_body_shape=np.ones(2))
    r = modal_analysis(m)
    assert r.frequencies_hz[1] == pytest.approx(math.sqrt(k * (1 / J1 + 1 / J2)) / (2 * math.pi), rel=1e-12)
    # shape: the two bodies swing in opposition with amplitudes in inverse ratio of inertia
    v = r.shapes[:, 1]
    assert v[0] / v[1] == pytest.approx(-J2 / J1, rel=1e-9)


# ---------------------------------------------------------------- bad configuration
@pytest.mark.parametrize("key, value, unit", [
    ("inertia_gear2", -1.62, "kg*m^2"),
    ("stiffness_hss", 0.0, "N*m/rad"),
    ("radius_gear3", -0.08, "m"),
    ("mesh_stiffness_stage3", float("nan"), "N/m"),
])
def test_bad_values_rejected_by_assemble(key, value, unit):
    section = dict(_section(), **{key: value})
    with pytest.raises(ConfigError) as exc:
        assemble(section)
    msg = str(exc.value)
    assert f"drivetrain.{key}" in msg and unit in msg and "> 0" in msg


def test_inconsistent_planetary_radii_rejected():
    with pytest.raises(ConfigError, match="radius_carrier"):
        assemble(dict(_section(), radius_carrier=0.30))


def test_unknown_variant_rejected(config):
    with pytest.raises(ConfigError, match="drivetrain.model"):
        assemble(config, "rigid")
    with pytest.raises(ConfigError, match="drivetrain.model"):
        assemble(dict(_section(), model="matlab"))
