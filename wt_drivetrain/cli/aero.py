"""``wt-drivetrain aero CONFIG [--wind U --rpm N --pitch DEG] [--no-tip-loss] [--json]``: steady BEM (paper §III).

``--cp-curve FILE.png`` plots Cp(lambda) at the given pitch (direct BEM and surface);
``--cp-table FILE.csv`` writes the Cp/Cq/Ct(lambda, pitch) surface.
"""
from __future__ import annotations

import argparse
import math

from ._common import add_config_argument, config_from_args, print_json


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("aero", help="steady BEM rotor loads (torque, thrust, Cp) and Cp(lambda) curve",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_config_argument(p)
    p.add_argument("--wind", type=float, help="hub-height wind speed [m/s] (default operating.wind_speed)")
    p.add_argument("--rpm", type=float, help="rotor speed [rpm] (default operating.rotor_speed)")
    p.add_argument("--pitch", type=float, help="blade pitch [deg] (default operating.pitch)")
    p.add_argument("--no-tip-loss", action="store_true", help="disable the Prandtl tip and hub loss")
    p.add_argument("--elements", type=int, help="blade elements (default aero.n_elements)")
    p.add_argument("--json", action="store_true", help="print JSON (with per-element distributions)")
    p.add_argument("--cp-curve", metavar="FILE.png", help="plot Cp(lambda), lambda = 0..surface_tsr_max")
    p.add_argument("--cp-table", metavar="FILE.csv", help="write the Cp/Cq/Ct(lambda, pitch) surface")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from . import UsageError
    from ..aero.bem import solve

    cfg = config_from_args(args)
    over = {}
    if args.no_tip_loss:
        over.update(tip_loss=False, hub_loss=False)
    if args.elements is not None:
        if not 2 <= args.elements <= 500:
            raise UsageError(f"--elements {args.elements}: allowed 2..500")
        over["n_elements"] = args.elements
    res = solve(cfg, args.wind, args.rpm, args.pitch, **over)
    if args.cp_curve:
        _plot(cfg, res.pitch_deg, args.cp_curve, over)
    if args.cp_table:
        from ..aero.surface import build_surface

        build_surface(cfg, **over).write_csv(args.cp_table)
    if args.json:
        print_json(res.as_dict())
    else:
        print(f"wind {res.wind_speed:g} m/s, rotor {res.rotor_speed * 30 / math.pi:g} rpm, pitch {res.pitch_deg:g} deg"
              f", TSR {res.tsr:.3f}")
        print(f"torque {res.torque_nm:.1f} N*m, thrust {res.thrust_n:.1f} N, power {res.power_w / 1e3:.2f} kW")
        print(f"Cp {res.cp:.4f}, Ct {res.ct:.4f}, converged {res.converged} "
              f"(fallback {res.n_fallback}, failed {res.n_failed} of {len(res.elements['r_m'])} elements)")
    return 0


def _plot(cfg, pitch, path, over) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from pathlib import Path

    from ..aero.bem import solve
    from ..aero.surface import build_surface

    R = cfg.rotor.radius
    U = cfg.operating.wind_speed
    lam = np.linspace(0.0, cfg.aero.surface_tsr_max, 81)
    direct = [solve(cfg, U, l * U / R * 30 / math.pi, pitch, **over).cp for l in lam]
    surf = build_surface(cfg, **over)
    fine = np.linspace(0.0, cfg.aero.surface_tsr_max, 801)
    cp_s, _, _ = surf.lookup(fine, pitch)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(fine, cp_s, "-", lw=1.5, label="surface (bilinear)")
    ax.plot(lam, direct, "o", ms=3, label="direct BEM")
    ax.axhline(16 / 27, color="0.6", ls=":", label="Betz 16/27")
    ax.set_xlabel("tip-speed ratio λ = ωR/U [-]")
    ax.set_ylabel("Cp [-]")
    ax.set_ylim(bottom=min(0.0, float(np.min(direct))) - 0.02, top=0.65)
    ax.set_title(f"paper rotor, NACA 4412, pitch {pitch:g}°")
    ax.grid(alpha=0.3)
    ax.legend()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
