"""MCAP bags in the rosbag2 layout (profile ``ros2``, ``ros2msg`` schemas, ``cdr`` messages).

Written with the PyPI ``mcap`` writer (chunked, zstd, message indexes, summary with statistics);
messages are either CDR bytes straight from rclpy (:meth:`BagWriter.write_raw`, the recorder) or
dicts encoded by ``mcap_ros2`` (:meth:`BagWriter.write`, the in-process solver).  A standalone
``.mcap`` file plays with ``ros2 bag play`` (rosbag2_storage_mcap) and opens in Foxglove.

Reading is tolerant: a file cut short by SIGKILL (no summary, last chunk incomplete) is read with the
streaming reader up to the last complete record, and the result says how much was recovered.
"""
from __future__ import annotations

import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator

import numpy as np

from . import schema

#: rosbag2 metadata-version-9 QoS text (strings as ``rmw_qos_*_policy_to_str``), infinite durations
_INF = {"sec": 9223372036, "nsec": 854775807}


def qos_yaml(*, reliability: str = "reliable", durability: str = "volatile", depth: int = 100,
             history: str = "keep_last") -> str:
    """The ``offered_qos_profiles`` channel metadata rosbag2 uses to re-create publishers on playback."""
    import yaml

    profile = {
        "history": history, "depth": depth, "reliability": reliability, "durability": durability,
        "deadline": dict(_INF), "lifespan": dict(_INF), "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INF), "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False)


class BagError(ValueError):
    """Not an MCAP file, or not one of ours (clear message for the CLI)."""


