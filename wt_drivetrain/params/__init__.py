"""Typed, validated configuration (``config/*.yaml`` in the ROS 2 parameter-file format).

A config file looks like::

    /**:
      ros__parameters:
        rotor: {...}
        drivetrain: {...}
        ...

The same nested keys reach a ROS node as dotted parameter names (``drivetrain.inertia_hub``);
:func:`config_from_ros_parameters` regroups them, so the CLI, the tests and the nodes share one loader.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from .core import ConfigError, build, describe, flatten, param, to_mapping, unflatten
from .aero import AeroParams, WindParams
from .control import ControllerParams, ConverterParams, PitchActuatorParams
from .drivetrain import DrivetrainParams
from .generator import GeneratorParams
from .operating import OperatingPoint, SimulationParams
from .rotor import RotorParams

__all__ = [
    "AeroParams", "Config", "ControllerParams", "ConverterParams", "PitchActuatorParams", "ConfigError", "WindParams", "DrivetrainParams", "GeneratorParams", "OperatingPoint", "RotorParams",
    "SimulationParams", "build", "config_to_yaml", "config_from_yaml_text", "config_from_mapping", "config_from_ros_parameters", "describe",
    "flatten", "load_config", "param", "to_mapping", "unflatten",
]


@dataclass(frozen=True)
class Config:
    """The whole turbine + simulation configuration."""

    rotor: RotorParams
    operating: OperatingPoint
    drivetrain: DrivetrainParams
    generator: GeneratorParams
    simulation: SimulationParams
    aero: AeroParams
    wind: WindParams
    controller: ControllerParams = field(default_factory=ControllerParams)        # docs/control.md
    pitch_actuator: PitchActuatorParams = field(default_factory=PitchActuatorParams)


ROS_KEY = "ros__parameters"


def _parameters_section(doc: Any, source: str) -> Mapping[str, Any]:
    """The ``ros__parameters`` mapping of a ROS 2 parameter file (``/**`` or a single node)."""
    if not isinstance(doc, Mapping) or not doc:
        raise ConfigError(f"{source}: expected a ROS 2 parameter file '/**: {{ros__parameters: ...}}'")
    merged: dict[str, Any] = {}
    # Wildcard first, then node-specific sections: as the ROS parameter file loader does for a node
    # whose name matches, all sections are merged here (the core has no node name).
    for node_key in sorted(doc, key=lambda k: k != "/**"):
        section = doc[node_key]
        if not isinstance(section, Mapping) or ROS_KEY not in section:
            raise ConfigError(f"{source}: section '{node_key}' has no '{ROS_KEY}' key")
        extra = set(section) - {ROS_KEY}
        if extra:
            raise ConfigError(f"{source}: unknown key '{sorted(extra)[0]}' in section '{node_key}'")
        merged = _deep_merge(merged, section[ROS_KEY] or {})
    return merged


def _deep_merge(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def config_from_mapping(mapping: Mapping[str, Any], where: str = "") -> Config:
    """Validate a nested mapping (the content of ``ros__parameters``)."""
    return build(Config, mapping, where)


def _read_parameter_file(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    return _parameters_section(doc, str(path))


def load_config(
    paths: str | Path | Sequence[str | Path], overrides: Mapping[str, Any] | None = None
) -> Config:
    """Load and validate one or several ROS 2 parameter files.

    Later files override earlier ones key by key, as several ``--params-file`` arguments do in ROS 2
    (e.g. ``[config/paper.yaml, config/generating.yaml]``); ``overrides`` are dotted keys applied last,
    e.g. ``{'simulation.step': 5e-4}``.  Errors name the last file given and the offending key.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise ConfigError("no config file given")
    mapping: dict[str, Any] = {}
    for path in paths:
        mapping = _deep_merge(mapping, _read_parameter_file(path))
    if overrides:
        mapping = _deep_merge(mapping, unflatten(dict(overrides)))
    try:
        return config_from_mapping(mapping)
    except ConfigError as exc:
        raise ConfigError(f"{', '.join(str(p) for p in paths)}: {exc}") from None


def config_to_yaml(config: Config) -> str:
    """The whole config as a ROS 2 parameter file (``/**: ros__parameters: ...``), loadable again."""
    return yaml.safe_dump({"/**": {ROS_KEY: to_mapping(config)}}, sort_keys=False)


def config_from_yaml_text(text: str, source: str = "<text>") -> Config:
    """Inverse of :func:`config_to_yaml` (e.g. the config embedded in an MCAP's metadata)."""
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML: {exc}") from exc
    return config_from_mapping(_parameters_section(doc, source))


def config_from_ros_parameters(flat: Mapping[str, Any]) -> Config:
    """Config from a node's parameters ({'drivetrain.inertia_hub': 4.18e6, ...}); unrelated ones ignored."""
    sections = {f for f in Config.__dataclass_fields__}
    mapping = unflatten({k: v for k, v in flat.items() if k.split(".", 1)[0] in sections})
    return config_from_mapping(mapping)
