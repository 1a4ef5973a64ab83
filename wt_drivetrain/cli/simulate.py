"""``wt-drivetrain simulate``: the in-process coupled simulation, written as MCAP (+ CSV)."""
from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from ._common import add_config_argument, config_from_args, ensure_outdir, print_json


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("simulate", help="coupled aero + drivetrain + generator time simulation (in-process)",
                       description="Simulate the coupled turbine and write OUT/run.mcap with the ROS nodes' topics.")
    add_config_argument(p)
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default simulation.duration)")
    p.add_argument("--step", type=float, default=None, help="coupling step [s] (default simulation.step)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--wind", default=None, help="wind model (overrides wind.kind), e.g. steady, turbulent")
    p.add_argument("--csv", action="store_true", help="also write OUT/run.csv")
    p.add_argument("--every", type=int, default=1, help="write every N-th step to the MCAP/CSV (default 1)")
    p.add_argument("--method", choices=("fused", "stepwise"), default="fused", help=argparse.SUPPRESS)
    p.add_argument("--skip", type=float, default=0.0, help="seconds of start transient left out of the summary")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..analysis import run_from_result, summarize
    from ..coupling.solver import Simulation
    from . import UsageError

    if args.wind:
        args.overrides.append(f"wind.kind={args.wind}")
    if args.step is not None:
        args.overrides.append(f"simulation.step={args.step!r}")
    if args.every < 1:
        raise UsageError(f"--every {args.every}: must be >= 1")
    config = config_from_args(args)
    out = ensure_outdir(args.out)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = Simulation(config, args.duration)
        result = sim.run(args.duration, progress=not args.no_progress and not args.json, method=args.method)
    mcap = result.write_mcap(out / "run.mcap", every=args.every)
    if args.csv:
        result.write_csv(out / "run.csv", every=args.every)
    summary = summarize(run_from_result(result), config, skip_s=args.skip)
    summary.update({"wall_time_s": result.wall_time_s, "real_time_factor": result.real_time_factor,
                    "mcap": str(mcap), "initial": sim.initial_note,
                    "warnings": sorted({str(w.message) for w in caught})})
    if args.json:
        print_json(summary)
    else:
        for w in summary["warnings"]:
            print(f"warning: {w}")
        print(f"simulated {summary['duration_s']:g} s in {result.wall_time_s:.3f} s "
              f"({result.real_time_factor:.0f}x real time); {sim.initial_note}")
        for name, v in summary.get("loads", {}).items():
            if name in ("lss", "internal_shaft", "hss"):
                print(f"  {name:15s} torque mean {v['mean'] / 1e3:10.3f} kN*m  peak {v['peak_abs'] / 1e3:10.3f} kN*m"
                      f"  DAF {v['daf']:.3f}")
        print(f"wrote {mcap}")
    return 0
