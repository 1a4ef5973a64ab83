"""Aerodynamics (wt_drivetrain.aero): BEM limits, convergence, robustness, surface, wind, inputs."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from wt_drivetrain.aero import polar as polar_mod
from wt_drivetrain.aero.bem import Blade, BemOptions, solve, solve_blade
from wt_drivetrain.aero.component import AeroComponent, aero_step_kernel, steady_torque
from wt_drivetrain.aero.surface import build_surface
from wt_drivetrain.aero.wind import spectrum_psd, wind_series
from wt_drivetrain.coupling.contract import AeroInput
from wt_drivetrain.params import ConfigError, load_config

CFG = "config/paper.yaml"


@pytest.fixture(scope="module")
def cfg():
    return load_config(CFG)


def _cfg(**over):
    return load_config(CFG, over)


# ---------------------------------------------------------------- analytic limit
def _glauert_a(x):
    """Glauert optimum with wake rotation: x^2 = (1-a)(4a-1)^2/(1-3a), a in (1/4, 1/3) (Manwell eq. 3.92)."""
    from scipy.optimize import brentq

    return brentq(lambda a: (1 - a) * (4 * a - 1) ** 2 / (1 - 3 * a) - x * x, 0.25 + 1e-12, 1 / 3 - 1e-12)


def test_zero_drag_glauert_optimum_rotor():
    """Zero-drag blade designed to Glauert's optimum: BEM induction = theory, a -> 1/3, Cp -> 16/27."""
    alpha = np.linspace(-180, 180, 721)
    pol = polar_mod.polar_from_arrays(alpha, np.pi * np.sin(2 * np.radians(alpha)), np.zeros_like(alpha))
    B, R, rh, lam, a_des = 3, 28.0, 1.5, 10.0, math.radians(5.0)
    cl_des = math.pi * math.sin(2 * a_des)
    edges = np.linspace(rh, R, 201)
    r = 0.5 * (edges[1:] + edges[:-1])
    x = lam * r / R
    phi = 2.0 / 3.0 * np.arctan(1.0 / x)                       # optimum flow angle (Manwell eq. 3.105)
    chord = 8 * np.pi * r / (B * cl_des) * (1 - np.cos(phi))   # optimum chord (eq. 3.106)
    blade = Blade(B, R, rh, r, np.diff(edges), chord, phi - a_des)
    U = 8.0
    opts = BemOptions(n_elements=200, tip_loss=False, hub_loss=False, tolerance=1e-10, max_iterations=2000)
    res = solve_blade(blade, pol, 1.225, U, lam * U / R, 0.0, opts)
    assert res.converged
    a_theory = np.array([_glauert_a(v) for v in x])
    np.testing.assert_allclose(res.elements["a"], a_theory, atol=2e-3)
    np.testing.assert_allclose(res.elements["alpha_deg"], 5.0, atol=0.05)
    assert abs(res.elements["a"][-1] - 1 / 3) < 2e-3
    # Glauert's Cp_max(lambda = 10) = 0.5875 with wake rotation (Manwell Table 3.2: 0.589 incl. the hub part)
    assert 0.57 < res.cp < 16 / 27


# ---------------------------------------------------------------- paper operating point
def test_paper_operating_point_is_sane(cfg):
    res = solve(cfg)
    assert res.converged and res.n_failed == 0
    assert res.tsr == pytest.approx(18 * math.pi / 30 * 28 / 6)
    assert 0.35 < res.cp < 16 / 27
    assert res.power_w == pytest.approx(res.torque_nm * 18 * math.pi / 30)
    el = res.elements
    # Table I twist convention: 10 deg at the root, 0 at the tip; alpha = phi - (pitch + beta)  (eq. 8)
    np.testing.assert_allclose(el["alpha_deg"], el["phi_deg"] - (2.0 + el["twist_deg"]), atol=1e-9)
    assert el["twist_deg"][0] > 9.5 and el["twist_deg"][-1] < 0.5
    # totals are the span integrals of the distributions (eqs. 13-14)
    assert res.torque_nm == pytest.approx(np.sum(el["dtorque_dr_nm_m"] * el["dr_m"]))
    assert res.thrust_n == pytest.approx(np.sum(el["dthrust_dr_n_m"] * el["dr_m"]))
    assert solve(cfg, tip_loss=False, hub_loss=False).torque_nm > res.torque_nm
    assert steady_torque(cfg) == pytest.approx(res.torque_nm)


