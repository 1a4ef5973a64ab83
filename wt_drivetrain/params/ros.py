"""ROS 2 parameter descriptors generated from the one params rule set (issue 11).

Every physics parameter of :class:`~wt_drivetrain.params.Config` is declared on the nodes with a
``rcl_interfaces/ParameterDescriptor`` built from its :class:`~wt_drivetrain.params.core.Rule`:

* ``description``: the rule's doc with the unit in brackets (``[N*m]``) and the allowed range;
* ``floating_point_range`` / ``integer_range``: where the rule has bounds (one-sided bounds are open
  to +-inf for doubles, to the int64 limits for integers; exclusive bounds ``gt``/``lt`` are given as
  the limit itself because ROS ranges are inclusive - the node validated the value strictly before);
* ``additional_constraints``: the choices of a string parameter (``one of 'full', 'reduced'``);
* ``read_only``: True for the whole physics config (it cannot change during a run: every node built
  its component from it) and for the run settings that shape the run (mode, run_id, record, ...).
  ``ros2 param set`` of such a parameter is refused by rclpy with the reason
  ``Trying to set a read-only parameter: <name>.``

:data:`SETTINGS` lists the node settings that are not part of the physics config (unit, doc, range,
read-only) with the same treatment.  Pure functions; rcl_interfaces is imported lazily.
"""
from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass
from typing import Any

from .core import Rule, rule_of

INT64_MIN, INT64_MAX = -(2 ** 63), 2 ** 63 - 1


@dataclass(frozen=True)
class Setting:
    """A node setting (not physics): unit, doc, bounds; ``read_only`` unless it may change mid-run."""

    unit: str = "-"
    doc: str = ""
    ge: float | None = None
    le: float | None = None
    gt: float | None = None
    read_only: bool = True
    choices: tuple | None = None

    def rule(self) -> Rule:
        return Rule(unit=self.unit, ge=self.ge, le=self.le, gt=self.gt, choices=self.choices, doc=self.doc)


#: node settings besides the physics config (docs/ros.md "Node settings")
SETTINGS: dict[str, Setting] = {
    "mode": Setting(doc="lockstep (deterministic, one round trip per step) or realtime (paced by /clock)",
                    choices=("lockstep", "realtime")),
    "run_id": Setting(doc="identity of the run, carried in header.frame_id of every message; "
                          "'' = drivetrain_node makes one, the other nodes adopt the first seen"),
    "namespace": Setting(doc="deprecated: use --ros-args -r __ns:=/ns (the node's namespace moves every topic)"),
    "record": Setting(doc="the recorder is in the loop (flow control, readers waited for)"),
    "timeout": Setting(unit="s", gt=0, read_only=False,
                       doc="wall-clock wait for a peer's message before the run stops with an error"),
    "controller_node": Setting(doc="name of the controller node whose readers are waited for at start-up "
                                   "('' = external controller of unknown name)"),
    "window": Setting(unit="steps", ge=1, le=1899, doc="drivetrain: steps ahead of the recorder's acknowledgement"),
    "real_time_factor": Setting(unit="-", gt=0, doc="real-time mode: sim time per wall time"),
    "clock_every": Setting(unit="steps", ge=1, doc="/clock every that many steps"),
    "output": Setting(doc="recorder: the .mcap path"),
    "topics": Setting(doc="recorder: regular expressions of the topics to record; player: topic names"),
    "ack_every": Setting(unit="steps", ge=1, doc="recorder: acknowledgement every that many steps"),
    "batch_s": Setting(unit="s", ge=0, doc="recorder: wall time messages are batched after a wake-up"),
    "compression": Setting(doc="recorder: MCAP chunk compression", choices=("zstd", "lz4", "none", "")),
    "split_size": Setting(unit="MiB", ge=0, doc="recorder: split the bag by size (0 = off)"),
    "split_duration": Setting(unit="s", ge=0, doc="recorder: split the bag by sim duration (0 = off)"),
    "kind": Setting(doc="controller_node: reference | rosco (default controller.kind)"),
    "stall_at": Setting(unit="s", doc="controller_node fault injection: stop answering from this sim time"),
    "stall_until": Setting(unit="s", doc="controller_node fault injection: answer again from this sim time"),
    "bag": Setting(doc="player: the MCAP file to play"),
    "rate": Setting(unit="-", gt=0, doc="player: playback rate"),
    "loop": Setting(doc="player: play again from the start"),
    "wait_for_subscribers": Setting(unit="s", ge=0, doc="player: wait up to this long for subscribers"),
    "executor": Setting(doc="rclpy executor of the node loop", choices=("events", "single")),
}


