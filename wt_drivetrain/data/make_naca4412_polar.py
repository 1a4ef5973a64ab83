"""Regenerate ``naca4412.csv``: NACA 4412 polar over -180..180 deg.

Attached-flow range: NeuralFoil (Sharpe & Hansman, "NeuralFoil: an airfoil aerodynamics analysis tool
using physics-informed machine learning", arXiv:2503.16323, 2025; PyPI ``neuralfoil``, trained on XFoil),
``model_size='xxxlarge'``, n_crit = 9 (free transition), at the blade's Reynolds number (computed below
from Table I: chord and relative speed at 75 % radius, the paper operating point).

Post-stall: Viterna & Corrigan (1982) flat-plate extrapolation to +-90 deg, as in NREL AirfoilPrep /
CCBlade ``Polar.extrapolate`` (C_D,max = 1.11 + 0.018 AR, lift reduced by 0.7 beyond 90 deg, linear
blend to the trailing-edge-first values at +-180 deg).

Run:  .venv/bin/python wt_drivetrain/data/make_naca4412_polar.py
"""
from __future__ import annotations

import datetime
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

# Table I + config/paper.yaml defaults (hub radius assumed 1.5 m)
R, R_HUB, C_ROOT, C_TIP = 28.0, 1.5, 3.3, 0.9
RPM, WIND, RHO, MU = 18.0, 6.0, 1.225, 1.81e-5        # air: ISA sea level, dynamic viscosity [Pa s]
SPEED_OF_SOUND = 340.3                                # [m/s]
ALPHA_ATTACHED = (-20.0, 24.0)                        # [deg] range queried from NeuralFoil
N_CRIT = 9.0


def blade_reynolds() -> tuple[float, float, float]:
    """(Re, Mach, chord) at 75 % radius with a = 1/3, a' = 0 (design-point estimate)."""
    r = 0.75 * R
    c = C_ROOT + (C_TIP - C_ROOT) * (r - R_HUB) / (R - R_HUB)
    w = math.hypot(WIND * (1 - 1 / 3), RPM * 2 * math.pi / 60 * r)
    return RHO * w * c / MU, w / SPEED_OF_SOUND, c


def viterna(alpha_s, cl_s, cd_s, cd_max, alpha):
    """Viterna-Corrigan C_L, C_D for alpha in (alpha_s, 90 deg] [rad], matched at the stall point."""
    sa, ca = math.sin(alpha_s), math.cos(alpha_s)
    a1, b1 = cd_max / 2.0, cd_max
    a2 = (cl_s - cd_max * sa * ca) * sa / ca ** 2
    b2 = (cd_s - cd_max * sa ** 2) / ca
    alpha = np.maximum(alpha, 1e-4)
    cl = a1 * np.sin(2 * alpha) + a2 * np.cos(alpha) ** 2 / np.sin(alpha)
    cd = b1 * np.sin(alpha) ** 2 + b2 * np.cos(alpha)
    return cl, cd