def test_element_count_convergence(cfg):
    q = np.array([solve(cfg, n_elements=n).torque_nm for n in (10, 20, 40, 80, 160)])
    err = np.abs(q[:-1] - q[-1])
    assert np.all(np.diff(err) < 0)
    assert err[-1] / q[-1] < 5e-4 and err[2] / q[-1] < 2e-3   # 40 elements: 0.1 %, 30 (default) ~0.2 %
    # midpoint rule: error ~ 1/n^2 - halving dr divides the error by ~4
    assert 2.5 < err[1] / err[2] < 6


# ---------------------------------------------------------------- robustness
def test_no_nan_or_inf_over_tsr_pitch_grid(cfg):
    tsr = np.linspace(0.0, 20.0, 41)
    pitch = np.linspace(-10.0, 90.0, 51)
    s = build_surface(cfg, tsr=tsr, pitch_deg=pitch)
    for tab in (s.cp, s.cq, s.ct):
        assert np.all(np.isfinite(tab))
    assert s.n_failed.sum() == 0          # with the bracketed fallback, every element converges
    assert np.all(s.cp[0] == 0.0)         # lambda = 0: no power ...
    assert np.all(np.abs(s.cq[0, pitch < 30]) > 0)   # ... but a start-up torque
    for wind, rpm, pitch_ in [(0.5, 0.0, 0.0), (25.0, 0.0, 90.0), (3.0, 40.0, -10.0), (30.0, 5.0, 45.0)]:
        r = solve(cfg, wind, rpm, pitch_)
        vals = [r.torque_nm, r.thrust_n, r.cp, r.ct] + [v for k, v in r.elements.items()]
        assert all(np.all(np.isfinite(v)) for v in vals)


def test_nonconverged_elements_are_reported(cfg):
    r = solve(cfg, max_iterations=2, fallback=False)
    assert not r.converged and r.n_failed > 0
    assert np.all(r.elements["status"][r.elements["iterations"] >= 2] == 2)
    r2 = solve(cfg, max_iterations=2, fallback=True)
    assert r2.converged and r2.n_fallback > 0
    # the bracketed fallback lands on the same BEM solution as the fixed point
    assert r2.torque_nm == pytest.approx(solve(cfg).torque_nm, rel=1e-4)


def test_buhl_correction_only_above_a_04(cfg):
    hi = dict(wind=4.0, rpm=30.0, pitch=-4.0)   # heavily loaded: a > 0.4 on part of the blade
    rb = solve(cfg, **hi)
    rn = solve(cfg, high_induction="none", **hi)
    assert rb.elements["a"].max() > 0.4
    low = rb.elements["a"] < 0.38
    np.testing.assert_allclose(rb.elements["a"][low], rn.elements["a"][low], atol=5e-3)
    assert np.all(rb.elements["a"] < 1.0)          # Buhl: no a >= 1 (momentum theory breaks down there)


# ---------------------------------------------------------------- fast path
def test_surface_matches_direct_solve(cfg):
    s = build_surface(cfg)
    rng = np.random.default_rng(3)
    lam, pitch = rng.uniform(1, 14, 60), rng.uniform(-5, 30, 60)
    U, R = 6.0, cfg.rotor.radius
    for l, p in zip(lam, pitch):
        d = solve(cfg, U, l * U / R * 30 / math.pi, p)
        cp, cq, ct = s.lookup(l, p)
        assert abs(cp - d.cp) < 0.006 and abs(ct - d.ct) < 0.006     # stated in docs/aero.md
        if d.cp > 0.2:
            assert cq == pytest.approx(d.cq, rel=0.005)


def test_component_step_steady_paper_case(cfg):
    comp = AeroComponent(cfg)
    omega = 18 * math.pi / 30
    d = solve(cfg)
    outs = [comp.step(t, 1e-3, AeroInput(omega, az, 2.0)) for t, az in [(0.0, 0.0), (5.0, 1.0), (29.0, 2.5)]]
    for o in outs:
        assert o.torque == pytest.approx(d.torque_nm, rel=1e-4)      # on a grid node of the surface
        assert o.thrust == pytest.approx(d.thrust_n, rel=1e-4)
        assert o.wind_speed == 6.0 and o.tsr == pytest.approx(d.tsr) and o.cp == pytest.approx(d.cp, rel=1e-4)
    direct = AeroComponent(load_config(CFG, {"aero.use_surface": False}))
    assert direct.step(0.0, 1e-3, AeroInput(omega, 0.0, 2.0)).torque == pytest.approx(d.torque_nm, rel=1e-9)
    k = aero_step_kernel(0.0, omega, 0.0, 2.0, *comp.kernel_args())
    assert k[0] == outs[0].torque and k[2] == 6.0


