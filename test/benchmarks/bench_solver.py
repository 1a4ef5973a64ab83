"""Coupled in-process solver (issue 5): real-time factor, speed-up over solve_ivp, memory."""
from __future__ import annotations

import json
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

CONFIGS = [REPO / "config" / "paper.yaml", REPO / "config" / "generating.yaml"]


def _sim(duration, **over):
    from wt_drivetrain.coupling.solver import Simulation
    from wt_drivetrain.params import load_config

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Simulation(load_config(CONFIGS, over), duration)


def real_time_factor() -> dict:
    _sim(1.0, **{"wind.kind": "turbulent"}).run()  # JIT warm-up (compiled kernels are cached on disk)
    best = 0.0
    for _ in range(3):
        r = _sim(60.0, **{"wind.kind": "turbulent"}).run()
        best = max(best, r.real_time_factor)
    return {"name": "real-time factor, paper turbine, 1 ms step, turbulent wind (60 s)", "value": best,
            "unit": "x real time", "note": "target >= 300x on one core; fused numba loop, best of 3"}


SCENARIOS = {
    "wind step 6 -> 8 m/s": {"wind.kind": "step", "wind.change_time": 0.2, "wind.change": 2.0},
    "turbulent wind + shear + tower shadow (3P)": {"wind.kind": "turbulent", "wind.shear_exponent": 0.2,
                                                   "wind.tower_shadow": True},
}


def speedup_vs_solve_ivp(label: str, over: dict) -> list[dict]:
    from test.reference_model import solve_reference

    T = 2.0
    t_eval = np.arange(2001) * 1e-3
    sim = _sim(T, **over)
    ref = solve_reference(sim, T, t_eval, rtol=1e-11, atol=1e-13)
    lss = sim.model.element("lss")
    lss_ref = lss.load(ref.y[:8].T)
    dyn = np.max(np.abs(lss_ref - lss_ref[0]))
    _sim(T, **over).run()  # warm
    ours_wall = np.inf
    for _ in range(5):  # best of 5 (the machine may be shared)
        sim = _sim(T, **over)
        t0 = time.perf_counter()
        ours = sim.run()
        ours_wall = min(ours_wall, time.perf_counter() - t0)
    err = np.max(np.abs(ours.load("lss") - lss_ref)) / dyn
    # the cheapest solve_ivp setting that is at least as accurate as ours
    found = None
    for method in ("Radau", "LSODA", "BDF"):
        for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
            s = _sim(T, **over)
            t0 = time.perf_counter()
            try:
                sol = solve_reference(s, T, t_eval, rtol=rtol, atol=rtol * 1e-3, method=method, max_step=np.inf)
            except RuntimeError:
                continue
            wall = time.perf_counter() - t0
            e = np.max(np.abs(lss.load(sol.y[:8].T) - lss_ref)) / dyn
            if e <= err:
                if found is None or wall < found[0]:
                    found = (wall, method, rtol, e)
                break
    rows = [{"name": f"solver error vs tight solve_ivp reference (LSS torque, 1 ms), {label}", "value": err,
             "unit": "of dynamic range", "note": "2 s; reference Radau rtol 1e-11"}]
    if found:
        rows.append({"name": f"speed-up over solve_ivp at equal accuracy, {label}", "value": found[0] / ours_wall,
                     "unit": "x", "note": f"target >= 50x; fastest solve_ivp reaching our error: {found[1]} "
                                          f"rtol {found[2]:g} ({found[0]:.2f} s vs ours {ours_wall * 1e3:.1f} ms)"})
    return rows


def memory_600s() -> dict:
    code = (
        "import resource, sys, warnings; warnings.simplefilter('ignore');"
        f"sys.path.insert(0, {str(REPO)!r});"
        "from test.benchmarks.bench_solver import _sim;"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss;"
        "r = _sim(600.0, **{'wind.kind': 'turbulent'}).run();"
        "after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss;"
        "import json; print(json.dumps({'peak_mib': after / 1024, 'delta_mib': (after - before) / 1024, "
        "'rtf': r.real_time_factor}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    d = json.loads(out.stdout.strip().splitlines()[-1])
    return {"name": "peak memory, 600 s run at 1 ms (turbulent)", "value": d["peak_mib"], "unit": "MiB",
            "note": f"process peak RSS; the run itself added {d['delta_mib']:.0f} MiB "
                    f"(full-rate series in memory), {d['rtf']:.0f}x real time"}


def mcap_write() -> dict:
    import tempfile

    r = _sim(30.0, **{"wind.kind": "turbulent"}).run()
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        p = r.write_mcap(Path(d) / "run.mcap")
        wall = time.perf_counter() - t0
        size = p.stat().st_size
    n = 8 * len(r.t)
    return {"name": "MCAP output of a 30 s run (8 topics at 1 kHz)", "value": n / wall, "unit": "messages/s",
            "note": f"{wall:.2f} s, {size / 2**20:.1f} MiB (zstd)"}


def run() -> list[dict]:
    rows = [real_time_factor()]
    for label, over in SCENARIOS.items():
        rows += speedup_vs_solve_ivp(label, over)
    return rows + [memory_600s(), mcap_write()]


if __name__ == "__main__":
    for row in run():
        print(row)
