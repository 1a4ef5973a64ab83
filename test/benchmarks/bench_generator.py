"""Generator step cost per simulated second at the coupling step (config/paper.yaml simulation.step)."""
from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def _best(fn, repeat=5):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run() -> list[dict]:
    from wt_drivetrain.coupling.contract import GeneratorInput
    from wt_drivetrain.generator import GeneratorComponent, kernel_args_of, operating_speed, simulate_constant_speed
    from wt_drivetrain.params import load_config

    cfg = load_config([ROOT / "config/paper.yaml", ROOT / "config/generating.yaml"],
                      {"generator.events.dip_start": 2.0, "generator.events.dip_duration": 0.2,
                       "generator.events.dip_depth": 0.5})
    dt = cfg.simulation.step
    speed = operating_speed(cfg)
    rows = []
    for model, flag in (("full", 0.0), ("reduced", 1.0)):
        args = (flag,) + kernel_args_of(cfg.generator)[1:]
        for step in (dt, 5e-3):
            n = int(round(10.0 / step))
            st = np.zeros(4)
            simulate_constant_speed(st, 0.0, step, 10, speed, *args)  # compile / load cache
            sec = _best(lambda: simulate_constant_speed(np.zeros(4), 0.0, step, n, speed, *args)) / 10.0
            rows.append({"name": f"kernel loop, {model} model, dt {step * 1e3:g} ms", "value": sec * 1e3,
                         "unit": "ms per simulated s",
                         "note": "njit generator_step_kernel in a compiled loop (fused-solver path), incl. a dip"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = GeneratorComponent(cfg)
    inp = GeneratorInput(speed)
    n = int(round(1.0 / dt))

    def py_loop():
        for k in range(n):
            g.step(k * dt, dt, inp)

    py_loop()
    rows.append({"name": f"GeneratorComponent.step, {cfg.generator.model} model, dt {dt * 1e3:g} ms",
                 "value": _best(py_loop, 3) * 1e3, "unit": "ms per simulated s",
                 "note": "Python step() with outputs (node path)"})
    return rows


if __name__ == "__main__":
    for r in run():
        print(f"{r['name']}: {r['value']:.4g} {r['unit']}  ({r['note']})")