def _description(rule: Rule) -> str:
    unit = f" [{rule.unit}]" if rule.unit and rule.unit != "-" else ""
    rng = rule.range_text()
    doc = rule.doc.strip()
    return f"{doc}{unit}; allowed {rng}" if doc else f"{unit.strip()} allowed {rng}".strip()


def descriptor(name: str, rule: Rule, value: Any, read_only: bool = True):
    """The ``ParameterDescriptor`` of parameter ``name`` (value: its type decides the range kind)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(name=name, description=_description(rule), read_only=bool(read_only))
    if rule.choices is not None:
        d.additional_constraints = rule.range_text()
        return d
    lo = rule.gt if rule.gt is not None else rule.ge
    hi = rule.lt if rule.lt is not None else rule.le
    if lo is None and hi is None:
        return d
    if isinstance(value, bool):
        return d
    if isinstance(value, int):
        d.integer_range = [IntegerRange(from_value=int(math.ceil(lo)) if lo is not None else INT64_MIN,
                                        to_value=int(math.floor(hi)) if hi is not None else INT64_MAX, step=0)]
    elif isinstance(value, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(lo) if lo is not None else -math.inf,
                                                     to_value=float(hi) if hi is not None else math.inf, step=0.0)]
    if rule.gt is not None or rule.lt is not None:
        d.additional_constraints = rule.range_text()
    return d


def config_rules(cls: type | None = None, where: str = "") -> dict[str, tuple[Rule, type]]:
    """{dotted key: (rule, python type)} of every physics parameter (recursing into sections)."""
    if cls is None:
        from . import Config

        cls = Config
    out: dict[str, tuple[Rule, type]] = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = f"{where}.{f.name}" if where else f.name
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            out.update(config_rules(tp, key))
        else:
            out[key] = (rule_of(f), tp)
    return out


#: :func:`config_descriptors` of the last config (the node zygote builds them before it forks the nodes)
_DESCRIPTORS: dict[str, list] = {}


def config_descriptors(config) -> list[tuple[str, Any, Any]]:
    """(name, value, descriptor) of every physics parameter of ``config`` (all read-only).  Kept for the
    last config (:func:`~wt_drivetrain.params.config_key`): a node's start after the launcher's go then
    declares them without building 126 descriptors again (0.07 s each node, measured with cProfile)."""
    from . import config_key, flatten, to_mapping

    key = config_key(config)
    hit = _DESCRIPTORS.get(key)
    if hit is not None:
        return hit
    rules = config_rules()
    out = []
    for name, value in flatten(to_mapping(config)).items():
        rule, _tp = rules[name]
        out.append((name, value, descriptor(name, rule, value, read_only=True)))
    _DESCRIPTORS.clear()
    _DESCRIPTORS[key] = out
    return out


def setting_descriptor(name: str, value: Any):
    """Descriptor of a node setting (:data:`SETTINGS`; unknown names get a plain writable one)."""
    s = SETTINGS.get(name)
    if s is None:
        from rcl_interfaces.msg import ParameterDescriptor

        return ParameterDescriptor(name=name, description="node setting")
    return descriptor(name, s.rule(), value, read_only=s.read_only)
