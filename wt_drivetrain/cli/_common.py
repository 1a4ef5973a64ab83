"""Helpers shared by the CLI commands."""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from ..params import Config, load_config


def add_config_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, nargs="+",
                        help="ROS 2 parameter file(s), e.g. config/paper.yaml; later files override earlier")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a parameter, e.g. --set drivetrain.model=paper (YAML value)")


def config_from_args(args: argparse.Namespace) -> Config:
    import yaml

    from . import UsageError

    overrides = {}
    for item in args.overrides:
        if "=" not in item:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. simulation.step=0.0005")
        key, value = item.split("=", 1)
        parsed = yaml.safe_load(value)
        if isinstance(parsed, str):  # YAML 1.1 reads '2.02e9' (no sign in the exponent) as a string
            try:
                parsed = float(parsed)
            except ValueError:
                pass
        overrides[key.strip()] = parsed
    return load_config(args.config, overrides)


def _clean(obj: Any) -> Any:
    """JSON-safe: numpy scalars/arrays to Python, NaN/inf to None (JSON has no NaN)."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def print_json(obj: Any) -> None:
    print(json.dumps(_clean(obj), indent=2))


def ensure_outdir(path: Path) -> Path:
    """Create ``path`` (and parents); a clear error if it cannot be written."""
    from . import UsageError

    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"--out {path}: output directory not writable ({exc.strerror})") from exc
    return path
