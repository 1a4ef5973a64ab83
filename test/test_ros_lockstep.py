"""ROS system in lockstep: equals the in-process solver, deterministic under load, recorder loses nothing.

One recorded 10 s run of the paper turbine is shared by several tests (module fixture); every
process runs on loopback with its own ROS_DOMAIN_ID.
"""
from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from test.conftest import PAPER_YAML, next_domain_id

pytest.importorskip("rclpy")

from wt_drivetrain import schema  # noqa: E402
from wt_drivetrain.launcher import Launcher, ros_environment  # noqa: E402

DURATION = 10.0
SHORT = 2.0
PER_STEP = ("joint_states", "torsion", "loads", "aero_wrench", "wind", "generator_wrench", "electrical")


def _env() -> dict:
    env = ros_environment()
    env["ROS_DOMAIN_ID"] = str(next_domain_id())
    return env


def launch(tmp: Path, duration: float, name: str, timeout: float = 30.0):
    bag = tmp / f"{name}.mcap"
    res = Launcher([PAPER_YAML], duration=duration, record=bag, env=_env(), quiet=True, timeout=timeout).run()
    assert res.ok, f"{res.message}\n" + "\n".join(f"[{n}] {l}" for n, ls in res.logs.items() for l in ls[-15:])
    return res, bag


@pytest.fixture(scope="module")
def solver_result():
    from wt_drivetrain.coupling.solver import Simulation
    from wt_drivetrain.params import load_config

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Simulation(load_config(PAPER_YAML, {"simulation.duration": DURATION})).run()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lockstep")
    return launch(tmp, DURATION, "paper10")


def _rosbags_read(bag: Path):
    """Independent reader (PyPI rosbags): {topic: (type, [(log_time, msg)])}."""
    from rosbags.highlevel import AnyReader

    out: dict[str, tuple[str, list]] = {}
    with AnyReader([bag]) as reader:
        for conn in reader.connections:
            out.setdefault(conn.topic, (conn.msgtype, []))
        for conn, t, raw in reader.messages():
            out[conn.topic][1].append((t, reader.deserialize(raw, conn.msgtype)))
    return out


def test_lockstep_equals_in_process_solver(recorded, solver_result):
    res, bag = recorded
    r = solver_result
    data = _rosbags_read(bag)
    js = data[schema.topic_name("joint_states")][1]
    loads = data[schema.topic_name("loads")][1]
    n = len(r.t)
    assert len(js) == n and len(loads) == n
    assert [t for t, _ in js] == [int(round(k * r.dt * 1e9)) for k in range(n)] or \
        [t for t, _ in js] == list(np.round(r.t * 1e9).astype(np.int64))
    speed = np.array([m.velocity for _, m in js])
    angle = np.array([m.position for _, m in js])
    lss = np.array([m.effort[list(m.name).index("lss")] for _, m in loads])
    gen = speed[:, 7]
    # acceptance: <= 0.1 % of the mean; in fact bitwise
    assert np.max(np.abs(gen - r.speed[:, 7])) <= 1e-3 * abs(np.mean(r.speed[:, 7]))
    assert np.max(np.abs(lss - r.load("lss"))) <= 1e-3 * abs(np.mean(r.load("lss")))
    assert np.array_equal(speed, r.speed), "state speeds are bitwise equal to the in-process solver"
    assert np.array_equal(angle, r.angle)
    assert np.array_equal(lss, r.load("lss"))
    # every published output comes from the solver's own kernel (derived_outputs_kernel): bitwise
    assert np.array_equal(np.array([m.effort for _, m in js]), r.net_torque), "effort = J*acc bitwise"
    tor = data[schema.topic_name("torsion")][1]
    assert np.array_equal(np.array([m.position for _, m in tor]), r.deviation)
    assert np.array_equal(np.array([m.position for _, m in loads]), r.deflections)
    assert np.array_equal(np.array([m.effort for _, m in loads]), r.loads)
    aero = np.array([m.wrench.torque.x for _, m in data[schema.topic_name("aero_wrench")][1]])
    gt = np.array([m.wrench.torque.x for _, m in data[schema.topic_name("generator_wrench")][1]])
    assert np.array_equal(aero, r.aero_torque[:-1]) and np.array_equal(gt, r.generator_torque[:-1])
    assert res.steps == n - 1


