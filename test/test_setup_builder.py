"""The ROS-free set-up builders (wt_drivetrain.setup_builder) give each node what coupling.solver.Simulation
gives it, bit for bit, for both drive-train variants and both generator starts; the gate's prepared set-up is
taken only for the very config the node got."""
import dataclasses
import warnings

import numpy as np
import pytest

from wt_drivetrain import setup_builder as sb
from wt_drivetrain.coupling.solver import Simulation
from wt_drivetrain.params import load_config

from test.conftest import PAPER_YAML


def _bits(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all(a.view(np.int64) == b.view(np.int64)))


def _variant(cfg, model, start):
    return dataclasses.replace(cfg, drivetrain=dataclasses.replace(cfg.drivetrain, model=model),
                               simulation=dataclasses.replace(cfg.simulation, generator_start=start))


@pytest.mark.parametrize("model", ["kinematic", "paper"])
@pytest.mark.parametrize("start", ["steady", "zero_flux"])
def test_builders_equal_simulation_bit_for_bit(model, start):
    base = load_config([PAPER_YAML], {"simulation.duration": 0.5})
    cfg = _variant(base, model, start)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = Simulation(cfg)
        d = sb.drivetrain_setup(cfg)
        g = sb.generator_setup(cfg)
    assert _bits(d.drivetrain.state, sim.drivetrain.state)
    assert _bits(d.drivetrain.torque_history, sim.drivetrain.torque_history)
    assert d.ref_speed == sim.ref_speed and _bits(d.ratios, sim.ratios)
    assert _bits(g.generator.state, sim.generator.state)
    # and a run from the builders' states equals the solver's (the drive train's step is deterministic)
    from wt_drivetrain.contract import DrivetrainInput

    for k in range(5):
        sim.drivetrain.step(k * cfg.simulation.step, cfg.simulation.step, DrivetrainInput(1e4, -50.0))
        d.drivetrain.step(k * cfg.simulation.step, cfg.simulation.step, DrivetrainInput(1e4, -50.0))
    assert _bits(d.drivetrain.state, sim.drivetrain.state)


def test_take_uses_the_prepared_setup_only_for_the_same_config(tmp_path):
    argv = ["--ros-args", "--params-file", str(PAPER_YAML)]
    built = []

    def build(config):
        built.append(config.simulation.duration)
        return object()

    assert sb.prepare("unit", argv, build)
    prepared = sb._PREPARED["unit"][1]
    same = load_config([PAPER_YAML])
    assert sb.take("unit", same, build) is prepared and len(built) == 1
    # taken once: a second node build builds again
    assert sb.take("unit", same, build) is not prepared and len(built) == 2
    assert sb.prepare("unit", argv, build)
    other = load_config([PAPER_YAML], {"simulation.duration": 2.0})
    assert sb.take("unit", other, build) is not prepared and built[-1] == 2.0


def test_prepare_never_raises_on_a_bad_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    drivetrain: {inertia_hub: -1.0}\n")
    assert sb.prepare("unit2", ["--ros-args", "--params-file", str(bad)], lambda c: object()) is False
    assert sb.prepare("unit2", ["--ros-args", "--params-file", str(tmp_path / "missing.yaml")],
                      lambda c: object()) is False
    assert "unit2" not in sb._PREPARED
