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


def parse_overrides(items) -> dict[str, Any]:
    """``--set KEY=VALUE`` items -> {dotted key: value}; the value is read as rcl reads ``-p key:=value``
    (:func:`wt_drivetrain.params.parse_yaml`). UsageError naming the item for a malformed one."""
    from ..params import ConfigError, parse_yaml
    from . import UsageError

    overrides: dict[str, Any] = {}
    for item in items or ():
        if "=" not in item:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. --set simulation.step=0.0005")
        key, value = item.split("=", 1)
        key = key.strip()
        if not key or any(not part or not part.replace("_", "").isalnum() for part in key.split(".")):
            raise UsageError(f"--set {item!r}: KEY must be a dotted parameter name such as drivetrain.inertia_hub")
        if not value.strip():
            raise UsageError(f"--set {item!r}: no value after '=' (e.g. --set {key}=1.0)")
        try:
            parsed = parse_yaml(value, f"--set {item!r}")
        except ConfigError as exc:
            raise UsageError(str(exc)) from None
        if key in overrides:
            raise UsageError(f"--set {key}: given twice ({overrides[key]!r} and {parsed!r})")
        for other in overrides:
            if other.startswith(key + ".") or key.startswith(other + "."):
                raise UsageError(f"--set {other} and --set {key}: one is inside the other; give only one")
        overrides[key] = parsed
    return overrides


def config_from_args(args: argparse.Namespace) -> Config:
    return load_config(args.config, parse_overrides(args.overrides))


# ---------------------------------------------------------------------------------------------------
# Checks of every command's arguments, run by the dispatcher before the command (no per-command code).

#: float/int flags by destination: (lower bound, inclusive?) -- every float flag must be finite
_FLAG_RULES: dict[str, tuple[float, bool]] = {
    "duration": (0.0, False), "step": (0.0, False), "rtf": (0.0, False), "rate": (0.0, False),
    "timeout": (0.0, False), "skip": (0.0, True), "wait": (0.0, True), "split_size": (0.0, True),
    "split_duration": (0.0, True), "every": (1, True), "elements": (2, True),
}
#: per command (command, dest) -> the config key whose range the flag has (it overrides that key)
_COMMAND_KEY_RULES = {("aero", "wind"): "operating.wind_speed", ("aero", "rpm"): "operating.rotor_speed",
                      ("aero", "pitch"): "operating.pitch"}
#: generator --rpm: either direction, at most this many rpm (50 x the paper machine's 1500 rpm synchronous)
GENERATOR_RPM_MAX = 75_000.0


def _range_error(command: str, dest: str, value: float) -> str | None:
    """Text of the range violated by a flag with a range of its own, None if within it."""
    key = _COMMAND_KEY_RULES.get((command, dest))
    if key is not None:
        import dataclasses

        from ..params.core import rule_of

        section, name = key.split(".")
        rule = rule_of(next(f for f in dataclasses.fields(_section_class(section)) if f.name == name))
        try:
            rule.check(key, value)
        except ValueError:
            return f"out of range, allowed {rule.range_text()} [{rule.unit}] (the range of {key})"
        return None
    if (command, dest) == ("generator", "rpm") and not abs(value) <= GENERATOR_RPM_MAX:
        return f"out of range, allowed |rpm| <= {GENERATOR_RPM_MAX:g}"
    return None


def _section_class(section: str):
    import typing

    from ..params import Config

    return typing.get_type_hints(Config)[section]
#: flags that set a config key (named in the message too)
_CONFIG_KEYS = {(c, d): f"simulation.{d}" for c in ("simulate", "launch") for d in ("duration", "step")}
#: output arguments: dest -> (kind, allowed suffixes or None)
OUTPUT_ARGS: dict[str, tuple[str, tuple[str, ...] | None]] = {
    "out": ("dir", None), "plot": ("file", (".png", ".pdf", ".svg")), "curve": ("file", (".png", ".pdf", ".svg")),
    "transient": ("file", (".png", ".pdf", ".svg")), "cp_curve": ("file", (".png", ".pdf", ".svg")),
    "cp_table": ("file", (".csv",)), "record": ("file", (".mcap",)),
}
#: the commands whose --out is a directory (another command's --out may be a file: not checked here)
_OUT_DIR_COMMANDS = frozenset(("simulate", "analyze", "report"))
#: input file arguments: dest -> what
INPUT_ARGS = {"config": "config file", "bag": "MCAP file"}
_ARTICLE = {"MCAP file": "an", "config file": "a"}


def _flag(parser: argparse.ArgumentParser, dest: str) -> str:
    for action in parser._actions:
        if action.dest == dest:
            return max(action.option_strings, key=len) if action.option_strings else action.metavar or dest
    return "--" + dest.replace("_", "-")