def test_recorded_topics_types_counts(recorded):
    """rosbags (independent reader) sees every topic with its type and count = published count."""
    res, bag = recorded
    n = int(round(DURATION / 1e-3))
    data = _rosbags_read(bag)
    expect = {schema.topic_name(k): (schema.TOPIC_BY_KEY[k].msg_type, n + 1 if k in ("joint_states", "torsion", "loads", "clock") else n)
              for k in PER_STEP + ("clock",)}
    for topic, (typ, count) in expect.items():
        assert topic in data, topic
        assert data[topic][0] == typ
        assert len(data[topic][1]) == count, (topic, len(data[topic][1]), count)
        stamps = [t for t, _ in data[topic][1]]
        assert len(set(stamps)) == count            # no duplicates, none missing
    assert "/diagnostics" in data
    # the recorder's own count line agrees
    line = next(l for l in res.logs["recorder_node"] if "RECORDED" in l)
    for topic, (_typ, count) in expect.items():
        assert f"{topic}={count}" in line


def test_no_nan_anywhere(recorded):
    res, bag = recorded
    data = _rosbags_read(bag)
    for key in ("joint_states", "torsion", "loads", "electrical"):
        for _, m in data[schema.topic_name(key)][1]:
            assert np.isfinite(m.position).all() and np.isfinite(m.velocity).all() and np.isfinite(m.effort).all()


def _step_payloads(bag: Path, until_ns: int) -> dict[str, list[bytes]]:
    from wt_drivetrain import bags

    out: dict[str, list[bytes]] = {}
    for m in bags.iter_raw(bag):
        if m.topic != "/diagnostics" and m.log_time_ns <= until_ns:
            out.setdefault(m.topic, []).append((m.log_time_ns, m.data))
    return {k: [d for _, d in sorted(v)] for k, v in out.items()}


def test_deterministic_under_cpu_load(recorded, tmp_path):
    """A second lockstep run with a CPU hog beside it gives byte-identical messages."""
    _res, bag10 = recorded
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        _res2, bag2 = launch(tmp_path, SHORT, "hog")
    finally:
        hog.kill()
        hog.wait()
    until = int(SHORT * 1e9)
    a = _step_payloads(bag10, until)
    b = _step_payloads(bag2, until)
    assert set(a) == set(b)
    for topic in b:
        # the short run's last drive-train messages hold the final torques: compare the common steps
        m = min(len(a[topic]), len(b[topic])) - (1 if "drivetrain" in topic else 0)
        assert a[topic][:m] == b[topic][:m], topic


def test_recorded_bag_embeds_config_analyze_report(recorded, tmp_path):
    """The recorder stores the run's config (metadata config_yaml): analyze --report needs no --config."""
    from wt_drivetrain import bags
    from wt_drivetrain.params import config_to_yaml, load_config

    _res, bag = recorded
    meta = bags.read_metadata(bag)
    assert meta["source"] == "wt_drivetrain recorder_node"
    assert meta["config_yaml"] == config_to_yaml(load_config(PAPER_YAML, {"simulation.duration": DURATION}))
    out = subprocess.run([str(Path(sys.prefix) / "bin" / "wt-drivetrain"), "analyze", str(bag), "--report",
                          "--out", str(tmp_path / "an"), "--json"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert Path(summary["report"]).is_file()
    labels = [p["label"] for peaks in summary["spectral_peaks"].values() for p in peaks if p["label"]]
    assert labels, summary["spectral_peaks"]       # peaks labelled with modal / excitation frequencies
