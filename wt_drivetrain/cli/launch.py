"""``wt-drivetrain launch CONFIG... [--duration S] [--realtime] [--record FILE.mcap] [--controller-command CMD]``:
the ROS system (with controller_node when ``controller.kind`` is reference/rosco)."""
from __future__ import annotations

import argparse
import json


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("launch", help="run the ROS 2 system (one process per node), supervise it, summarise",
                       description="Start aero, generator, drivetrain, clock (and recorder) nodes as separate "
                                   "processes on a fresh ROS_DOMAIN_ID (loopback discovery); end them cleanly "
                                   "on completion, Ctrl-C or any node's death.")
    from ._common import add_config_argument

    add_config_argument(p)
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default simulation.duration)")
    p.add_argument("--realtime", action="store_true", help="real-time mode (default: deterministic lockstep)")
    p.add_argument("--rate", "--real-time-factor", dest="rtf", type=float, default=1.0,
                   help="real-time factor in --realtime mode (default 1)")
    p.add_argument("--record", type=str, default=None, metavar="FILE.mcap", help="record all topics to an MCAP bag")
    p.add_argument("--namespace", default="/wt", help="topic namespace (default /wt)")
    p.add_argument("--timeout", type=float, default=10.0,
                   help="wall seconds a node waits for a missing peer input before stopping the run")
    p.add_argument("--quiet", action="store_true", help="do not echo the nodes' output")
    p.add_argument("--no-controller", action="store_true",
                   help="do not start controller_node even if controller.kind is reference/rosco (yours runs instead)")
    p.add_argument("--controller-command", default=None, metavar="CMD",
                   help="start and supervise your controller with this shell-split command (same ROS environment), "
                        "e.g. 'python -m my_controller.node --ros-args -r __ns:=/wt'; implies --no-controller")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    import shlex
    import sys
    from pathlib import Path

    from . import UsageError
    from ._common import config_from_args
    from ..launcher import Launcher, summary_text

    cfg = config_from_args(args)               # validate first: same messages as every command
    if args.duration is not None:
        from ..coupling.solver import check_duration

        check_duration(args.duration, cfg.simulation.step)
    if not args.rtf > 0:
        raise UsageError(f"--rate {args.rtf!r}: must be > 0")
    if not args.timeout > 0:
        raise UsageError(f"--timeout {args.timeout!r}: must be > 0")
    overrides = {}
    import yaml

    for item in args.overrides:
        k, v = item.split("=", 1)
        overrides[k.strip()] = yaml.safe_load(v)
    record = Path(args.record) if args.record else None
    launcher = Launcher(args.config, duration=args.duration, realtime=args.realtime, real_time_factor=args.rtf,
                        record=record, namespace=args.namespace, overrides=overrides, timeout=args.timeout,
                        quiet=args.quiet,
                        controller=False if (args.no_controller or args.controller_command) else None,
                        external_controller=shlex.split(args.controller_command) if args.controller_command else None)
    res = launcher.run()
    if args.json:
        print(json.dumps({"ok": res.ok, "message": res.message, "codes": res.codes, "wall_s": res.wall_s,
                          "steps": res.steps, "run_wall_s": res.run_wall_s, "steps_per_s": res.steps_per_s,
                          "domain_id": res.domain_id, "bag": str(res.bag) if res.bag else None}, indent=2))
    else:
        print(summary_text(res))
    if res.ok and record is not None:
        from .. import bags

        try:
            inf = bags.info(record)
            print(f"recorded {sum(c for _t, c in inf.topics.values())} messages on {len(inf.topics)} topics, "
                  f"{inf.duration_s:.3f} s", file=sys.stderr if args.json else sys.stdout)
        except bags.BagError as exc:
            print(f"warning: {exc}", file=sys.stderr)
            return 1
    if not res.ok:
        return 130 if res.message.startswith("interrupted") else 1
    return 0
