"""`simulate`, `analyze`, `report` from the command line: outputs and every bad-input path."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from test.conftest import PAPER_YAML

GEN = PAPER_YAML.parent / "generating.yaml"


def cli(*args, check=False):
    p = subprocess.run([sys.executable, "-m", "wt_drivetrain.cli", *map(str, args)], capture_output=True, text=True)
    if check and p.returncode:
        raise AssertionError(p.stderr)
    return p


def test_simulate_then_analyze_and_report(tmp_path):
    p = cli("simulate", PAPER_YAML, GEN, "--duration", 2, "--out", tmp_path, "--wind", "turbulent", "--csv",
            "--json", check=True)
    s = json.loads(p.stdout)
    assert s["duration_s"] == pytest.approx(2.0) and s["samples"] == 2001
    assert s["real_time_factor"] > 0 and (tmp_path / "run.mcap").is_file() and (tmp_path / "run.csv").is_file()
    lss = s["loads"]["lss"]
    assert lss["min"] <= lss["mean"] <= lss["max"] and lss["mean"] > 0
    a = json.loads(cli("analyze", tmp_path / "run.mcap", "--json", check=True).stdout)
    # analysing the written bag gives the same load statistics as the in-memory summary
    assert a["loads"]["lss"]["mean"] == pytest.approx(lss["mean"], rel=1e-12)
    assert "mode 2" in a["reference_frequencies_hz"]  # config embedded in the bag
    r = cli("report", tmp_path / "run.mcap", "--out", tmp_path / "rep", check=True)
    html = (tmp_path / "rep" / "report.html").read_text()
    assert "data:image/png;base64," in html and "Natural frequencies" in html and "16.8" in html
    header = (tmp_path / "run.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],angle_hub [rad]") and "load_lss" in header
    assert "report:" in r.stdout


@pytest.mark.parametrize("args, words", [
    (("--duration", "0"), ["simulation.duration = 0", "> 0"]),
    (("--duration", "1.0005"), ["does not divide"]),
    (("--duration", "1", "--step", "0.2"), ["simulation.step = 0.2", "<= 0.1"]),
    (("--duration", "1", "--every", "0"), ["--every 0"]),
    (("--duration", "1", "--set", "drivetrain.inertia_hub=-1"), ["drivetrain.inertia_hub = -1", "kg*m^2"]),
])
def test_simulate_bad_input(tmp_path, args, words):
    p = cli("simulate", PAPER_YAML, GEN, "--out", tmp_path, *args)
    assert p.returncode == 2, p.stderr
    for w in words:
        assert w in p.stderr


def test_unwritable_output_dir(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    p = cli("simulate", PAPER_YAML, GEN, "--duration", "0.1", "--out", blocker / "sub")
    assert p.returncode == 2 and "not writable" in p.stderr


def test_analyze_bad_bags(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"hello")
    p = cli("analyze", junk)
    assert p.returncode == 2 and "not an MCAP file" in p.stderr
    from wt_drivetrain import bags, schema

    foreign = tmp_path / "foreign.mcap"
    with bags.BagWriter(foreign) as w:
        w.write("/other/topic", schema.WRENCH_STAMPED, schema.wrench_stamped(0, 1.0), 0)
    p = cli("analyze", foreign)
    assert p.returncode == 2 and "no drivetrain joint-state topic" in p.stderr and "/other/topic" in p.stderr
    p = cli("report", foreign, "--out", tmp_path / "r")
    assert p.returncode == 2
