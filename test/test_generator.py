"""Induction generator (issue 4): d-q models vs independent expectations."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wt_drivetrain.coupling.contract import GeneratorInput
from wt_drivetrain.generator import (GeneratorComponent, OperatingPointWarning, equivalent_circuit,
                                     generator_electrical_kernel, generator_steady_state_kernel,
                                     generator_step_kernel, kernel_args_of, machine_from_params,
                                     operating_speed, pullout, settling_time, simulate_constant_speed, speed_of_slip)
from wt_drivetrain.generator.models import full_matrix, reduced_coefficients
from wt_drivetrain.params import ConfigError, load_config

GENERATING = "config/generating.yaml"
DIP = {"generator.events.dip_start": 0.5, "generator.events.dip_duration": 0.3, "generator.events.dip_depth": 0.5}


@pytest.fixture
def paths(paper_yaml):
    return [paper_yaml, paper_yaml.parent / "generating.yaml"]


def args_for(cfg, model):
    return ((0.0 if model == "full" else 1.0),) + kernel_args_of(cfg.generator)[1:]


def ode_torque_after(cfg, model, speed, dt=1e-3):
    """Direct-on-line start from zero flux, run to steady state with the step kernel."""
    t_end = round(max(4.0, settling_time(machine_from_params(cfg.generator), speed, model)), 3)
    st = np.zeros(4)
    tq = simulate_constant_speed(st, 0.0, dt, int(round(t_end / dt)), speed, *args_for(cfg, model))
    e = generator_electrical_kernel(st, t_end, speed, *args_for(cfg, model))
    return tq[-1], e


def test_inductances_and_voltage_convention(paper_yaml):
    m = machine_from_params(load_config(paper_yaml).generator)
    w = 2 * math.pi * 50
    assert m.lm == pytest.approx(0.941 / w) and m.lss == pytest.approx((0.941 + 0.022) / w)
    assert m.lrr == pytest.approx((0.941 + 0.0237) / w)
    assert m.u_supply == pytest.approx(380 * math.sqrt(2 / 3))  # line RMS -> phase peak
    assert machine_from_params(load_config(paper_yaml, {"generator.voltage_kind": "phase_rms"}).generator
                               ).u_supply == pytest.approx(380 * math.sqrt(2))


@pytest.mark.parametrize("model", ["full", "reduced"])
@pytest.mark.parametrize("slip", [-0.05, -0.02, -0.005, 0.0, 0.005, 0.02, 0.05, 1.0, "paper"])
def test_ode_steady_state_matches_equivalent_circuit(paper_yaml, model, slip):
    cfg = load_config(paper_yaml)
    m = machine_from_params(cfg.generator)
    speed = operating_speed(cfg) if slip == "paper" else speed_of_slip(m, slip)
    s = (m.w_supply - m.pole_pairs * speed) / m.w_supply
    ec = equivalent_circuit(m, s)
    t_ode, e = ode_torque_after(cfg, model, speed)
    tol = 1e-9 * abs(pullout(m).torque_motoring)  # for slip 0 (zero torque)
    assert t_ode == pytest.approx(ec.torque, rel=5e-3, abs=tol)
    assert t_ode == pytest.approx(ec.torque, rel=1e-8, abs=tol)  # in fact exact up to round-off
    assert math.hypot(e[2], e[3]) / math.sqrt(2) == pytest.approx(ec.stator_current, rel=1e-6)
    assert e[8] == pytest.approx(ec.active_power, rel=1e-6)
    assert e[9] == pytest.approx(ec.reactive_power, rel=1e-6)


def test_paper_operating_point_motors_and_warns(paper_yaml):
    cfg = load_config(paper_yaml)
    assert operating_speed(cfg) * 30 / math.pi == pytest.approx(18 * 34.654, rel=1e-3)
    with pytest.warns(OperatingPointWarning, match="MOTORS") as rec:
        g = GeneratorComponent(cfg)
    assert any("pull-out" in str(r.message) for r in rec)
    assert g.check.slip == pytest.approx(1 - 623.78 / 1500, abs=1e-3)
    assert g.outputs(0.0, operating_speed(cfg)).torque > 0  # motoring


def test_generating_preset_generates_within_pullout(paths):
    cfg = load_config(paths)
    with warnings.catch_warnings():
        warnings.simplefilter("error", OperatingPointWarning)
        g = GeneratorComponent(cfg)
    out = g.step(0.0, 1e-3, GeneratorInput(speed=operating_speed(cfg)))
    po = pullout(g.machine)
    assert -0.02 < out.slip < 0 and po.slip_generating < out.slip
    assert out.torque < 0 and out.active_power > 0
    assert out.torque == pytest.approx(equivalent_circuit(g.machine, out.slip).torque, rel=1e-9)


def test_pullout_is_the_extremum_of_the_curve(paper_yaml):
    m = machine_from_params(load_config(paper_yaml).generator)
    po = pullout(m)
    s = np.linspace(-0.2, 0.2, 40001)
    t = np.array([equivalent_circuit(m, x).torque for x in s])
    assert t.max() == pytest.approx(po.torque_motoring, rel=1e-6)
    assert t.min() == pytest.approx(po.torque_generating, rel=1e-6)
    assert s[t.argmax()] == pytest.approx(po.slip_motoring, abs=2e-5)
    assert s[t.argmin()] == pytest.approx(po.slip_generating, abs=2e-5)


def _eq20_rhs(cfg, speed):
    m = machine_from_params(cfg.generator)
    ev = cfg.generator.events

    def rhs(t, y):
        u = m.u_supply * ((1 - ev.dip_depth) if ev.dip_start <= t < ev.dip_start + ev.dip_duration else 1.0)
        f = m.f_supply + (ev.frequency_step if t >= ev.frequency_step_time else 0.0)
        a11, a12, a21, a22 = full_matrix(m.rs, m.rr, m.lm, m.lss, m.lrr, 2 * math.pi * f, m.pole_pairs * speed)
        ps, pr = complex(y[0], y[1]), complex(y[2], y[3])
        dps = a11 * ps + a12 * pr + u
        dpr = a21 * ps + a22 * pr
        return [dps.real, dps.imag, dpr.real, dpr.imag]

    return rhs


@pytest.mark.parametrize("dt", [1e-3, 5e-3])
def test_full_step_is_exact_against_independent_integrator(paper_yaml, dt):
    # events off the step grid; 5 ms steps span a tenth of the supply period's several radians
    cfg = load_config(paper_yaml, {"generator.model": "full", "generator.events.dip_start": 0.1234,
                                   "generator.events.dip_duration": 0.0777, "generator.events.dip_depth": 0.7,
                                   "generator.events.frequency_step_time": 0.2468,
                                   "generator.events.frequency_step": -1.5})
    m = machine_from_params(cfg.generator)
    speed = speed_of_slip(m, -0.01)
    st = np.zeros(4)
    generator_steady_state_kernel(st, 0.0, speed, *args_for(cfg, "full"))
    y0 = st.copy()
    n = int(round(0.4 / dt))
    simulate_constant_speed(st, 0.0, dt, n, speed, *args_for(cfg, "full"))
    rhs = _eq20_rhs(cfg, speed)
    y = y0
    bounds = [0.0, 0.1234, 0.1234 + 0.0777, 0.2468, n * dt]
    for a, b in zip(bounds[:-1], bounds[1:]):
        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
    assert np.allclose(st, y, rtol=0, atol=1e-8 * np.abs(y0).max())


def test_reduced_step_is_exact_and_step_size_independent(paper_yaml):
    cfg = load_config(paper_yaml, {"generator.model": "reduced", **DIP})
    m = machine_from_params(cfg.generator)
    speed = speed_of_slip(m, -0.01)
    finals = []
    for dt in (1e-4, 1e-3, 5e-3):
        st = np.zeros(4)
        simulate_constant_speed(st, 0.0, dt, int(round(1.0 / dt)), speed, *args_for(cfg, "reduced"))
        finals.append(st.copy())
    assert np.allclose(finals[0], finals[1], atol=1e-10) and np.allclose(finals[0], finals[2], atol=1e-10)
    # against the closed form of eq. (22) for a constant supply from zero flux
    a, b, g_r, g_u = reduced_coefficients(m.rs, m.rr, m.lm, m.lss, m.lrr, m.w_supply, m.pole_pairs * speed)
    st = np.zeros(4)
    simulate_constant_speed(st, 0.0, 1e-3, 300, speed, *args_for(load_config(paper_yaml), "reduced"))
    eq = -b * m.u_supply / a
    expect = eq * (1 - np.exp(a * 0.3))
    assert complex(st[2], st[3]) == pytest.approx(expect, rel=1e-10)


def _peaks(x, dt, k=3):
    x = (x - x.mean()) * np.hanning(len(x))
    n = 1 << 16
    f = np.fft.rfftfreq(n, dt)
    s = np.abs(np.fft.rfft(x, n))
    idx = [i for i in range(1, len(s) - 1) if s[i] > s[i - 1] and s[i] >= s[i + 1]]
    idx.sort(key=lambda i: -s[i])
    return [f[i] for i in idx[:k]], [s[i] / s[idx[0]] for i in idx[:k]]


def _dip_torque(cfg, model, speed, dt=1e-3, t_end=1.0):
    st = np.zeros(4)
    a = args_for(cfg, model)
    generator_steady_state_kernel(st, 0.0, speed, *a)
    return simulate_constant_speed(st, 0.0, dt, int(round(t_end / dt)), speed, *a)


def test_dip_near_synchronous_oscillates_at_stator_eigenfrequency(paths):
    cfg = load_config(paths, DIP)  # generating preset: 20.61 Hz supply
    m = machine_from_params(cfg.generator)
    speed = operating_speed(cfg)
    tq = _dip_torque(cfg, "full", speed)
    lam = np.linalg.eigvals(np.array(full_matrix(m.rs, m.rr, m.lm, m.lss, m.lrr, m.w_supply,
                                                 m.pole_pairs * speed)).reshape(2, 2))
    f_stator = np.abs(lam.imag).max() / (2 * math.pi)  # the stator (DC-offset) mode, ~ supply frequency
    (f1, *_), _ = _peaks(tq[500:800], 1e-3)
    assert f1 == pytest.approx(f_stator, abs=0.5)
    assert f1 == pytest.approx(m.f_supply, abs=0.5)
    assert tq[500:800].min() < 2 * tq[0]  # the dip's torque swing is large (generating: more negative)
    # the reduced model has no stator transient: no oscillation near the supply frequency
    tr = _dip_torque(cfg, "reduced", speed)[500:800]
    fr, amp = _peaks(tr, 1e-3, k=6)
    assert all(abs(f - m.f_supply) > 3 or a < 0.05 for f, a in zip(fr, amp))


def test_dip_at_paper_speed_shows_stator_rotor_and_beat_frequencies(paper_yaml):
    cfg = load_config(paper_yaml, DIP)
    m = machine_from_params(cfg.generator)
    speed = operating_speed(cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OperatingPointWarning)
        tq = _dip_torque(cfg, "full", speed)
    f_net, f_slip = 50.0, 50.0 - m.pole_pairs * speed / (2 * math.pi)  # 50 Hz, s*f = 29.2 Hz
    found, _ = _peaks(tq[500:800], 1e-3, k=4)
    expected = [f_net, f_slip, f_net - f_slip]  # stator mode, rotor mode, their beat (= p*f_mech)
    for fe in expected:
        assert min(abs(f - fe) for f in found) < 1.0, (fe, found)
    # reduced model: only the rotor mode, at Im(a)/2pi of eq. (22)
    a, *_ = reduced_coefficients(m.rs, m.rr, m.lm, m.lss, m.lrr, m.w_supply, m.pole_pairs * speed)
    (fr, *_), _ = _peaks(_dip_torque(cfg, "reduced", speed)[500:800], 1e-3)
    assert fr == pytest.approx(abs(a.imag) / (2 * math.pi), abs=0.5)


def test_reduced_tracks_full_after_stator_transient(paths):
    cfg = load_config(paths, DIP)
    m = machine_from_params(cfg.generator)
    speed = operating_speed(cfg)
    tf, tr = _dip_torque(cfg, "full", speed, t_end=2.5), _dip_torque(cfg, "reduced", speed, t_end=2.5)
    tpo = abs(pullout(m).torque_generating)
    lam = np.linalg.eigvals(np.array(full_matrix(m.rs, m.rr, m.lm, m.lss, m.lrr, m.w_supply,
                                                 m.pole_pairs * speed)).reshape(2, 2))
    tau = 1 / np.abs(lam.real).min()
    t = np.arange(len(tf)) * 1e-3
    err = np.abs(tf - tr)
    assert err[t < 0.5].max() < 1e-9 * tpo  # identical steady state before the dip
    assert err[(t >= 0.8) & (t < 0.9)].max() > 0.2 * tpo  # the stator transient the reduced model omits
    assert err[t >= 0.8 + 4 * tau].max() < 0.05 * tpo  # ... decays with the stator time constant
    assert err[t >= 0.8 + 10 * tau].max() < 0.005 * tpo
    # slow mechanical speed change: no stator transient excited -> the two agree closely
    outs = {}
    for model in ("full", "reduced"):
        a = args_for(load_config(paths), model)
        st = np.zeros(4)
        s0, s1 = speed_of_slip(m, -0.001), speed_of_slip(m, -0.01)
        generator_steady_state_kernel(st, 0.0, s0, *a)
        outs[model] = np.array([generator_step_kernel(st, k * 1e-3, 1e-3, s0 + (s1 - s0) * min(k / 1000, 1),
                                                      math.nan, *a) for k in range(1500)])
    assert np.abs(outs["full"] - outs["reduced"]).max() < 1e-3 * tpo


def test_component_step_contract_and_steady_start(paths):
    cfg = load_config(paths)
    g = GeneratorComponent(cfg)
    speed = operating_speed(cfg)
    outs = [g.step(k * 1e-3, 1e-3, GeneratorInput(speed)) for k in range(200)]
    assert max(abs(o.torque - outs[0].torque) for o in outs) < 1e-6 * abs(outs[0].torque)  # no transient
    st = g.state.copy()
    t = generator_step_kernel(st, 0.2, 1e-3, speed, math.nan, *g.kernel_args())
    assert t == pytest.approx(g.step(0.2, 1e-3, GeneratorInput(speed)).torque, rel=1e-12)
    assert np.array_equal(st, g.state)


def test_nan_speed_is_rejected(paths):
    g = GeneratorComponent(load_config(paths))
    with pytest.raises(ValueError, match="nan"):
        g.step(0.0, 1e-3, GeneratorInput(float("nan")))
    with pytest.raises(ValueError, match="not finite"):
        generator_step_kernel(g.state, 0.0, 1e-3, math.nan, math.nan, *g.kernel_args())


@pytest.mark.parametrize("key,value,words", [
    ("generator.stator_resistance", -0.001, ["generator.stator_resistance", "-0.001", "ohm", "> 0"]),
    ("generator.rotor_resistance", 0.0, ["generator.rotor_resistance", "0.0", "ohm", "> 0"]),
    ("generator.magnetizing_reactance", 0.0, ["generator.magnetizing_reactance", "ohm", "> 0"]),
    ("generator.stator_leakage_reactance", -1.0, ["generator.stator_leakage_reactance", "-1.0"]),
    ("generator.rotor_leakage_reactance", 0, ["generator.rotor_leakage_reactance", "> 0"]),
    ("generator.pole_pairs", 2.5, ["generator.pole_pairs", "2.5", "integer"]),
    ("generator.pole_pairs", 0, ["generator.pole_pairs", "0", ">= 1"]),
    ("generator.grid_frequency", 0.0, ["generator.grid_frequency", "Hz", "> 0"]),
    ("generator.converter_frequency", -5.0, ["generator.converter_frequency", "-5.0", "Hz"]),
    ("generator.events.frequency_step", -60.0, ["generator.events.frequency_step", "-60.0", "Hz", "> -50"]),
    ("generator.events.dip_depth", 1.5, ["generator.events.dip_depth", "1.5", "<= 1"]),
    ("generator.voltage", float("nan"), ["generator.voltage", "nan", "V"]),
    ("generator.model", "fifth", ["generator.model", "fifth", "full", "reduced"]),
])
def test_bad_generator_input(paper_yaml, key, value, words):
    with pytest.raises(ConfigError) as exc:
        load_config(paper_yaml, {key: value})
    for w in words:
        assert w in str(exc.value), (w, str(exc.value))
