"""``wt-drivetrain report``: the self-contained HTML report of a run (figures, tables, findings)."""
from __future__ import annotations

import argparse
from pathlib import Path


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("report", help="self-contained HTML report of a run (MCAP from simulate or a bag)",
                       description="Figures (Figs. 5-7 style), modal table beside the paper's, spectral peaks, "
                                   "loads, and findings set beside the paper's. Same as `analyze --report`.")
    p.add_argument("bag", type=Path, help="MCAP file, or a bag directory holding one (rosbag2's layout, simulate --out)")
    p.add_argument("--out", type=Path, required=True, help="output directory (report.html and PNGs)")
    p.add_argument("--config", type=Path, nargs="+", default=None,
                   help="parameter file(s) of the run (default: the config embedded in the bag)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--skip", type=float, default=0.0, help="seconds of start transient to leave out")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from . import analyze

    args.report, args.json = True, False
    return analyze.run(args)
