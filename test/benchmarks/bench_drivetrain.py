"""Drive-train benchmarks: assembly + modal analysis, exact discretisation, the numba step kernel."""
from __future__ import annotations

import time
from pathlib import Path

import numba
import numpy as np

from wt_drivetrain.coupling.contract import DrivetrainInput
from wt_drivetrain.drivetrain import DrivetrainComponent, assemble, discretize, modal_analysis
from wt_drivetrain.drivetrain.component import drivetrain_step_kernel
from wt_drivetrain.params import load_config

PAPER_YAML = Path(__file__).resolve().parents[2] / "config" / "paper.yaml"


def _best(fn, repeat: int = 5, number: int = 1) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


@numba.njit(cache=True)
def _fused_loop(x, Ad, b_aero, b_gen, n, torque_aero, torque_gen):
    for _ in range(n):
        drivetrain_step_kernel(x, Ad, b_aero, b_gen, torque_aero, torque_gen)


def run() -> list[dict]:
    cfg = load_config(PAPER_YAML)
    model = assemble(cfg, "kinematic")
    out = []
    t = _best(lambda: modal_analysis(assemble(cfg, "paper")), number=20)
    out.append(dict(name="drivetrain assemble + modal_analysis (paper)", value=t * 1e3, unit="ms",
                    note="8x8 scipy.linalg.eigh(C, J) + energy shares"))
    t = _best(lambda: discretize(model, 1e-3), number=20)
    out.append(dict(name="drivetrain discretize (expm 24x24)", value=t * 1e3, unit="ms",
                    note="exact ZOH, once per dt"))
    comp = DrivetrainComponent(cfg, "kinematic")
    Ad, ba, bg = comp.matrices(1e-3)
    x = np.zeros(16)
    n = 200_000
    _fused_loop(x, Ad, ba, bg, 10, 1e5, -3e3)                 # compile / load cache
    t = _best(lambda: _fused_loop(x, Ad, ba, bg, n, 1e5, -3e3), repeat=3)
    out.append(dict(name="drivetrain_step_kernel in a compiled loop", value=t / n * 1e9, unit="ns/step",
                    note="16x16 mat-vec + 2 input columns, as fused by the in-process solver"))
    inp = DrivetrainInput(1e5, -3e3)
    m = 20_000
    comp.step(0.0, 1e-3, inp)
    t = _best(lambda: [comp.step(0.0, 1e-3, inp) for _ in range(m)], repeat=3)
    out.append(dict(name="DrivetrainComponent.step from Python", value=t / m * 1e6, unit="us/step",
                    note="kernel + dispatch + DrivetrainOutput"))
    return out


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']:<48} {row['value']:10.3f} {row['unit']:<8} {row['note']}")
