"""Issue 8 (ROS-free): pitch actuator, converter torque mode, tuning, reference + ROSCO closed loops."""
from __future__ import annotations

import ast
import importlib.util
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from wt_drivetrain.control.actuator import pitch_actuator_args, pitch_actuator_kernel
from wt_drivetrain.coupling.contract import ControllerOutput
from wt_drivetrain.coupling.controlled import ControlledSimulation, run_controlled
from wt_drivetrain.generator.component import GeneratorComponent
from wt_drivetrain.generator.models import generator_electrical_kernel, generator_step_kernel
from wt_drivetrain.params import ConfigError, PitchActuatorParams, load_config

ROOT = Path(__file__).resolve().parents[1]
PAPER, CONTROLLED = ROOT / "config/paper.yaml", ROOT / "config/controlled.yaml"
RPM = math.pi / 30
W_RATED = 24 * RPM


def cfg(**over):
    return load_config([PAPER, CONTROLLED], over)


@pytest.fixture(scope="module")
def reference_run():
    return run_controlled(cfg())


# ---------------------------------------------------------------- pitch actuator
def test_actuator_first_order_exact_and_second_order_matches_expm():
    a = pitch_actuator_args(PitchActuatorParams(order=1, time_constant=0.2, rate_limit=100.0))
    st = np.array([0.0, 0.0])
    for _ in range(100):
        pitch_actuator_kernel(st, 1.0, 1e-3, *a)
    assert st[0] == pytest.approx(1.0 - math.exp(-0.1 / 0.2), abs=1e-12)
    for zeta in (0.3, 1.0, 2.0):
        a = pitch_actuator_args(PitchActuatorParams(order=2, natural_frequency=6.0, damping=zeta, rate_limit=100.0))
        st = np.array([0.0, 0.0])
        held = [pitch_actuator_kernel(st, 2.0, 1e-3, *a) for _ in range(300)]
        A = np.array([[0, 1], [-36.0, -12.0 * zeta]])
        e = expm(A * 0.3) @ np.array([-2.0, 0.0])
        assert st[0] == pytest.approx(2.0 + e[0], abs=1e-9) and st[1] == pytest.approx(e[1], abs=1e-8)
        assert held[0] == 0.0  # output is the state at t (held over the step)


def test_actuator_rate_and_angle_limits():
    p = PitchActuatorParams(order=2, natural_frequency=30.0, damping=0.7, rate_limit=8.0, min_angle=0.0, max_angle=20.0)
    a = pitch_actuator_args(p)
    st = np.array([0.0, 0.0])
    out = np.array([pitch_actuator_kernel(st, 90.0, 1e-3, *a) for _ in range(4000)])
    assert np.max(np.diff(out)) <= 8.0 * 1e-3 + 1e-12
    assert out.max() <= 20.0 and st[0] == 20.0 and st[1] == 0.0
    assert out[1000] == pytest.approx(8.0, abs=0.05)  # 1 s at the rate limit
    for _ in range(4000):
        pitch_actuator_kernel(st, -30.0, 1e-3, *a)
    assert st[0] == 0.0


# ---------------------------------------------------------------- converter torque mode
def test_converter_torque_lag_limits_and_hold():
    c = cfg()
    g = GeneratorComponent(c, initial_speed=80.0, warn=False)
    args = g.kernel_args()
    assert args[0] == 2.0
    tau = c.generator.converter.time_constant
    g.set_torque(1000.0, 80.0)
    assert g.state[0] == -1000.0
    held = [generator_step_kernel(g.state, k * 1e-3, 1e-3, 80.0, 5000.0, *args) for k in range(50)]
    assert held[0] == -1000.0  # torque at t, + motoring: braking gives a negative torque
    assert -g.state[0] == pytest.approx(5000.0 - 4000.0 * math.exp(-0.05 / tau), rel=1e-12)
    for k in range(500):  # NaN holds the last command
        generator_step_kernel(g.state, k * 1e-3, 1e-3, 80.0, math.nan, *args)
    assert -g.state[0] == pytest.approx(5000.0, rel=1e-9)
    for k in range(500):  # torque limit, then power limit 800 kW / 100 rad/s = 8000 N*m
        generator_step_kernel(g.state, k * 1e-3, 1e-3, 80.0, 1e6, *args)
    assert -g.state[0] == pytest.approx(c.generator.converter.max_torque, rel=1e-9)
    for k in range(500):
        generator_step_kernel(g.state, k * 1e-3, 1e-3, 100.0, 1e6, *args)
    assert -g.state[0] == pytest.approx(8000.0, rel=1e-9)
    e = generator_electrical_kernel(g.state, 0.0, 100.0, *args)
    assert e[8] == pytest.approx(0.95 * -g.state[0] * 100.0, rel=1e-12)