def test_shear_and_tower_shadow_give_3p_ripple():
    cfg = _cfg(**{"wind.shear_exponent": 0.2, "wind.tower_shadow": True})
    comp = AeroComponent(cfg)
    args = comp.kernel_args()
    omega = 18 * math.pi / 30
    az = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    q = np.array([aero_step_kernel(0.0, omega, a, 2.0, *args)[0] for a in az])
    spec = np.abs(np.fft.rfft(q - q.mean()))
    assert np.argmax(spec[1:]) + 1 == 3                 # dominant harmonic: 3P
    assert np.all(spec[[1, 2, 4, 5]] < 1e-6 * spec[3])  # identical blades: only multiples of 3P
    assert 0.005 < (q.max() - q.min()) / q.mean() < 0.3
    flat = AeroComponent(_cfg())
    q0 = [aero_step_kernel(0.0, omega, a, 2.0, *flat.kernel_args())[0] for a in az[:10]]
    assert np.ptp(q0) == 0.0                            # paper case: no ripple


# ---------------------------------------------------------------- wind
def test_step_and_ramp():
    w = wind_series(_cfg(**{"wind.kind": "step", "wind.change_time": 10.0, "wind.change": 2.0}))
    assert w(9.0) == 6.0 and w(10.0) == 8.0 and w(100.0) == 8.0
    w = wind_series(_cfg(**{"wind.kind": "ramp", "wind.change_time": 10.0, "wind.change": -2.0,
                            "wind.ramp_duration": 4.0}))
    np.testing.assert_allclose(w([0.0, 10.0, 12.0, 14.0, 20.0]), [6, 6, 5, 4, 4])


def test_iec_extreme_operating_gust_shape():
    T = 10.5
    cfg = _cfg(**{"wind.kind": "gust", "wind.gust_start": 5.0, "wind.gust_period": T, "wind.sample_step": 0.01,
                  "wind.turbine_class": "III", "wind.turbulence_class": "A", "wind.hub_height": 50.0})
    w = wind_series(cfg)
    # IEC 61400-1 ed.3 eq. 16 by hand: V = 6, V_ref 37.5, I_ref 0.16, Lambda_1 = 0.7*50 = 35, D = 56
    sigma1 = 0.16 * (0.75 * 6 + 5.6)
    vg = min(1.35 * (0.8 * 1.4 * 37.5 - 6), 3.3 * sigma1 / (1 + 0.1 * 56 / 35))
    tau = np.linspace(0, T, 1051)
    expected = 6 - 0.37 * vg * np.sin(3 * np.pi * tau / T) * (1 - np.cos(2 * np.pi * tau / T))
    np.testing.assert_allclose(w(5.0 + tau), expected, atol=1e-9)
    assert w(4.0) == 6.0 and w(5.0 + T + 1) == 6.0
    assert w(5.0 + T / 2) == pytest.approx(6 + 0.74 * vg)        # peak at mid-gust
    s = np.linspace(0, T / 2, 200)
    np.testing.assert_allclose(w(5.0 + T / 2 - s), w(5.0 + T / 2 + s), atol=1e-9)   # symmetric about T/2
    assert w(5.0 + tau).min() < 6.0 - 0.2 * vg                       # the dips before and after the peak


@pytest.mark.parametrize("spectrum", ["kaimal", "von_karman"])
def test_turbulence_statistics(spectrum):
    from scipy.signal import welch

    cfg = _cfg(**{"wind.kind": "turbulent", "wind.spectrum": spectrum, "wind.turbulence_intensity": 0.15,
                  "wind.seed": 7, "wind.sample_step": 0.05, "simulation.duration": 3600.0})
    w = wind_series(cfg)
    u = w.u
    assert u.mean() == pytest.approx(6.0, abs=1e-9)
    assert u.std() == pytest.approx(0.15 * 6.0, rel=1e-6)
    assert not np.array_equal(u, wind_series(load_config(CFG, {**{"wind.kind": "turbulent", "wind.seed": 8,
                                                                  "simulation.duration": 3600.0}})).u[: u.size])
    f, p = welch(u - u.mean(), fs=1 / 0.05, nperseg=4096)
    from wt_drivetrain.aero.wind import length_scale

    L = length_scale(cfg.wind)
    band = (f > 0.05) & (f < 5.0)
    ratio = p[band] / spectrum_psd(f[band], 6.0, 0.9, L, spectrum)
    assert np.median(ratio) == pytest.approx(1.0, rel=0.15)
    hi = (f > 0.5) & (f < 5.0)
    slope = np.polyfit(np.log(f[hi]), np.log(p[hi]), 1)[0]
    assert slope == pytest.approx(-5 / 3, abs=0.1)
    same = wind_series(cfg).u
    assert np.array_equal(u, same)   # seeded: reproducible


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("key,value,needle", [
    ("rotor.root_chord", -1.0, "rotor.root_chord = -1.0 m"),
    ("rotor.tip_chord", 0.0, "rotor.tip_chord = 0.0 m"),
    ("rotor.diameter", -56.0, "rotor.diameter = -56.0 m"),
    ("rotor.hub_radius", 30.0, "rotor.hub_radius = 30.0 m"),
    ("rotor.air_density", 0.0, "rotor.air_density = 0.0 kg/m^3"),
    ("aero.relaxation", 0.0, "aero.relaxation = 0.0"),
    ("wind.kind", "hurricane", "wind.kind = 'hurricane'"),
])
def test_bad_config_values(key, value, needle):
    with pytest.raises(ConfigError, match="paper.yaml") as ei:
        load_config(CFG, {key: value})
    assert needle in str(ei.value)


