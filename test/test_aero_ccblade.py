"""Independent validation of our BEM against NREL/WISDEM CCBlade (Ning 2014, PyPI ``wisdem``).

CCBlade is an established BEM code (NREL, used by WISDEM/ROSCO) with Prandtl tip/hub loss and the
Buhl high-induction correction, solved by bracketing the flow-angle residual.  It pulls a large
dependency tree, so it lives in a separate venv; this file is both

* the generator of the reference table ``wt_drivetrain/data/naca4412_ccblade_reference.csv``::

      python3 -m venv /tmp/bemref && /tmp/bemref/bin/pip install wisdem pyyaml
      /tmp/bemref/bin/python test/test_aero_ccblade.py      # writes the CSV, prints the table

  (it needs only numpy + wisdem: geometry from config/paper.yaml, polar from the shipped CSV), and
* the pytest module comparing our solver with that table (always), and with a live CCBlade run
  when ``wisdem`` is importable (skipped otherwise).

Same geometry (elements at our midpoints), same polar (our CSV; CCBlade fits its own smoothing
bivariate spline through it), same operating points.  ``torque/thrust`` are CCBlade's per-element
loads Np, Tp integrated with our midpoint rule (isolates the BEM solve from the quadrature).
"""
from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REF = ROOT / "wt_drivetrain" / "data" / "naca4412_ccblade_reference.csv"
N_ELEMENTS = 30
OPERATING = (6.0, 18.0, 2.0)           # Table I: wind [m/s], rpm, pitch [deg]
CP_TSR = [float(x) for x in np.arange(2.0, 14.01, 1.0)]
FIELDS = ["case", "tip_loss", "wind_m_s", "rpm", "pitch_deg", "tsr", "torque_nm", "thrust_n", "cp", "ct"]


def _paper_rotor():
    import yaml

    doc = yaml.safe_load((ROOT / "config" / "paper.yaml").read_text())
    return doc["/**"]["ros__parameters"]["rotor"]


def _geometry(rot, n=N_ELEMENTS):
    R, rh = rot["diameter"] / 2.0, rot["hub_radius"]
    edges = np.linspace(rh, R, n + 1)
    r = 0.5 * (edges[1:] + edges[:-1])
    xi = (r - rh) / (R - rh)
    chord = rot["root_chord"] + (rot["tip_chord"] - rot["root_chord"]) * xi
    twist = rot["twist"] * (1 - xi)
    return R, rh, r, np.diff(edges), chord, twist


def ccblade_reference() -> list[dict]:
    from wisdem.ccblade.ccblade import CCAirfoil, CCBlade

    rot = _paper_rotor()
    R, rh, r, dr, chord, twist = _geometry(rot)
    lines = (ROOT / "wt_drivetrain" / "data" / "naca4412.csv").read_text().splitlines()
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines
                     if ln and not ln.startswith("#") and not ln.startswith("alpha")])
    af = CCAirfoil(data[:, 0], [4.1e6], data[:, 1:2], data[:, 2:3])
    rows = []
    rho, B = rot["air_density"], rot["n_blades"]
    for tip in (True, False):
        rotor = CCBlade(r, chord, twist, [af] * len(r), rh, R, B, rho, 1.81e-5, 0.0, 0.0, 0.0, 0.0, 60.0,
                        nSector=1, tiploss=tip, hubloss=tip, wakerotation=True, usecd=True)
        points = [("operating", *OPERATING)] + [("cp_curve", 6.0, lam * 6.0 / R * 30 / math.pi, 2.0)
                                                for lam in CP_TSR]
        for case, U, rpm, pitch in points:
            loads, _ = rotor.distributedAeroLoads(U, rpm, pitch, 0.0)
            thrust = B * float(np.sum(loads["Np"] * dr))
            torque = B * float(np.sum(loads["Tp"] * r * dr))
            omega = rpm * math.pi / 30
            qref = 0.5 * rho * math.pi * R ** 2 * U ** 2
            rows.append(dict(case=case, tip_loss=int(tip), wind_m_s=U, rpm=rpm, pitch_deg=pitch,
                             tsr=omega * R / U, torque_nm=torque, thrust_n=thrust,
                             cp=torque * omega / (qref * U), ct=thrust / qref))
    return rows


def read_reference() -> list[dict]:
    with REF.open() as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    out = []
    for row in csv.DictReader(lines):
        out.append({k: (v if k == "case" else float(v)) for k, v in row.items()})
    return out


def ours(rows):
    from wt_drivetrain.aero.bem import solve
    from wt_drivetrain.params import load_config

    cfg = load_config(ROOT / "config" / "paper.yaml")
    res = []
    for row in rows:
        tip = bool(row["tip_loss"])
        res.append(solve(cfg, row["wind_m_s"], row["rpm"], row["pitch_deg"], tip_loss=tip, hub_loss=tip,
                         n_elements=N_ELEMENTS))
    return res


def _compare(rows):
    res = ours(rows)
    for row, r in zip(rows, res):
        assert r.converged
        if row["case"] == "operating":
            assert r.torque_nm == _approx(row["torque_nm"], 0.03), (row, r.torque_nm)
            assert r.thrust_n == _approx(row["thrust_n"], 0.03), (row, r.thrust_n)
        else:
            # Cp(lambda) shape: same curve within 0.02 absolute in Cp (0.03 in Ct)
            assert abs(r.cp - row["cp"]) < 0.02, (row, r.cp)
            assert abs(r.ct - row["ct"]) < 0.03, (row, r.ct)
    curve = [(row, r) for row, r in zip(rows, res) if row["case"] == "cp_curve" and row["tip_loss"]]
    lam_ref = max(curve, key=lambda p: p[0]["cp"])[0]["tsr"]
    lam_ours = max(curve, key=lambda p: p[1].cp)[0]["tsr"]
    assert abs(lam_ref - lam_ours) <= 1.0 + 1e-9   # optimum tip-speed ratio on the same 1-wide grid cell


def _approx(x, rel):
    import pytest

    return pytest.approx(x, rel=rel)


def test_matches_stored_ccblade_reference():
    rows = read_reference()
    assert len(rows) == 2 * (1 + len(CP_TSR))
    _compare(rows)


def test_matches_live_ccblade():
    import pytest

    pytest.importorskip("wisdem.ccblade.ccblade", reason="wisdem (CCBlade) not installed in this venv; "
                        "the stored reference table is checked by test_matches_stored_ccblade_reference")
    _compare(ccblade_reference())


if __name__ == "__main__":
    rows = ccblade_reference()
    with REF.open("w") as fh:
        fh.write("# Reference loads from NREL/WISDEM CCBlade (wisdem.ccblade, Ning 2014) for the paper rotor\n")
        fh.write(f"# geometry config/paper.yaml, {N_ELEMENTS} elements at midpoints, polar naca4412.csv, "
                 "rho 1.225; loads Np,Tp integrated by the midpoint rule\n")
        fh.write("# generated by test/test_aero_ccblade.py\n")
        w = csv.DictWriter(fh, FIELDS)
        w.writeheader()
        for row in rows:
            w.writerow(row)
    for row in rows:
        print(" ".join(f"{row[k]:.6g}" if not isinstance(row[k], str) else row[k] for k in FIELDS))
    print(f"wrote {REF}", file=sys.stderr)