def test_grid_modes_unchanged_by_converter_arguments():
    c = load_config([PAPER, ROOT / "config/generating.yaml"])
    g = GeneratorComponent(c, warn=False)
    s1, s2 = g.state.copy(), g.state.copy()
    a = g.kernel_args()
    t1 = generator_step_kernel(s1, 0.0, 1e-3, 65.0, 3000.0, *a)
    t2 = generator_step_kernel(s2, 0.0, 1e-3, 65.0, math.nan, *a[:15])
    assert t1 == t2 and np.array_equal(s1, s2)


# ---------------------------------------------------------------- tuning
def test_reference_tuning_from_cp_surface():
    from wt_drivetrain.control.tuning import reference_tuning

    c = cfg()
    t = reference_tuning(c)
    R, G = 28.0, c.drivetrain.gear_ratio
    assert t.k == pytest.approx(0.5 * 1.225 * math.pi * R ** 5 * t.cp_max / (t.tsr_opt ** 3 * G ** 3), rel=1e-12)
    assert 0.45 < t.cp_max < 0.55 and 6.5 < t.tsr_opt < 8.0
    assert t.rated_torque == pytest.approx(660e3 / 0.95 / (W_RATED * G), rel=1e-12)
    assert np.all(t.kp_table > 0) and np.all(t.ki_table > 0) and np.all(np.diff(t.kp_table) < 0)
    assert 9.0 < t.v_rated < 10.5


def test_bad_controller_params():
    with pytest.raises(ConfigError, match="min_pitch"):
        cfg(**{"controller.min_pitch": 50.0})
    with pytest.raises(ConfigError, match="kind"):
        cfg(**{"controller.kind": "pid"})
    with pytest.raises(ConfigError, match="period"):
        ControlledSimulation(cfg(**{"controller.period": 0.0105}), duration=1.0)
    with pytest.raises(ConfigError, match="rated_power"):
        ControlledSimulation(cfg(**{"controller.rated_power": 2e6}), duration=1.0)
    with pytest.raises(ConfigError, match="pitch_actuator.min_angle"):
        cfg(**{"pitch_actuator.min_angle": 30.0, "pitch_actuator.max_angle": 20.0})
    with pytest.raises(ConfigError, match="converter_torque"):
        ControlledSimulation(cfg(**{"generator.supply": "converter"}), duration=1.0)


# ---------------------------------------------------------------- closed loop
def test_reference_step_regulates_rated_speed(reference_run):
    r = reference_run
    pre = r.t < 4.9  # the step rises over one wind sample (50 ms) before 5 s
    assert np.ptp(r.rotor_speed[pre]) < 1e-9 * W_RATED  # steady below-rated start, no transient
    assert r.rotor_speed[0] < 0.9 * W_RATED
    ts = r.settling_time(W_RATED, 0.05, after=5.0)
    assert ts <= 10.0  # documented: 6.96 s (6.95 s without the damping filter)
    late = r.t > 30.0
    assert np.max(np.abs(r.rotor_speed[late] / W_RATED - 1)) < 0.005
    c = r.config
    assert r.pitch.min() >= c.controller.min_pitch - 1e-9 and r.pitch.max() <= c.controller.max_pitch
    assert np.max(np.abs(np.diff(r.pitch))) <= c.pitch_actuator.rate_limit * 1e-3 + 1e-9
    assert 8.0 < r.pitch[-1] < 25.0
    assert r.electrical_power[late].mean() == pytest.approx(660e3, rel=0.01)
    assert sum(r.diagnostics.values()) == 0