class BagWriter:
    """Write one MCAP file; channels and schemas are registered on first use of a topic.

    Use as a context manager or call :meth:`close`; ``flush_every`` chunks are written as they fill,
    so a killed process leaves every complete chunk readable.
    """

    def __init__(self, path: str | Path, *, chunk_size: int = 256 * 1024, compression: str = "zstd",
                 metadata: dict[str, str] | None = None):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: BinaryIO = open(self.path, "wb")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot write bag ({exc.strerror})") from exc
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in comp:
            raise BagError(f"compression = {compression!r}: allowed zstd, lz4, none")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=comp[compression])
        self._writer.start(profile="ros2", library="wt_drivetrain")
        if metadata:
            self._writer.add_metadata("wt_drivetrain", {str(k): str(v) for k, v in metadata.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._encoders: dict[str, Any] = {}
        self.counts: dict[str, int] = defaultdict(int)
        self._closed = False

    def channel(self, topic: str, msg_type: str, qos: str | None = None) -> int:
        """Channel id of ``topic`` (registering schema and channel the first time)."""
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        sid = self._schemas.get(msg_type)
        if sid is None:
            sid = self._writer.register_schema(
                name=msg_type, encoding="ros2msg", data=schema.message_definition(msg_type).encode())
            self._schemas[msg_type] = sid
        cid = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=sid,
            metadata={"offered_qos_profiles": qos if qos is not None else qos_yaml()})
        self._channels[topic] = cid
        return cid

    def write_raw(self, topic: str, msg_type: str, data: bytes, log_time_ns: int,
                  publish_time_ns: int | None = None, qos: str | None = None) -> None:
        """Write CDR bytes (e.g. from an rclpy ``raw=True`` subscription)."""
        cid = self.channel(topic, msg_type, qos)
        seq = self.counts[topic]
        self._writer.add_message(channel_id=cid, log_time=int(log_time_ns),
                                 publish_time=int(publish_time_ns if publish_time_ns is not None else log_time_ns),
                                 sequence=seq, data=data)
        self.counts[topic] = seq + 1

    def write(self, topic: str, msg_type: str, message: dict, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Encode a message dict (see :mod:`wt_drivetrain.schema`) to CDR and write it."""
        enc = self._encoders.get(msg_type)
        if enc is None:
            from mcap_ros2._dynamic import serialize_dynamic

            enc = serialize_dynamic(msg_type, schema.message_definition(msg_type))[msg_type]
            self._encoders[msg_type] = enc
        self.write_raw(topic, msg_type, enc(message), log_time_ns, publish_time_ns)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class CdrTemplate:
    """Fast CDR encoding of messages of one fixed layout (same strings, same array lengths).

    The library encoder (``mcap_ros2``) encodes one example whose numeric leaves are replaced by
    unique sentinels; the byte offset of every leaf is then located in that encoding.  The layout
    (alignment, lengths, strings, zero padding) therefore always comes from the library; only
    fixed-size numbers are patched.  Raises ``ValueError`` if a sentinel is not found exactly once.

    Two uses of the same offsets:

    * bulk (the in-process solver's MCAP, analysis): :meth:`render` writes a whole table of values
      into copies of the example bytes, :meth:`parse` reads such a table back;
    * one message patched in place (the nodes' raw publish): :meth:`view` is a numpy float64 view of
      a float field or a whole float array (``'position'``, ``'wrench.torque.x'``) into the template's
      own buffer, :meth:`stamp` sets the header stamp, :meth:`data` is the CDR bytes to publish.  The
      buffer is placed so that the float64 fields are 8-byte aligned in memory (numba kernels can
      write into the views directly).
    """

    def __init__(self, msg_type: str, example: dict):
        import struct

        from mcap_ros2._dynamic import serialize_dynamic

        enc = serialize_dynamic(msg_type, schema.message_definition(msg_type))[msg_type]
        self.paths: list[tuple] = []
        kinds: list[str] = []

        def walk(node, path):
            if isinstance(node, dict):
                for k, v in node.items():
                    yield from walk(v, path + (k,))
            elif isinstance(node, list):
                for i, v in enumerate(node):
                    yield from walk(v, path + (i,))
            elif isinstance(node, float):
                yield path, "d"
            elif isinstance(node, int) and not isinstance(node, bool):
                yield path, "i"

        for path, kind in walk(example, ()):
            self.paths.append(path)
            kinds.append(kind)
        probe = _deep_copy(example)
        patterns = []
        for i, (path, kind) in enumerate(zip(self.paths, kinds)):
            if kind == "d":
                value = struct.unpack("<d", struct.pack("<Q", 0x7E5A_0000_0000_0000 + 0x1_0000 * (i + 1) + 0xA5))[0]
                patterns.append(struct.pack("<d", value))
            else:
                value = 0x5A00_0000 + 0x101 * (i + 1)
                patterns.append(struct.pack("<I", value))
            _set(probe, path, value)
        self.base = bytearray(enc(probe))
        self.offsets, self.kinds = [], kinds
        for pat in patterns:
            at = self.base.find(pat)
            if at < 0 or self.base.find(pat, at + 1) >= 0:
                raise ValueError(f"{msg_type}: cannot locate a field in the CDR layout")
            self.offsets.append(at)
        self.base = bytes(enc(example))
        self.msg_type = msg_type
        self._index = {path: j for j, path in enumerate(self.paths)}
        # single-message buffer: base bytes at an address = 4 (mod 8), so that the body's 8-aligned
        # doubles (CDR offsets 4 + 8 m) are aligned in memory
        L = len(self.base)
        raw = np.zeros(L + 16, dtype=np.uint8)
        shift = (4 - raw.ctypes.data) % 8
        self.buf = raw[shift:shift + L]
        self.buf[:] = np.frombuffer(self.base, dtype=np.uint8)
        self._views: dict = {}
        self._stamp = None
        for j, path in enumerate(self.paths):
            if path[-1] == "sec" and path[:-1] + ("nanosec",) in self._index:
                off_s, off_ns = self.offsets[j], self.offsets[self._index[path[:-1] + ("nanosec",)]]
                self._stamp = (np.frombuffer(self.buf.data, dtype="<i4", count=1, offset=off_s),
                               np.frombuffer(self.buf.data, dtype="<u4", count=1, offset=off_ns))
                break

    # single message, patched in place ----------------------------------------------------------
    def view(self, field: str | tuple) -> np.ndarray:
        """Writable float64 view into :attr:`buf` of one float field or a whole float array.

        ``field``: dotted path (``'wrench.torque.x'``, ``'position'``) or a tuple of keys; an array's
        length is the example's.  Raises ``KeyError`` for a field that is not a float (array) leaf.
        """
        key = tuple(field.split(".")) if isinstance(field, str) else tuple(field)
        v = self._views.get(key)
        if v is not None:
            return v
        if key in self._index:
            cols = [self._index[key]]
        else:
            cols = [j for j, p in enumerate(self.paths) if p[:-1] == key and isinstance(p[-1], int)]
        if not cols or any(self.kinds[j] != "d" for j in cols):
            raise KeyError(f"{self.msg_type}: {'.'.join(map(str, key))} is not a float field or array "
                           f"of the template")
        offs = [self.offsets[j] for j in cols]
        if offs != list(range(offs[0], offs[0] + 8 * len(offs), 8)):
            raise KeyError(f"{self.msg_type}: {'.'.join(map(str, key))} is not contiguous in the CDR layout")
        v = np.frombuffer(self.buf.data, dtype="<f8", count=len(offs), offset=offs[0])
        self._views[key] = v
        return v

    def stamp(self, t_ns: int) -> None:
        """Set the message's stamp (``header.stamp`` or ``clock``) to integer nanoseconds ``t_ns``."""
        if self._stamp is None:
            raise KeyError(f"{self.msg_type}: the template has no stamp (sec, nanosec)")
        self._stamp[0][0], self._stamp[1][0] = divmod(int(t_ns), 1_000_000_000)

    def data(self) -> bytes:
        """The current single message as CDR bytes (for a raw publish / :meth:`BagWriter.write_raw`)."""
        return self.buf.tobytes()

    def render(self, values: np.ndarray) -> list[bytes]:
        """CDR bytes for each row of ``values`` (n, len(paths)), columns in :attr:`paths` order."""
        values = np.asarray(values)
        n = values.shape[0]
        buf = np.tile(np.frombuffer(self.base, dtype=np.uint8), (n, 1))
        for j, (off, kind) in enumerate(zip(self.offsets, self.kinds)):
            if kind == "d":
                buf[:, off:off + 8] = values[:, j].astype("<f8").view(np.uint8).reshape(n, 8)
            else:
                buf[:, off:off + 4] = values[:, j].astype("<u4").view(np.uint8).reshape(n, 4)
        return [row.tobytes() for row in buf]

    def parse(self, rows: list[bytes]) -> np.ndarray | None:
        """Inverse of :meth:`render`: (n, len(paths)) float64 table, or ``None`` if any message's
        layout differs from the template (length, or any byte outside the numeric fields)."""
        L = len(self.base)
        if not rows or any(len(r) != L for r in rows):
            return None
        buf = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(len(rows), L)
        mask = np.ones(L, dtype=bool)
        for off, kind in zip(self.offsets, self.kinds):
            mask[off:off + (8 if kind == "d" else 4)] = False
        base = np.frombuffer(self.base, dtype=np.uint8)
        if not np.array_equal(buf[:, mask], np.broadcast_to(base[mask], (len(rows), int(mask.sum())))):
            return None
        out = np.empty((len(rows), len(self.offsets)))
        for j, (off, kind) in enumerate(zip(self.offsets, self.kinds)):
            chunk = np.ascontiguousarray(buf[:, off:off + (8 if kind == "d" else 4)])
            out[:, j] = chunk.view("<f8" if kind == "d" else "<u4").reshape(-1)
        return out


def _deep_copy(node):
    if isinstance(node, dict):
        return {k: _deep_copy(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_deep_copy(v) for v in node]
    return node


def _set(node, path, value):
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


# ------------------------------------------------------------------------------------------------
# Reading

@dataclass
class BagMessage:
    topic: str
    msg_type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class ReadReport:
    """What a (possibly truncated) read recovered."""

    path: Path
    complete: bool = True
    messages: int = 0
    error: str = ""
    counts: dict[str, int] = field(default_factory=dict)

    def describe(self) -> str:
        if self.complete:
            return f"{self.path}: {self.messages} messages (file complete)"
        return (f"{self.path}: file truncated or damaged ({self.error}); recovered {self.messages} "
                f"messages from the complete chunks")


def _check_magic(path: Path) -> None:
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as exc:
        raise BagError(f"{path}: cannot read ({exc.strerror})") from exc
    if head != b"\x89MCAP0\r\n":
        raise BagError(f"{path}: not an MCAP file (bad magic bytes)")


def iter_raw(path: str | Path, topics: Iterable[str] | None = None,
             report: ReadReport | None = None) -> Iterator[BagMessage]:
    """Messages in file order (the recorder writes in sim-time order), tolerant of truncation."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    path = Path(path)
    _check_magic(path)
    want = set(topics) if topics is not None else None
    report = report if report is not None else ReadReport(path)
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ""))
                elif isinstance(rec, Message):
                    topic, msg_type = channels[rec.channel_id]
                    if want is None or topic in want:
                        report.messages += 1
                        report.counts[topic] = report.counts.get(topic, 0) + 1
                        yield BagMessage(topic, msg_type, rec.log_time, rec.publish_time, rec.data)
        except Exception as exc:  # truncated stream: keep what was complete
            report.complete = False
            report.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def read_messages(path: str | Path, topics: Iterable[str] | None = None,
                  report: ReadReport | None = None) -> Iterator[tuple[str, str, int, Any]]:
    """(topic, type, log_time_ns, decoded message) for every message; decoding with ``mcap_ros2``."""
    from mcap_ros2._dynamic import generate_dynamic

    decoders: dict[str, Any] = {}
    for m in iter_raw(path, topics, report):
        dec = decoders.get(m.msg_type)
        if dec is None:
            dec = generate_dynamic(m.msg_type, schema.message_definition(m.msg_type))[m.msg_type]
            decoders[m.msg_type] = dec
        yield m.topic, m.msg_type, m.log_time_ns, dec(m.data)


@dataclass
class BagInfo:
    path: Path
    topics: dict[str, tuple[str, int]]   # topic -> (type, count)
    start_ns: int
    end_ns: int
    report: ReadReport

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9


def read_metadata(path: str | Path, name: str = "wt_drivetrain") -> dict[str, str]:
    """Key/values of the MCAP metadata record ``name`` ({} if absent; tolerant of truncation)."""
    from mcap.records import Metadata
    from mcap.stream_reader import StreamReader

    path = Path(path)
    _check_magic(path)
    out: dict[str, str] = {}
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Metadata) and rec.name == name:
                    out.update(rec.metadata)
        except Exception:  # truncated: what was read is returned
            pass
    return out


def info(path: str | Path) -> BagInfo:
    """Topics, types, counts and time range (scans the file; works on truncated bags too)."""
    path = Path(path)
    report = ReadReport(path)
    topics: dict[str, list] = {}
    start, end = None, None
    for m in iter_raw(path, report=report):
        entry = topics.setdefault(m.topic, [m.msg_type, 0])
        entry[1] += 1
        start = m.log_time_ns if start is None else min(start, m.log_time_ns)
        end = m.log_time_ns if end is None else max(end, m.log_time_ns)
    if not topics:
        raise BagError(f"{path}: the bag holds no messages" + ("" if report.complete else f" ({report.error})"))
    return BagInfo(path, {k: (v[0], v[1]) for k, v in topics.items()}, start or 0, end or 0, report)
