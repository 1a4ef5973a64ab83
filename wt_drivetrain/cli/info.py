"""``wt-drivetrain info FILE.mcap``: topics, types, message counts, duration (also of truncated bags)."""
from __future__ import annotations

import argparse


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("info", help="topics, types, counts and duration of an MCAP bag")
    p.add_argument("bag", help="MCAP file, or a bag directory holding one (rosbag2's layout, simulate --out)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--quick", action="store_true",
                   help="the summary only: do not read the chunks to check them for damage")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from . import UsageError
    from ._common import print_json
    from .. import bags, schema

    try:
        inf = bags.info(args.bag, verify=not args.quick)
    except bags.BagError as exc:
        raise UsageError(str(exc)) from None
    ours = {schema.topic_name(k) for k in schema.TOPIC_BY_KEY}
    foreign = sorted(t for t in inf.topics if t not in ours and not t.endswith(tuple(x.name for x in schema.TOPICS)))
    if args.json:
        print_json({"path": str(inf.path), "duration_s": inf.duration_s, "start_ns": inf.start_ns,
                    "end_ns": inf.end_ns, "complete": inf.report.complete, "messages": inf.report.messages,
                    "from_summary": inf.from_summary, "error": inf.report.error,
                    "lost_chunks": [{"offset": c.offset, "start_ns": c.start_ns, "end_ns": c.end_ns,
                                     "messages": c.messages, "reason": c.reason} for c in inf.report.lost],
                    "topics": {t: {"type": ty, "count": c} for t, (ty, c) in sorted(inf.topics.items())},
                    "foreign_topics": foreign})
        return 0
    print(f"file:      {inf.path}")
    print(f"duration:  {inf.duration_s:.6f} s  ({inf.start_ns / 1e9:.6f} .. {inf.end_ns / 1e9:.6f} s sim time)")
    print(f"messages:  {inf.report.messages}" + ("" if inf.report.complete else f"  (TRUNCATED OR DAMAGED: {inf.report.error})"))
    if inf.report.lost:
        print(inf.report.describe().splitlines()[0])
    w = max(len(t) for t in inf.topics)
    # channels without messages are listed with count 0
    for t, (ty, c) in sorted(inf.topics.items()):
        print(f"  {t:<{w}}  {ty:<38} {c:>9}" + ("  (not a wt_drivetrain topic)" if t in foreign else ""))
    return 0
