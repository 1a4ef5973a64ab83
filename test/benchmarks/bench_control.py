"""Closed-loop runner cost (reference and ROSCO controllers, 1 ms physics, 10 ms control)."""
from __future__ import annotations

import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def run() -> list[dict]:
    from wt_drivetrain.coupling.controlled import run_controlled
    from wt_drivetrain.params import load_config

    out = []
    for kind in ("reference", "rosco"):
        cfg = load_config([ROOT / "config/paper.yaml", ROOT / "config/controlled.yaml"],
                          {"controller.kind": kind, "simulation.duration": 20.0})
        try:
            run_controlled(cfg)  # compile / load caches
            r = run_controlled(cfg)
        except (ImportError, OSError) as exc:
            out.append({"name": f"controlled_{kind}_rtf", "value": float("nan"), "unit": "x real time",
                        "note": f"skipped: {exc}"})
            continue
        out.append({"name": f"controlled_{kind}_rtf", "value": r.real_time_factor, "unit": "x real time",
                    "note": "coupling.controlled loop (numba interval + Python controller every 10 steps), 20 s"})
    return out


if __name__ == "__main__":
    for row in run():
        print(row)