def main() -> None:
    import neuralfoil as nf

    re, mach, c75 = blade_reynolds()
    re = float(f"{re:.2g}")  # round: the header states it
    alpha_nf = np.arange(ALPHA_ATTACHED[0], ALPHA_ATTACHED[1] + 1e-9, 0.25)
    out = nf.get_aero_from_airfoil(_airfoil(), alpha=alpha_nf, Re=re, n_crit=N_CRIT, model_size="xxxlarge")
    cl_nf, cd_nf, conf = (np.asarray(out[k], float) for k in ("CL", "CD", "analysis_confidence"))
    # stall points: maximum / minimum lift within the confident range
    i_hi = int(np.argmax(np.where(conf > 0.5, cl_nf, -np.inf)))
    i_lo = int(np.argmin(np.where((conf > 0.5) & (alpha_nf < 0), cl_nf, np.inf)))
    a_hi, a_lo = alpha_nf[i_hi], alpha_nf[i_lo]
    att = slice(i_lo, i_hi + 1)
    al, cl, cd = alpha_nf[att], cl_nf[att], cd_nf[att]

    aspect = (R - R_HUB) / c75
    cd_max = 1.11 + 0.018 * aspect
    cl_adj = 0.7
    step = 1.0
    # +stall .. 90
    a_p = np.arange(math.ceil(a_hi) + step, 90.0 + 1e-9, step)
    cl_p, cd_p = viterna(math.radians(a_hi), cl[-1], cd[-1], cd_max, np.radians(a_p))
    # 90 .. 180 - a_hi : mirrored, lift reduced
    a_q = np.arange(90.0 + step, 180.0 - a_hi + 1e-9, step)
    cl_q, cd_q = viterna(math.radians(a_hi), cl[-1], cd[-1], cd_max, np.radians(180.0 - a_q))
    cl_q = -cl_adj * cl_q
    # 180 - a_hi .. 180 : linear to zero lift, drag to the minimum drag
    cd_min = float(cd.min())
    a_r = np.arange(math.floor(180.0 - a_hi) + step, 180.0 + 1e-9, step)
    a_r = a_r[a_r > a_q[-1]]
    f = (180.0 - a_r) / a_hi
    cl_r = -cl_adj * cl[-1] * f
    cd_r = cd_min + (cd[-1] - cd_min) * f
    # negative side: Viterna fitted at the negative stall point (mirror of the positive construction)
    a_m = np.arange(math.floor(a_lo) - step, -90.0 - 1e-9, -step)[::-1]
    cl_m, cd_m = viterna(math.radians(-a_lo), -cl[0], cd[0], cd_max, np.radians(-a_m))
    cl_m = -cl_m
    a_n = np.arange(-180.0 + (-a_lo), -90.0 - 1e-9, step)
    a_n = a_n[a_n < -90.0]
    cl_n, cd_n = viterna(math.radians(-a_lo), -cl[0], cd[0], cd_max, np.radians(180.0 + a_n))
    cl_n = cl_adj * cl_n
    a_s = np.arange(-180.0, -180.0 + (-a_lo) - 1e-9, step)
    g = (a_s + 180.0) / (-a_lo)
    cl_s = cl_adj * (-cl[0]) * g   # zero lift at -180 deg, as the positive branch at +180 deg
    cd_s = cd_min + (cd[0] - cd_min) * g
    alpha = np.concatenate([a_s, a_n, a_m, al, a_p, a_q, a_r])
    c_l = np.concatenate([cl_s, cl_n, cl_m, cl, cl_p, cl_q, cl_r])
    c_d = np.concatenate([cd_s, cd_n, cd_m, cd, cd_p, cd_q, cd_r])
    order = np.argsort(alpha)
    alpha, c_l, c_d = alpha[order], c_l[order], c_d[order]
    keep = np.concatenate([[True], np.diff(alpha) > 1e-9])
    alpha, c_l, c_d = alpha[keep], c_l[keep], c_d[keep]
    # -180 and +180 must carry the same values (periodic)
    c_l[0], c_d[0] = c_l[-1], c_d[-1]

    header = [
        "NACA 4412 airfoil polar for wt_drivetrain (paper Table I blade section)",
        f"source: NeuralFoil {nf.__version__} (Sharpe & Hansman 2025, arXiv:2503.16323; XFoil-trained), "
        f"model_size=xxxlarge, n_crit={N_CRIT:g}, free transition, incompressible",
        f"Re = {re:.3g} (rho={RHO} kg/m^3, mu={MU} Pa s, chord {c75:.3f} m and relative speed at 0.75 R, "
        f"{WIND} m/s, {RPM} rpm, a=1/3); Mach = {mach:.3f} (not corrected)",
        f"attached-flow range (NeuralFoil): {a_lo:g} .. {a_hi:g} deg; "
        f"beyond: Viterna-Corrigan (1982) extrapolation to +-180 deg, "
        f"CD_max = 1.11 + 0.018*AR = {cd_max:.3f} (AR = {aspect:.2f}), lift factor {cl_adj} beyond +-90 deg",
        f"generated {datetime.date.today().isoformat()} by wt_drivetrain/data/make_naca4412_polar.py",
        "columns: alpha_deg [deg], cl [-], cd [-]",
    ]
    path = HERE / "naca4412.csv"
    with path.open("w") as fh:
        for h in header:
            fh.write(f"# {h}\n")
        fh.write("alpha_deg,cl,cd\n")
        for a, l, d in zip(alpha, c_l, c_d):
            fh.write(f"{a:.4f},{l:.6f},{d:.6f}\n")
    print(f"wrote {path} ({len(alpha)} rows, Re = {re:.3g}, stall {a_lo:g} / {a_hi:g} deg)")


def _airfoil():
    import aerosandbox as asb

    return asb.Airfoil("naca4412")


if __name__ == "__main__":
    main()
