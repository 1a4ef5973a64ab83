"""Run every test/benchmarks/bench_*.py and write the results to BENCHMARKS.md.

Each module defines ``run() -> list[dict]`` with keys name, value, unit, note.
"""
from __future__ import annotations

import argparse
import datetime as dt
import importlib.util
import os
import platform
import sys
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent

NOTES = [
    "- Machine load matters: the ROS figures (round trip, lockstep steps/s) are from the same run and "
    "drop by up to half when other processes share the 2 cores.",
    "- Speed-up over `solve_ivp` at equal accuracy: scipy's Radau with step-size control takes large steps "
    "when the excitation is smooth, so the ratio depends on the excitation bandwidth and on the accuracy "
    "asked of the reference (both are in the rows). The fixed step is what makes the simulation real-time "
    "capable, deterministic and identical to the distributed ROS run.",
    "- A full run takes ~15 min; the load average at the start of each module is printed beside its name "
    "in the `make bench` log (other work on the machine lowers the speed figures; ratios within one "
    "module compare).",
    "- The surface build is paid once per rotor/polar/solver version: later processes read it from "
    "the disk cache (`~/.cache/wt_drivetrain`).",
]


#: BENCHMARKS.md from this heading on is written by hand and kept by ``make bench``
HAND_MARKER = "## Measured by hand"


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


def host_speed() -> float:
    """Seconds of a 10**7-iteration pure-Python loop on one core, best of 3: how fast this (shared,
    virtual) machine runs right now. The figures of two runs compare only at similar host speed (it was
    seen to vary 5x within a day on the same VM without any load of ours)."""
    import time

    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        s = 0
        for i in range(10_000_000):
            s += i
        best = min(best, time.perf_counter() - t)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("only", nargs="*", help="bench module names (default: all)")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(HERE.parents[1]))
    rows, failed = [], []
    loads: dict[str, float] = {}
    speed0 = host_speed()
    print(f"== host speed: 1e7-iteration Python loop {speed0:.2f} s", flush=True)
    for path in sorted(HERE.glob("bench_*.py")):
        if a.only and path.stem not in a.only and path.stem.removeprefix("bench_") not in a.only:
            continue
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        print(f"== {path.stem} (load average {os.getloadavg()[0]:.1f})", flush=True)
        loads[path.stem.removeprefix("bench_")] = os.getloadavg()[0]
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
        f"Host speed (`run.host_speed`, a 1e7-iteration Python loop, best of 3): {speed0:.2f} s before the "
        f"modules, {host_speed():.2f} s after; compare figures only at similar host speed.",
        "Regenerate with `make bench`. Targets are the issues' acceptance figures.",
        "",
        "| topic | benchmark | value | unit | note |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {t} | {r['name']} | {r['value']:.4g} | {r['unit']} | {r.get('note', '')} |" for t, r in rows]
    lines += ["", "Load average (1 min) when each module started: "
              + ", ".join(f"{k} {v:.1f}" for k, v in loads.items()) + f" ({os.cpu_count()} cores).",
              "", "## Notes", "", *NOTES]
    if failed:
        lines += ["", "Failed: " + ", ".join(failed)]
    if a.out:
        # hand-measured sections (after HAND_MARKER) are the record of earlier work: kept as they are
        hand = ""
        if a.out.exists():
            old = a.out.read_text()
            if HAND_MARKER in old:
                hand = old[old.index(HAND_MARKER):]
        a.out.write_text("\n".join(lines) + "\n" + ("\n" + hand if hand else ""))
        print(f"wrote {a.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
