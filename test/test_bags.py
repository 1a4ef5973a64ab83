"""MCAP writing/reading: rosbag2 layout, independent read-back with rosbags, truncation recovery."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from wt_drivetrain import bags, schema


def _write_sample(path: Path, n: int = 2000) -> list[float]:
    values = []
    with bags.BagWriter(path, chunk_size=4096) as w:
        for k in range(n):
            t = k * 1_000_000
            v = 0.001 * k
            values.append(v)
            w.write(schema.topic_name("joint_states"), schema.JOINT_STATE,
                    schema.joint_state(t, ["hub", "generator"], [v, 2 * v], [1.0, 2.0], [0.0, -1.0]), t)
            w.write(schema.topic_name("aero_wrench"), schema.WRENCH_STAMPED, schema.wrench_stamped(t, 1e5 + v, 2e4), t)
    return values


def test_rosbag2_layout_and_independent_reader(tmp_path):
    p = tmp_path / "run.mcap"
    values = _write_sample(p)
    from mcap.reader import make_reader

    with open(p, "rb") as f:
        r = make_reader(f)
        header = r.get_header()
        summary = r.get_summary()
    assert header.profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert summary.chunk_indexes and summary.statistics.message_count == 2 * len(values)
    for c in summary.channels.values():
        qos = yaml.safe_load(c.metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == "reliable"
    js_schema = next(s for s in summary.schemas.values() if s.name == schema.JOINT_STATE)
    assert b"MSG: std_msgs/Header" in js_schema.data and b"float64[] position" in js_schema.data

    from rosbags.highlevel import AnyReader

    got = []
    with AnyReader([p]) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype == schema.JOINT_STATE:
                got.append((t, msg.position[0]))
                assert list(msg.name) == ["hub", "generator"]
                assert t == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert [v for _, v in got] == values
    assert [t for t, _ in got] == sorted(t for t, _ in got)


def test_truncated_bag_recovers_complete_chunks(tmp_path):
    p = tmp_path / "run.mcap"
    _write_sample(p)
    total = bags.info(p).report.messages
    cut = tmp_path / "cut.mcap"
    data = p.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    report = bags.ReadReport(cut)
    n = sum(1 for _ in bags.read_messages(cut, report=report))
    assert not report.complete and "truncated" in report.describe()
    # chunks are 4 KiB: all but the last (partial) chunk come back
    assert 0.5 * total < n < total


def test_bad_bags(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap at all")
    with pytest.raises(bags.BagError, match="not an MCAP file"):
        bags.info(junk)
    empty = tmp_path / "empty.mcap"
    bags.BagWriter(empty).close()
    with pytest.raises(bags.BagError, match="no messages"):
        bags.info(empty)
    with pytest.raises(bags.BagError, match="cannot read"):
        bags.info(tmp_path / "missing.mcap")
