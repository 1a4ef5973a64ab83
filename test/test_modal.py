"""Modal analysis (eq. (24)) against the paper's frequencies, eigen-solution properties, the CLI."""
from __future__ import annotations

import json

import numpy as np
import pytest

from test.conftest import PAPER_YAML
from wt_drivetrain.cli import main
from wt_drivetrain.drivetrain import DOF_NAMES, PAPER_FREQUENCIES_HZ, assemble, modal_analysis
from wt_drivetrain.params import load_config

PAPER = np.sort(np.array([716.19, 435.30, 290.74, 249.40, 187.46, 66.52, 2.51, 0.27]))


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_YAML)


@pytest.fixture(scope="module", params=["paper", "kinematic"])
def solved(request, config):
    m = assemble(config, request.param)
    return m, modal_analysis(m)


def test_paper_frequencies_reproduced(config):
    assert np.allclose(np.sort(PAPER_FREQUENCIES_HZ), PAPER)
    f = modal_analysis(assemble(config, "paper")).frequencies_hz
    err = np.abs(f - PAPER) / PAPER
    assert err.max() < 0.05
    assert (err < 0.01).sum() >= 6


def test_printed_cg2_does_not_reproduce_the_paper(config):
    """Evidence for the Cg2 misprint: with 2.02e9 N/m the errors reach > 50 %."""
    cfg = load_config(PAPER_YAML, {"drivetrain.mesh_stiffness_stage2": 2.02e9})
    f = modal_analysis(assemble(cfg, "paper")).frequencies_hz
    assert (np.abs(f - PAPER) / PAPER).max() > 0.5


def test_kinematic_rigid_body_mode(config):
    m = assemble(config, "kinematic")
    r = modal_analysis(m)
    assert abs(r.frequencies_hz[0]) < 1e-6 and r.rigid_body[0] and r.rigid_body.sum() == 1
    assert np.all(r.frequencies_hz[1:] > 0.1) and len(r) == 8
    v = r.shapes[:, 0]
    np.testing.assert_allclose(v / v[0], m.speed_ratios, rtol=1e-10)
    assert v[-1] / v[0] == pytest.approx(34.654, abs=5e-4)
    for e in m.elements:
        assert abs(e.deflection(v)) < 1e-12 * np.abs(v).max(), e.name
    # the elastic part agrees with a plain (undeflated) generalised eigen-solve
    import scipy.linalg as sla
    w2 = sla.eigh(m.C, m.J, eigvals_only=True)
    np.testing.assert_allclose(r.frequencies_hz[1:], np.sqrt(np.sort(w2)[1:]) / (2 * np.pi), rtol=1e-8)


def test_eigen_solution(solved):
    m, r = solved
    Phi, w = r.shapes, r.omega
    assert np.all(np.diff(r.frequencies_hz) >= 0)
    np.testing.assert_allclose(m.C @ Phi, m.J @ Phi * w ** 2, rtol=0, atol=1e-6 * np.abs(m.C @ Phi).max())
    np.testing.assert_allclose(Phi.T @ m.J @ Phi, np.eye(8), atol=1e-9)
    np.testing.assert_allclose(Phi.T @ m.C @ Phi, np.diag(w ** 2), rtol=1e-8, atol=1e-6 * w.max() ** 2 * 1e-6)


def test_energy_shares(solved):
    m, r = solved
    np.testing.assert_allclose(r.kinetic_energy_share.sum(axis=1), 1.0, rtol=1e-12)
    se = np.array([r.strain_energy_share[e.name] for e in m.elements])   # (n_el, 8)
    elastic = ~r.rigid_body
    np.testing.assert_allclose(se[:, elastic].sum(axis=0), 1.0, rtol=1e-10)
    assert np.all(se[:, elastic] >= 0)
    assert np.all(np.isnan(se[:, r.rigid_body]))
    # strain energy of a mass-normalised mode is w^2/2: rebuild it element by element
    for i in np.flatnonzero(elastic):
        u = sum(e.strain_energy(r.shapes[:, i]) for e in m.elements)
        assert u == pytest.approx(0.5 * r.omega[i] ** 2, rel=1e-9)


def test_mode_physics_paper(config):
    """What the modes are (kinetic-energy owner): 0.27 Hz hub, 2.51 Hz generator, 290.74 Hz planets."""
    m = assemble(config, "paper")
    r = modal_analysis(m)
    owner = [DOF_NAMES[int(np.argmax(k))] for k in r.kinetic_energy_share]
    assert owner[0] == "hub" and owner[1] == "generator" and owner[5] == "planets"
    assert owner[7] == "sun" and owner[6] == "gear3" and owner[3] == "carrier"
    assert r.strain_energy_share["planet_spin"][5] == pytest.approx(1.0)


def test_cli_table(capsys):
    assert main(["modal", str(PAPER_YAML), "--model", "paper"]) == 0
    out = capsys.readouterr().out
    assert "716.19" in out and "716.644" in out and "6 of 8 within 1 %" in out


def test_cli_json_and_plot(capsys, tmp_path):
    png = tmp_path / "modes.png"
    assert main(["modal", str(PAPER_YAML), "--model", "kinematic", "--json", "--plot", str(png)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model"] == "kinematic" and d["dof"] == list(DOF_NAMES)
    assert d["paper_hz"] == sorted(d["paper_hz"]) and d["frequencies_hz"] == sorted(d["frequencies_hz"])
    assert len(d["mode_shapes"]) == 8 and all(len(v) == 8 for v in d["mode_shapes"])
    s0 = np.array(d["mode_shapes"][0])
    assert s0[-1] / s0[0] == pytest.approx(34.654, abs=5e-4)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_cli_model_override_and_set(capsys):
    assert main(["modal", str(PAPER_YAML), "--json", "--set", "drivetrain.model=paper"]) == 0
    assert json.loads(capsys.readouterr().out)["model"] == "paper"
    assert main(["modal", str(PAPER_YAML), "--json", "--set", "drivetrain.mesh_stiffness_stage2=2.02e+9",
                 "--model", "paper"]) == 0
    f = np.array(json.loads(capsys.readouterr().out)["frequencies_hz"])
    assert f.max() == pytest.approx(799.8, abs=0.1)


def test_cli_bad_input(capsys):
    assert main(["modal", str(PAPER_YAML), "--set", "drivetrain.inertia_hub=-1"]) == 2
    assert "drivetrain.inertia_hub" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["modal", str(PAPER_YAML), "--model", "rigid"])
