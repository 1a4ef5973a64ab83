"""Configuration loading: the paper's tables, and every class of bad input."""
from __future__ import annotations

import math

import pytest
import yaml

from test.conftest import PAPER_YAML
from wt_drivetrain.params import ConfigError, config_from_ros_parameters, flatten, load_config, to_mapping


def test_paper_tables_loaded(paper_yaml):
    c = load_config(paper_yaml)
    assert c.rotor.n_blades == 3 and c.rotor.diameter == 56.0
    assert c.drivetrain.inertia_hub == 4.18e6
    # Table II prints Cg2 = 2.02e9 N/m; the config uses 2.02e8 (docs/drivetrain.md gives the evidence)
    assert c.drivetrain.mesh_stiffness_stage2 == 2.02e8
    assert c.generator.pole_pairs == 2 and c.generator.voltage == 380.0
    # Table II quotes the gear ratio 34.654; it must follow from the radii with the ring fixed.
    assert c.drivetrain.gear_ratio == pytest.approx(34.654, abs=5e-4)
    assert c.drivetrain.radius_ring == pytest.approx(0.430)


def _write(tmp_path, mutate):
    doc = yaml.safe_load(PAPER_YAML.read_text())
    mutate(doc["/**"]["ros__parameters"])
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


@pytest.mark.parametrize(
    "mutate, words",
    [
        (lambda d: d["drivetrain"].pop("inertia_sun"), ["missing key drivetrain.inertia_sun", "kg*m^2"]),
        (lambda d: d["drivetrain"].update(inertia_snu=1.0), ["unknown key drivetrain.inertia_snu", "typo"]),
        (lambda d: d["drivetrain"].update(stiffness_lss="stiff"), ["drivetrain.stiffness_lss", "'stiff'", "number"]),
        (lambda d: d["drivetrain"].update(inertia_hub=-4.0), ["drivetrain.inertia_hub", "-4.0", "kg*m^2", "> 0"]),
        (lambda d: d["drivetrain"].update(stiffness_internal=0.0), ["drivetrain.stiffness_internal", "N*m/rad", "> 0"]),
        (lambda d: d["drivetrain"].update(radius_sun=-0.1), ["drivetrain.radius_sun", "m", "> 0"]),
        (lambda d: d["drivetrain"].update(model="exact"), ["drivetrain.model", "'exact'", "'paper'", "'kinematic'"]),
        (lambda d: d["generator"].update(pole_pairs=2.5), ["generator.pole_pairs", "2.5", "integer"]),
        (lambda d: d["generator"].update(pole_pairs=True), ["generator.pole_pairs", "True"]),
        (lambda d: d["rotor"].update(diameter=float("nan")), ["rotor.diameter", "nan"]),
        (lambda d: d["rotor"].update(hub_radius=30.0), ["rotor.hub_radius", "30.0", "diameter/2"]),
        (lambda d: d.update(rotr={}), ["unknown key rotr"]),
    ],
)
def test_bad_config_names_key_value_unit_range(tmp_path, mutate, words):
    with pytest.raises(ConfigError) as err:
        load_config(_write(tmp_path, mutate))
    msg = str(err.value)
    assert "bad.yaml" in msg
    for w in words:
        assert w in msg, (w, msg)


def test_not_a_parameter_file(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text("rotor: {n_blades: 3}\n")
    with pytest.raises(ConfigError, match="ros__parameters"):
        load_config(p)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.yaml")
    p.write_text("/**: {ros__parameters: [\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)


def test_overrides_and_ros_parameter_roundtrip(paper_yaml):
    c = load_config(paper_yaml, {"drivetrain.model": "paper", "simulation.step": 5e-4})
    assert c.drivetrain.model == "paper" and c.simulation.step == 5e-4
    # A node receives the same keys as dotted ROS parameter names; regrouping gives the same config.
    flat = flatten(to_mapping(c))
    assert "drivetrain.inertia_hub" in flat
    assert config_from_ros_parameters({**flat, "use_sim_time": True}) == c
    assert all(not (isinstance(v, float) and math.isnan(v)) for v in flat.values())


def test_overlay_files_override_in_order(tmp_path, paper_yaml):
    overlay = tmp_path / "overlay.yaml"
    overlay.write_text("/**:\n  ros__parameters:\n    generator: {pole_pairs: 5}\n    simulation: {step: 0.002}\n")
    c = load_config([paper_yaml, overlay])
    assert c.generator.pole_pairs == 5 and c.simulation.step == 0.002
    assert c.generator.voltage == 380.0  # untouched keys keep the base file's value
    overlay.write_text("/**:\n  ros__parameters:\n    generator: {pole_pairs: 0}\n")
    with pytest.raises(ConfigError, match=r"overlay.yaml.*generator.pole_pairs = 0"):
        load_config([paper_yaml, overlay])
