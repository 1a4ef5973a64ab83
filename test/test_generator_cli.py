"""``wt-drivetrain generator`` command."""
from __future__ import annotations

import json

import pytest

from wt_drivetrain.cli import main

KEYS = {"torque_nm", "slip", "stator_current_a", "power_w", "reactive_power_var", "pullout_torque_nm", "pullout_slip"}


def test_json_paper_preset_warns_motoring(paper_yaml, capsys):
    assert main(["generator", str(paper_yaml), "--json"]) == 0
    cap = capsys.readouterr()
    r = json.loads(cap.out)
    assert KEYS <= set(r)
    assert r["rpm"] == pytest.approx(18 * 34.654, rel=1e-3) and r["slip"] == pytest.approx(0.584, abs=1e-3)
    assert r["torque_nm"] > 0 and "MOTORS" in cap.err and "pull-out" in cap.err
    for m in ("full", "reduced"):
        assert r["ode"][m]["torque_nm"] == pytest.approx(r["torque_nm"], rel=5e-3)


def test_json_generating_preset_and_rpm(paper_yaml, capsys):
    gen = str(paper_yaml.parent / "generating.yaml")
    assert main(["generator", str(paper_yaml), gen, "--json"]) == 0
    cap = capsys.readouterr()
    r = json.loads(cap.out)
    assert r["torque_nm"] < 0 and r["power_w"] > 0 and r["pullout_slip"] < r["slip"] < 0 and cap.err == ""
    assert main(["generator", str(paper_yaml), "--rpm", "1510", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["slip"] == pytest.approx((1500 - 1510) / 1500) and r["torque_nm"] < 0
    assert r["pullout_torque_nm"] < 0 and r["ode"]["full"]["torque_nm"] == pytest.approx(r["torque_nm"], rel=5e-3)


def test_plots_and_bad_input(paper_yaml, tmp_path, capsys):
    gen = str(paper_yaml.parent / "generating.yaml")
    c, t = tmp_path / "c.png", tmp_path / "t.png"
    assert main(["generator", str(paper_yaml), gen, "--curve", str(c), "--transient", str(t),
                 "--event", "dol", "--duration", "0.3"]) == 0
    assert c.stat().st_size > 1000 and t.stat().st_size > 1000
    assert main(["generator", str(paper_yaml), "--rpm", "nan"]) == 2
    assert "--rpm" in capsys.readouterr().err
    assert main(["generator", str(paper_yaml), "--set", "generator.rotor_resistance=-1"]) == 2
    assert "generator.rotor_resistance = -1" in capsys.readouterr().err