def test_missing_chord():
    with pytest.raises(ConfigError, match="missing key rotor.root_chord"):
        from wt_drivetrain.params import config_from_mapping
        import yaml

        doc = yaml.safe_load(open(CFG))["/**"]["ros__parameters"]
        del doc["rotor"]["root_chord"]
        config_from_mapping(doc)


GOOD = "# test polar\nalpha_deg,cl,cd\n-180,0,0.021\n-10,-0.5,0.01\n0,0.4,0.006\n10,1.4,0.01\n180,0,0.02\n"


@pytest.mark.parametrize("text,needle", [
    (GOOD.replace("10,1.4", "-20,1.4"), ":6: column 1 (alpha_deg) = -20 deg: not increasing"),
    (GOOD.replace("0,0.4,0.006", "0,nan,0.006"), ":5: column 2 (cl) = 'nan': must be finite"),
    (GOOD.replace("0,0.4,0.006", "0,0.4,abc"), ":5: column 3 (cd) = 'abc': not a number"),
    (GOOD.replace("alpha_deg,cl,cd", "alpha,cl,cd"), ":2: header 'alpha,cl,cd' lacks column(s) alpha_deg"),
    (GOOD.replace("10,1.4,0.01", "10,1.4"), ":6: 2 values, expected 3"),
    (GOOD.replace("180,0,0.02\n", ""), "must cover -180..180 deg"),
])
def test_bad_polar_files(tmp_path, text, needle):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ConfigError) as ei:
        polar_mod.load_polar(p)
    assert str(p) in str(ei.value) and needle in str(ei.value)


def test_custom_polar_via_config(tmp_path):
    p = tmp_path / "mine.csv"
    p.write_text(GOOD)
    cfg = _cfg(**{"rotor.airfoil": str(p)})
    assert polar_mod.polar_for(cfg.rotor).source == str(p)
    assert math.isfinite(solve(cfg).torque_nm)
    with pytest.raises(ConfigError, match="rotor.airfoil = 'nope.csv'"):
        solve(_cfg(**{"rotor.airfoil": "nope.csv"}))


def test_shipped_polar_header_and_smoothness():
    pol = polar_mod.load_polar(polar_mod.DATA_DIR / "naca4412.csv")
    head = " ".join(pol.header)
    assert "NeuralFoil" in head and "Re = 4.1e+06" in head and "Viterna" in head
    a = np.radians(np.linspace(-180, 180, 20001))
    cl, cd = pol(a)
    assert np.all(np.isfinite(cl)) and np.all(cd >= 0)
    assert np.max(np.abs(np.diff(cl))) < 0.01            # no jumps (0.018 deg steps)
    cl0, _ = pol(np.radians([0.0, 360.0, -360.0]))
    assert cl0[0] == pytest.approx(cl0[1]) == pytest.approx(cl0[2])
    # NACA 4412 attached flow: lift slope ~ 2 pi * 0.95 /rad, zero-lift angle ~ -4 deg (Abbott & von Doenhoff)
    c = pol(np.radians([-2.0, 6.0]))[0]
    assert (c[1] - c[0]) / math.radians(8.0) == pytest.approx(2 * math.pi, rel=0.12)
    assert -4.8 < math.degrees(-pol(0.0)[0] / ((c[1] - c[0]) / math.radians(8.0))) < -3.3


def test_cli_json(capsys):
    import json

    from wt_drivetrain.cli import main

    assert main(["aero", CFG, "--wind", "6", "--rpm", "18", "--pitch", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("torque_nm", "thrust_n", "power_w", "cp", "ct", "tsr", "converged", "elements"):
        assert k in out
    assert len(out["elements"]) == 30 and "dtorque_dr_nm_m" in out["elements"][0]
    assert main(["aero", CFG, "--no-tip-loss", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["torque_nm"] > out["torque_nm"]
    assert main(["aero", CFG, "--wind", "-1"]) == 2
