"""Command-line interface ``wt-drivetrain <command> ...``.

Each command lives in its own module of this package and exposes
``register(subparsers) -> argparse.ArgumentParser`` whose parser has ``func(args) -> int`` as default.
Commands are discovered, so adding a module adds a command.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from ..analysis import AnalysisError
from ..bags import BagError
from ..params import ConfigError


class UsageError(Exception):
    """A command-line value is invalid (exit code 2)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wt-drivetrain",
        description="Wind-turbine drive-train torsional dynamics (paper model, BEM aero, induction generator).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, UsageError, BagError, AnalysisError) as exc:
        print(f"wt-drivetrain {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:
        print(f"wt-drivetrain {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
