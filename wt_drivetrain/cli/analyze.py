"""``wt-drivetrain analyze``: spectra, peaks, loads of any MCAP with our topics (solver or ROS bag)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._common import ensure_outdir, print_json


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("analyze", help="analyse a run (MCAP from simulate or a recorded bag)",
                       description="Spectra (Fig. 7 style), peaks matched to modal/excitation frequencies, "
                                   "shaft torques, DAF and DEL of an MCAP run.")
    p.add_argument("bag", type=Path, help="MCAP file, or a bag directory holding one (rosbag2's layout, simulate --out)")
    p.add_argument("--config", type=Path, nargs="+", default=None,
                   help="parameter file(s) of the run, to label peaks with modal/excitation frequencies "
                        "(default: the config embedded in the bag by `simulate`, if any)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a parameter of --config")
    p.add_argument("--out", type=Path, default=None, help="directory for summary.json and figures")
    p.add_argument("--report", action="store_true", help="also write OUT/report.html (needs --config)")
    p.add_argument("--skip", type=float, default=0.0, help="seconds of start transient to leave out")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)
    return p


def _config(args):
    if args.config:
        from ._common import config_from_args

        return config_from_args(args)
    from ..bags import read_metadata
    from ..params import config_from_yaml_text

    text = read_metadata(args.bag).get("config_yaml")
    return config_from_yaml_text(text, f"{args.bag} (embedded config)") if text else None


def run(args) -> int:
    from . import UsageError
    from .simulate import tune_malloc

    tune_malloc()                     # the reader's chunk arrays are freed in several threads, as simulate's
    if args.report:                   # the figures need the whole series in memory
        from ..analysis import load_run, summarize_streamed

        data = load_run(args.bag, lean=True)
        config = _config(args)
        if config is None:
            raise UsageError("--report needs --config (the run's parameter files): this bag embeds none")
        summary = summarize_streamed(data, config, skip_s=args.skip)     # as simulate's summary of the run
        report = data.report
    else:                             # one pass, memory flat in the run length: the same summary
        from ..analysis import analyze_bag

        config = _config(args)
        summary, report = analyze_bag(args.bag, config, skip_s=args.skip)
    if args.out is not None:
        out = ensure_outdir(args.out)
        (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
        if args.report:
            from ..report import findings, write_report

            summary["findings"] = findings(data, config, summary, args.skip)
            summary["report"] = str(write_report(data, config, summary, out, findings=summary["findings"]))
    if args.json:
        print_json(summary)
    else:
        if report is not None and (not report.complete or report.lost or report.flagged):
            print(report.describe())
        print(f"{args.bag}: {summary['samples']} samples, {summary['duration_s']:g} s, step {summary['step_s']:g} s")
        for dof, peaks in summary.get("spectral_peaks", {}).items():
            txt = ", ".join(f"{p['frequency_hz']:.2f} Hz{' (' + p['label'] + ')' if p['label'] else ''}"
                            for p in peaks[:3])
            print(f"  {dof:10s} peaks: {txt}")
        if "report" in summary:
            print(f"report: {summary['report']}")
    return 0
