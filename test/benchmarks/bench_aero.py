"""Aerodynamics timings: direct BEM solve, surface build, surface lookup, fused step kernel."""
from __future__ import annotations

import math
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _best(fn, n, repeat=5):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def run() -> list[dict]:
    from wt_drivetrain.aero import surface as surface_mod
    from wt_drivetrain.aero.bem import solve
    from wt_drivetrain.aero.component import AeroComponent, aero_step_kernel
    from wt_drivetrain.params import load_config

    cfg = load_config(ROOT / "config" / "paper.yaml")
    solve(cfg)
    t_solve = _best(lambda: solve(cfg), 200)
    comp = AeroComponent(cfg)
    import os

    surface_mod._CACHE.clear()
    saved = os.environ.get("WT_DRIVETRAIN_CACHE")
    os.environ["WT_DRIVETRAIN_CACHE"] = "off"  # time the solve, not the disk cache
    try:
        t0 = time.perf_counter()
        surf = surface_mod.build_surface(cfg)
        t_build = time.perf_counter() - t0
    finally:
        if saved is None:
            os.environ.pop("WT_DRIVETRAIN_CACHE")
        else:
            os.environ["WT_DRIVETRAIN_CACHE"] = saved
    surface_mod._CACHE.clear()
    t0 = time.perf_counter()
    surface_mod.build_surface(cfg)
    t_cached = time.perf_counter() - t0
    args = comp.kernel_args()
    omega = 18 * math.pi / 30
    t_kernel = _best(lambda: aero_step_kernel(1.0, omega, 0.3, 2.0, *args), 20000)
    t_lookup = _best(lambda: surf.lookup(8.8, 2.0), 2000)
    n = surf.cp.size
    return [
        {"name": "aero: direct BEM solve (30 elements)", "value": t_solve * 1e6, "unit": "us",
         "note": "wt_drivetrain.aero.bem.solve at the paper point, Python wrapper + njit kernel"},
        {"name": "aero: Cp/Cq/Ct surface build", "value": t_build, "unit": "s",
         "note": f"{n} grid points (lambda 0..20 x pitch -10..90), numba parallel, disk cache off"},
        {"name": "aero: Cp/Cq/Ct surface from the disk cache", "value": t_cached * 1e3, "unit": "ms",
         "note": "what every later process pays (cache keyed by inputs + solver source)"},
        {"name": "aero: step kernel (surface lookup + wind)", "value": t_kernel * 1e9, "unit": "ns",
         "note": "aero_step_kernel called from Python (3 blades, bilinear); less inside a fused loop"},
        {"name": "aero: surface lookup (Python API)", "value": t_lookup * 1e6, "unit": "us",
         "note": "CoefficientSurface.lookup, scalar call"},
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