def check_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Shared checks of every command (the dispatcher calls this after parsing):

    * every float flag is finite, the known ones in range (``--duration``/``--step``/``--rate``/``--timeout``
      > 0, ``--skip``/``--wait``/split sizes >= 0, ...);
    * ``--set`` items are well formed (:func:`parse_overrides`);
    * input files exist and are files, not directories (``config``, ``bag``);
    * output paths: a file argument is not a directory and its directory exists; a directory argument is
      not an existing file; known file kinds have their suffix (``.png``, ``.csv``, ``.mcap``).
    """
    from . import UsageError

    command = args.command
    for action in parser._actions:
        dest = action.dest
        value = getattr(args, dest, None)
        if action.type in (float, int) and isinstance(value, (int, float)) and not isinstance(value, bool):
            flag = _flag(parser, dest)
            if not math.isfinite(value):
                raise UsageError(f"{flag} {value!r}: must be a finite number")
            text = _range_error(command, dest, value)
            if text is not None:
                raise UsageError(f"{flag} {value!r}: {text}")
            rule = None if (command, dest) in _COMMAND_KEY_RULES else _FLAG_RULES.get(dest)
            if rule is not None:
                lo, inclusive = rule
                if not (value >= lo if inclusive else value > lo):
                    key = _CONFIG_KEYS.get((command, dest))
                    what = f" ({key} = {value!r})" if key else ""
                    raise UsageError(f"{flag} {value!r}{what}: out of range, allowed {'>=' if inclusive else '>'} {lo:g}")
    if getattr(args, "overrides", None):
        parse_overrides(args.overrides)
    namespace = getattr(args, "namespace", None)
    if isinstance(namespace, str):            # rclpy's own rules (the launcher's check; one message)
        from ..launcher import LaunchError, validate_namespace

        try:
            validate_namespace(namespace)
        except LaunchError as exc:
            raise UsageError(str(exc)) from None
    command_line = getattr(args, "controller_command", None)
    if isinstance(command_line, str):
        import shlex
        import shutil

        try:
            words = shlex.split(command_line)
        except ValueError as exc:
            raise UsageError(f"--controller-command {command_line!r}: {exc}") from None
        if not words:
            raise UsageError("--controller-command '': empty command")
        if shutil.which(words[0]) is None:
            raise UsageError(f"--controller-command {command_line!r}: program {words[0]!r} not found "
                             "(not on PATH, or not an executable file)")
    for dest, (kind, suffixes) in OUTPUT_ARGS.items():
        value = getattr(args, dest, None)
        if not isinstance(value, (str, Path)):     # e.g. sweep's --transient is a duration, not a file
            continue
        path = Path(value)
        flag = _flag(parser, dest)
        if kind == "dir":
            if command not in _OUT_DIR_COMMANDS:
                continue
            if path.exists() and not path.is_dir():
                raise UsageError(f"{flag} {path}: exists and is not a directory (an output directory is expected)")
            continue
        if path.is_dir() or str(value).endswith("/"):
            raise UsageError(f"{flag} {path}: is a directory, expected a file name")
        if suffixes and path.suffix.lower() not in suffixes and not (".png" not in suffixes and _is_device(path)):
            raise UsageError(f"{flag} {path}: expected a file name ending in {' or '.join(suffixes)}")
        parent = path.parent
        if not parent.is_dir():
            raise UsageError(f"{flag} {path}: directory {parent} does not exist")
    for dest, what in INPUT_ARGS.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        for path in (value if isinstance(value, (list, tuple)) else [value]):
            path = Path(path)
            label = _flag(parser, dest)
            if path.is_dir() and what == "MCAP file":
                # a bag directory (rosbag2's layout: metadata.yaml beside the .mcap; simulate --out's run.mcap)
                found = sorted(path.glob("*.mcap"))
                if len(found) != 1:
                    raise UsageError(f"{label} {path}: is a directory with {len(found) or 'no'} MCAP file"
                                     f"{'s' if len(found) != 1 else ''}"
                                     + (f" ({', '.join(p.name for p in found[:5])}{', ...' if len(found) > 5 else ''}:"
                                        " give one of them)" if found else
                                        " (expected an MCAP file, or a bag directory holding one)"))
                setattr(args, dest, type(value)(found[0]))
                continue
            if path.is_dir():
                raise UsageError(f"{label} {path}: is a directory, expected {_ARTICLE.get(what, 'a')} {what}")
            if not path.exists():
                raise UsageError(f"{label} {path}: no such file ({what})")


def _is_device(path: Path) -> bool:
    import stat

    try:
        return stat.S_ISCHR(path.stat().st_mode)
    except OSError:
        return False


def output_flag_of(args: argparse.Namespace, path) -> str | None:
    """The output flag whose value is (or contains) ``path``; the only output flag given if ``path`` is None."""
    given = []
    for dest in OUTPUT_ARGS:
        value = getattr(args, dest, None)
        if value is None or isinstance(value, bool):
            continue
        flag = "--" + dest.replace("_", "-")
        given.append(f"{flag} {value}")
        if path is not None:
            try:
                p, v = Path(str(path)).resolve(), Path(str(value)).resolve()
            except (OSError, RuntimeError):
                continue
            if p == v or v in p.parents:
                return f"{flag} {value}"
    if path is None and len(given) == 1:
        return given[0]
    return None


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