def test_deterministic():
    c = cfg(**{"simulation.duration": 12.0})
    a, b = run_controlled(c), run_controlled(c)
    for f in ("rotor_speed", "generator_speed", "pitch", "generator_torque", "aero_torque", "pitch_command"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


class _Bad:
    """Wraps the reference controller and corrupts some of its commands."""

    name = "bad"

    def __init__(self, inner):
        self.inner, self.n = inner, 0

    def reset(self, m):
        self.inner.reset(m)

    def update(self, m):
        out = self.inner.update(m)
        self.n += 1
        if self.n % 50 == 0:
            return ControllerOutput(math.nan, math.inf)
        if self.n % 50 == 25:
            return ControllerOutput(400.0, -5.0)
        return out


def test_bad_commands_rejected_and_counted():
    from wt_drivetrain.control.reference import ReferenceController

    c = cfg(**{"simulation.duration": 10.0})
    r = run_controlled(c, controller=_Bad(ReferenceController(c)))
    d = r.diagnostics
    assert d["nonfinite_pitch"] == d["nonfinite_torque"] == 20
    assert d["pitch_clamped"] == d["torque_clamped"] == 20
    assert np.all(np.isfinite(r.pitch_command)) and r.pitch_command.max() <= c.pitch_actuator.max_angle
    assert r.torque_command.min() >= 0.0 and np.all(np.isfinite(r.rotor_speed))
    assert any("not finite" in m for m in r.messages) and any("clamped" in m for m in r.messages)


def test_damping_filter_adds_drivetrain_damping():
    base = cfg(**{"simulation.duration": 12.0, "controller.damping_filter": False})
    damped = cfg(**{"simulation.duration": 12.0, "controller.damping_filter": True,
                    "controller.damping_filter_gain": 300.0})
    a, b = run_controlled(base), run_controlled(damped)
    sel = (a.t > 5.0) & (a.t < 12.0)

    def band(x):  # 1.83 Hz content of the HSS torque
        f = np.fft.rfftfreq(sel.sum(), 1e-3)
        s = np.abs(np.fft.rfft(x[sel] - x[sel].mean()))
        return s[(f > 1.5) & (f < 2.2)].sum()

    assert band(b.hss_torque) < 0.8 * band(a.hss_torque)


def _rosco_available() -> str:
    if importlib.util.find_spec("rosco") is None:
        return "PyPI package 'rosco' is not installed"
    try:
        import ctypes

        from wt_drivetrain.control.rosco import _preload_dependencies
        from wt_drivetrain.control.tuning import import_rosco_toolbox, rosco_library_path

        import_rosco_toolbox()
        _preload_dependencies(rosco_library_path())
        ctypes.CDLL(str(rosco_library_path()))
    except (ImportError, OSError) as exc:
        return f"ROSCO cannot load here: {exc}"
    return ""


@pytest.mark.skipif(bool(_rosco_available()), reason=_rosco_available() or "ok")
def test_rosco_step_regulates_rated_speed(tmp_path):
    c = cfg(**{"controller.kind": "rosco", "controller.rosco_workdir": str(tmp_path)})
    r = run_controlled(c)
    assert (tmp_path / "DISCON.IN").exists() and (tmp_path / "Cp_Ct_Cq.txt").exists()
    ts = r.settling_time(W_RATED, 0.05, after=5.0)
    assert ts <= 10.0  # documented: 6.1 s
    late = r.t > 30.0
    assert np.max(np.abs(r.rotor_speed[late] / W_RATED - 1)) < 0.01
    assert r.pitch.min() >= c.controller.min_pitch - 0.2 and r.pitch.max() <= c.controller.max_pitch
    assert sum(r.diagnostics.values()) == 0


# ---------------------------------------------------------------- example package
def test_example_package_is_valid_and_law_imports_without_ros(monkeypatch):
    pkg = ROOT / "examples/my_controller"
    root = ET.parse(pkg / "package.xml").getroot()
    assert root.get("format") == "3" and root.findtext("name") == "my_controller"
    assert root.find("export/build_type").text == "ament_python"
    tree = ast.parse((pkg / "setup.py").read_text())
    assert "controller_node = my_controller.node:main" in (pkg / "setup.py").read_text() and tree.body
    assert (pkg / "resource/my_controller").exists() and (pkg / "setup.cfg").exists()
    monkeypatch.setitem(sys.modules, "rclpy", None)  # importing rclpy would fail
    monkeypatch.syspath_prepend(str(pkg))
    from my_controller.law import SimpleLaw

    law = SimpleLaw()
    p, t = law.step(80.0)
    assert p == pytest.approx(math.radians(1.5)) and t == pytest.approx(1.034 * 6400)      # rad (SI topics)
    for _ in range(2000):
        p, t = law.step(90.0)
    assert p > math.radians(1.5) and t == 7977.0
    node_src = (pkg / "my_controller/node.py").read_text()
    for topic in ("drivetrain/joint_states", "controller/pitch_command", "controller/torque_command"):
        assert f'"{topic}"' in node_src
