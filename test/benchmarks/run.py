"""Run every test/benchmarks/bench_*.py and write the results to BENCHMARKS.md.

Each module defines ``run() -> list[dict]`` with keys name, value, unit, note.
"""
from __future__ import annotations

import argparse
import datetime as dt
import importlib.util
import platform
import sys
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent

NOTES = [
    "- Machine load matters: the ROS figures (round trip, lockstep steps/s) are from the same run and "
    "drop by up to half when other processes share the 2 cores.",
    "- Speed-up over `solve_ivp` at equal accuracy is below the 50x the issue hoped for. At the accuracy "
    "of the fixed-step scheme (about 1e-3 of the dynamic range, set by the first-order torque exchange "
    "that the ROS lockstep uses too) scipy's Radau with step-size control takes large steps, because the "
    "excitation is smooth; the gap grows with excitation bandwidth (turbulence, shear, tower shadow: "
    "about 13x) and with the accuracy asked of the reference. The fixed step is what makes the "
    "simulation real-time capable, deterministic and identical to the distributed ROS run.",
    "- The surface build is paid once per rotor/polar/solver version: later processes read it from "
    "the disk cache (`~/.cache/wt_drivetrain`).",
]


def machine() -> str:
    import os

    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 2**20:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    return f"{cpu}, {os.cpu_count()} cores{mem}, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("only", nargs="*", help="bench module names (default: all)")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(HERE.parents[1]))
    rows, failed = [], []
    for path in sorted(HERE.glob("bench_*.py")):
        if a.only and path.stem not in a.only and path.stem.removeprefix("bench_") not in a.only:
            continue
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        print(f"== {path.stem}", flush=True)
        try:
            spec.loader.exec_module(mod)
            for r in mod.run():
                rows.append((path.stem.removeprefix("bench_"), r))
                print(f"   {r['name']}: {r['value']:.4g} {r['unit']}  {r.get('note', '')}", flush=True)
        except Exception:  # a failing benchmark is reported, the others still run
            traceback.print_exc()
            failed.append(path.stem)
    lines = [
        "# Benchmarks",
        "",
        f"Measured {dt.date.today().isoformat()} on: {machine()}.",
        "Regenerate with `make bench`. Targets are the issues' acceptance figures.",
        "",
        "| topic | benchmark | value | unit | note |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {t} | {r['name']} | {r['value']:.4g} | {r['unit']} | {r.get('note', '')} |" for t, r in rows]
    lines += ["", "## Notes", "", *NOTES]
    if failed:
        lines += ["", "Failed: " + ", ".join(failed)]
    if a.out:
        a.out.write_text("\n".join(lines) + "\n")
        print(f"wrote {a.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
