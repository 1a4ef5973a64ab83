"""Command-line interface ``wt-drivetrain <command> ...``.

Each command lives in its own module of this package and exposes
``register(subparsers) -> argparse.ArgumentParser`` whose parser has ``func(args) -> int`` as default.
Commands are discovered, so adding a module adds a command.
"""
from __future__ import annotations

import argparse
import errno
import importlib
import os
import pkgutil
import sys
import time
import traceback


class UsageError(Exception):
    """A command-line value is invalid (exit code 2)."""


#: errno values that describe the user's environment (a path, a full disk, permissions), not a bug
_USER_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EACCES, errno.EPERM, errno.EROFS, errno.EISDIR,
                errno.ENOTDIR, errno.ENOENT, errno.EEXIST, errno.ENAMETOOLONG, errno.ELOOP, errno.ETXTBSY,
                errno.ENXIO, errno.EIO}

#: errno values of a failed write (the output it was writing is incomplete)
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO}


def _loaded_errors() -> tuple[type[BaseException], ...]:
    """The user-input errors of the bag and analysis modules, if a command imported them (they are not
    imported up front: ``wt-drivetrain --help`` and the config commands need neither)."""
    out = []
    for module, name in (("wt_drivetrain.bags", "BagError"), ("wt_drivetrain.analysis", "AnalysisError")):
        m = sys.modules.get(module)
        if m is not None and hasattr(m, name):
            out.append(getattr(m, name))
    return tuple(out)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wt-drivetrain",
        description="Wind-turbine drive-train torsional dynamics (paper model, BEM aero, induction generator).",
    )
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an internal error (also accepted after the command)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        module.register(sub)
    parser._wt_commands = sub.choices  # the command parsers, for the shared checks of _common
    return parser


def _os_error_text(exc: OSError, args) -> str:
    """'--out DIR: cannot write DIR/run.mcap (No space left on device)': the path, and the flag if known."""
    from ._common import output_flag_of

    what = exc.strerror or str(exc)
    path = exc.filename
    flag = output_flag_of(args, path)
    if path is None:
        return f"{flag + ': ' if flag else ''}write failed ({what})"
    return f"{flag + ': ' if flag else ''}cannot access {path} ({what})"


def main(argv: list[str] | None = None) -> int:
    """Run one command; exit codes: 0 done, 2 bad input (any user input: one line naming it, no traceback),
    1 internal error (one line and a hint to rerun with ``--debug``), 130 interrupted, 141 broken pipe."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if [a for a in argv if a != "--debug"][:1] == ["launch"]:
        # the node zygote's imports overlap the parser's and the checks (docs/ros.md "Start-up and exit")
        from ..launcher import discard_early_zygote, start_zygote_early

        start_zygote_early()
        try:
            return _main(argv)
        finally:
            discard_early_zygote()      # not taken by a launcher (bad input, --help): ended
    return _main(argv)


def _main(argv: list[str]) -> int:
    # imported here, not with this module: ``wt-drivetrain launch`` starts its node zygote first (main)
    from ..params import ConfigError

    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    parser = build_parser()
    args = parser.parse_args(argv)
    command = f"wt-drivetrain {args.command}"
    started = time.time()
    try:
        from ._common import check_args

        check_args(parser._wt_commands[args.command], args)
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, inside the handlers, not at interpreter exit
        return code
    except (ConfigError, UsageError, *_loaded_errors()) as exc:   # evaluated when an exception is matched
        print(f"{command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (``| head``): not a success; keep Python from complaining at exit
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        if exc.errno not in _USER_ERRNOS:
            return _internal(command, exc, debug)
        if debug:
            traceback.print_exception(exc)
        removed = _remove_partial(args, started) if exc.errno in _WRITE_ERRNOS else ""
        print(f"{command}: error: {_os_error_text(exc, args)}{removed}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{command}: error: out of memory", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - an internal error: one line (traceback with --debug)
        return _internal(command, exc, debug)


def _remove_partial(args, started: float) -> str:
    """Remove the output files (file arguments) this run created or truncated before a write failed."""
    from pathlib import Path

    from ._common import OUTPUT_ARGS

    removed = []
    for dest, (kind, _suffixes) in OUTPUT_ARGS.items():
        value = getattr(args, dest, None)
        if kind != "file" or dest == "record" or value is None or isinstance(value, bool):  # a bag is recoverable
            continue
        path = Path(value)
        try:
            if path.is_file() and path.stat().st_mtime >= started - 1.0:
                path.unlink()
                removed.append(str(path))
        except OSError:
            continue
    return f"; partial {', '.join(removed)} removed" if removed else ""


def _internal(command: str, exc: BaseException, debug: bool) -> int:
    if debug:
        traceback.print_exception(exc)
    text = str(exc).splitlines()[0] if str(exc) else ""
    print(f"{command}: internal error: {type(exc).__name__}{': ' + text if text else ''}"
          + ("" if debug else " (run with --debug for the traceback; please report it)"), file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
