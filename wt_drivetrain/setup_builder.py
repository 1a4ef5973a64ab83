"""ROS-free set-up of one component of a run, built alone (issue 11 items 4 and 6).

A node needs only its own component and the few initial values it shares with the others; building a
whole :class:`~wt_drivetrain.coupling.solver.Simulation` (every component, every kernel warmed up) to take
one component costs the start-up time of the other domains.  The builders here give each node exactly what
``Simulation`` / ``ControlledSimulation`` give it (the same functions: :func:`start_point` is the solver's
own initial operating point; bitwise-equal runs, tested by the lockstep tests) and warm up (load from the
numba cache) only the kernels that node calls:

* :func:`aero_setup` -- aero component, pitch set-up; aero (+ pitch-actuator) kernels;
* :func:`drivetrain_setup` -- drive-train component at the initial operating point; the drive-train step
  and output kernels (+ the aero kernel the steady operating point evaluates);
* :func:`generator_setup` -- generator component at the initial speed; the generator kernels.

With a controller in the loop the drivetrain and generator nodes still take the closed loop's set-up
(:func:`wt_drivetrain.nodes._control.build_setup`, one ``ControlledSimulation``), warming only their kernels.

:func:`prepare` / :func:`take`: the launcher's gated node processes (``python -m wt_drivetrain.launcher gate``)
build their set-up from the ``--params-file`` files of their command line while the launcher probes the ROS
graph; after the go the node takes it only if the config it got from its ROS parameters is the same
(compared as :func:`wt_drivetrain.params.config_to_yaml` text), else builds again.
"""
from __future__ import annotations

import contextlib

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .params import Config, ConfigError, config_key

#: [rad/s] per rpm
RPM = 2.0 * math.pi / 60.0


def control_steps(config: Config) -> int:
    """N = controller.period / simulation.step (ConfigError unless an integer)."""
    ratio = config.controller.period / config.simulation.step
    n = int(round(ratio))
    if n < 1 or abs(n - ratio) > 1e-9 * ratio:
        raise ConfigError(f"controller.period = {config.controller.period!r} s: must be an integer multiple of "
                          f"simulation.step = {config.simulation.step:g} s (got {ratio:.6g} steps)")
    return n


@dataclass
class AeroSetup:
    aero: object                 # AeroComponent over simulation.duration
    pitch: float                 # [deg] held pitch without a controller (operating.pitch)
    pitch0: float                # [deg] initial actuator angle with a controller (controller.min_pitch)
    act_state: np.ndarray        # [angle deg, rate deg/s] of the pitch actuator
    act_args: tuple              # pitch_actuator_kernel arguments
    N: int                       # control period in steps (1 without a controller)


def aero_setup(config: Config, warm_up: bool = True) -> AeroSetup:
    """The aero node's set-up: as ``Simulation`` (``pitch = operating.pitch``) or, with a controller, as
    ``ControlledSimulation._initialise`` (fine pitch ``controller.min_pitch``, actuator at rest)."""
    from .aero.component import AeroComponent
    from .control.actuator import pitch_actuator_args

    aero = AeroComponent(config, config.simulation.duration)
    controlled = config.controller.kind != "none"
    pitch = float(config.operating.pitch)
    pitch0 = float(config.controller.min_pitch) if controlled else pitch
    s = AeroSetup(aero=aero, pitch=pitch if not controlled else pitch0, pitch0=pitch0,
                  act_state=np.array([pitch0, 0.0]), act_args=pitch_actuator_args(config.pitch_actuator),
                  N=control_steps(config) if controlled else 1)
    if warm_up:
        from .aero.component import aero_step_kernel
        from .control.actuator import pitch_actuator_kernel

        a = s.act_state.copy()
        p = pitch_actuator_kernel(a, s.pitch0, config.simulation.step, *s.act_args) if controlled else s.pitch
        aero_step_kernel(0.0, 1.0, 0.0, p, *aero.kernel_args())
    return s


# ---------------------------------------------------------------------------------------------
# the solver's initial operating point (coupling.solver.Simulation uses these functions)

def aero_torque_at(aero, omega: float, pitch: float) -> float:
    """Aerodynamic torque [N*m] at t = 0, rotor speed ``omega`` [rad/s], azimuth 0, ``pitch`` [deg]."""
    from .aero.component import aero_step_kernel

    return float(aero_step_kernel(0.0, omega, 0.0, pitch, *aero.kernel_args())[0])


def generator_torque_steady(config: Config, speed: float) -> float:
    """Steady generator torque [N*m] at ``speed`` [rad/s] (equivalent circuit, paper eqs. (22)-(23))."""
    from .generator.machine import machine_from_params
    from .generator.steady import equivalent_circuit, slip_of_speed

    m = machine_from_params(config.generator)
    return equivalent_circuit(m, slip_of_speed(m, speed)).torque


def steady_rotor_speed(config: Config, aero, pitch: float, omega0: float, ratio: float,
                       stacklevel: int = 3) -> tuple[float, str]:
    """Rotor speed [rad/s] where T_aero(w) + G*T_gen(G*w) = 0, searched near ``omega0`` (within +-30 %)."""
    def residual(w):
        return aero_torque_at(aero, w, pitch) + ratio * generator_torque_steady(config, w * ratio)

    grid = omega0 * np.linspace(0.7, 1.3, 61)
    r = np.array([residual(w) for w in grid])
    brackets = [(a, b) for a, b, ra, rb in zip(grid, grid[1:], r, r[1:]) if ra == 0 or ra * rb < 0]
    roots = []
    if brackets:
        from .roots import brentq               # scipy's steps without importing scipy.optimize (0.4 s)

        roots = [brentq(residual, a, b, xtol=1e-12) for a, b in brackets]
    # a stable equilibrium has d(residual)/dw < 0 (more speed -> net braking torque)
    stable = [w for w in roots if residual(w * (1 + 1e-6)) < residual(w * (1 - 1e-6))]
    if stable:
        w = min(stable, key=lambda v: abs(v - omega0))
        return w, f"steady operating point {w / RPM:.4f} rpm (operating.rotor_speed = {omega0 / RPM:g} rpm)"
    warnings.warn(
        f"no stable steady operating point within ±30 % of operating.rotor_speed = {omega0 / RPM:g} rpm "
        f"(aero and generator torques do not balance through the gear ratio {ratio:.3f}); the run starts "
        "at that speed with the aerodynamic torque's static twist and will accelerate or decelerate",
        RuntimeWarning, stacklevel=stacklevel)
    return omega0, "no steady operating point: start at operating.rotor_speed with a transient"


@dataclass
class StartPoint:
    """Initial operating point of an uncontrolled run (as :class:`~wt_drivetrain.coupling.solver.Simulation`)."""
    kinematic: bool        # drive train with a rigid-body mode: spinning, absolute angles
    omega: float           # [rad/s] initial rotor speed
    ref_speed: float       # [rad/s] reference rotation of the angles (paper variant: nominal; else 0)
    aero_torque: float     # [N*m] aerodynamic torque at the start (kinematic; NaN for the paper variant)
    generator_speed: float  # [rad/s] initial generator speed = omega * gear ratio
    note: str              # how the start was chosen (the solver's initial_note)


def start_point(config: Config, model, aero, ratios, stacklevel: int = 4) -> StartPoint:
    """The solver's initial operating point: kinematic -- the steady rotor speed (:func:`steady_rotor_speed`)
    and the aero torque there; paper -- the nominal ``operating.rotor_speed`` as reference rotation."""
    pitch = float(config.operating.pitch)
    ratio = float(ratios[-1])
    omega0 = config.operating.rotor_speed * RPM
    if model.rigid_body_shape is not None:
        omega, note = steady_rotor_speed(config, aero, pitch, omega0, ratio, stacklevel=stacklevel)
        return StartPoint(True, omega, 0.0, aero_torque_at(aero, omega, pitch), omega * ratio, note)
    return StartPoint(False, omega0, omega0, math.nan, omega0 * ratio,
                      "paper variant: angles about the nominal rotation at "
                      f"{config.operating.rotor_speed:g} rpm, torques applied at t = 0")


def start_generator(config: Config, sp: StartPoint, stacklevel: int = 3):
    """The generator component at the start point (fluxes steady at that speed; ``zero_flux``: reset), with
    the solver's operating-point warning (motoring / beyond pull-out)."""
    from .generator.component import GeneratorComponent, OperatingPointWarning, check_operating_point

    if sp.kinematic:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gen = GeneratorComponent(config, initial_speed=sp.generator_speed, warn=False)
        msg = check_operating_point(gen.machine, sp.generator_speed).message
        if msg:
            warnings.warn(msg, OperatingPointWarning, stacklevel=stacklevel)
    else:
        gen = GeneratorComponent(config, initial_speed=sp.generator_speed)
    if config.simulation.generator_start == "zero_flux":
        gen.reset_flux()
    return gen


def start_note(config: Config, sp: StartPoint) -> str:
    return sp.note + ("; generator connected at t = 0 with zero flux (direct-on-line)"
                      if config.simulation.generator_start == "zero_flux" else "")


# ---------------------------------------------------------------------------------------------
# drivetrain and generator nodes

@dataclass
class DrivetrainSetup:
    drivetrain: object     # DrivetrainComponent at the start point (state advanced in place)
    model: object          # its DrivetrainModel
    ratios: np.ndarray     # speed ratios of the 8 DOFs to the hub
    ref_speed: float       # [rad/s] reference rotation (paper variant), 0 kinematic
    surface: object        # the aero CoefficientSurface (input plausibility bounds), None = build it
    dt: float              # [s] coupling step


def drivetrain_setup(config: Config, warm_up: bool = True) -> DrivetrainSetup:
    """The drivetrain node's set-up (uncontrolled), as ``Simulation``: the component initialised at
    :func:`start_point`; warms up the FOH step and the output kernels only."""
    from .aero.component import AeroComponent
    from .coupling.solver import check_step
    from .drivetrain import DrivetrainComponent
    from .drivetrain.model import speed_ratios

    dt = config.simulation.step
    dtc = DrivetrainComponent(config)
    check_step(dtc.model, dt)
    aero = AeroComponent(config, config.simulation.duration)
    ratios = np.asarray(speed_ratios(config.drivetrain), float)
    sp = start_point(config, dtc.model, aero, ratios)
    if sp.kinematic:
        dtc.initialise(sp.aero_torque, sp.omega)
    s = DrivetrainSetup(drivetrain=dtc, model=dtc.model, ratios=ratios, ref_speed=float(sp.ref_speed),
                        surface=getattr(aero, "surface", None), dt=dt)
    if warm_up:
        warm_drivetrain(s)
    return s


def warm_drivetrain(s) -> None:
    """Call the drive-train step and output kernels once on scratch copies (numba cache load now)."""
    from .drivetrain.component import drivetrain_foh_step_kernel
    from .drivetrain.outputs import derived_outputs_kernel, kernel_matrices

    d = s.drivetrain
    x = d.state.copy()
    Ad, b_aero, b_gen = d.matrices(s.dt)
    drivetrain_foh_step_kernel(x, d.torque_history.copy(), Ad, b_aero, b_gen, *d.ramp_matrices(s.dt),
                               d.generator_lag, 0.0, 0.0)
    mats = kernel_matrices(s.model)
    ne = mats[2].shape[0]
    derived_outputs_kernel(x, 0.0, 0.0, 0.0, float(s.ref_speed), *mats, np.empty(8), np.empty(8), np.empty(8),
                           np.empty(8), np.empty(ne), np.empty(ne))


@dataclass
class GeneratorSetup:
    generator: object      # GeneratorComponent at the start point (state advanced in place)
    dt: float              # [s] coupling step


def generator_setup(config: Config, warm_up: bool = True) -> GeneratorSetup:
    """The generator node's set-up (uncontrolled), as ``Simulation``: the component at the generator speed of
    :func:`start_point` (the steady operating point needs the aero torque curve: the aero component is
    built for it, then dropped); warms up the generator kernels only."""
    from .aero.component import AeroComponent
    from .drivetrain import DrivetrainComponent
    from .drivetrain.model import speed_ratios

    model = DrivetrainComponent(config).model       # the variant decides the start point (no kernel called)
    ratios = np.asarray(speed_ratios(config.drivetrain), float)
    sp = start_point(config, model, AeroComponent(config, config.simulation.duration), ratios)
    s = GeneratorSetup(generator=start_generator(config, sp), dt=config.simulation.step)
    if warm_up:
        warm_generator(s.generator, s.dt)
    return s


def warm_generator(gen, dt: float, command: float = math.nan) -> None:
    """Call the generator step and electrical kernels once on a scratch state (numba cache load now)."""
    from .generator.models import generator_electrical_kernel, generator_step_kernel

    g = gen.state.copy()
    speed = 1.0
    generator_step_kernel(g, 0.0, dt, speed, command, *gen.kernel_args())
    generator_electrical_kernel(g, 0.0, speed, *gen.kernel_args())


# ---------------------------------------------------------------------------------------------
# gated start-up: build before the go, take after it

_PREPARED: dict[str, tuple[str, object]] = {}


def config_from_argv(argv) -> Config | None:
    """The physics config of the ``--params-file`` files on a node command line (their ``/**`` sections,
    later files win key by key, as rcl applies them), without ROS; None if there are none.  ``-p``
    overrides are not read: a config they change does not match in :func:`take`, which then builds again."""
    from .params import ALL_NODES, _deep_merge, _sections, config_from_ros_parameters, parameter_files_from_argv
    from .params.core import flatten
    from .params.yamlio import parse_yaml, read_text_file

    files = parameter_files_from_argv(list(argv))
    if not files:
        return None
    merged: dict = {}
    for f in files:
        for key, params in _sections(parse_yaml(read_text_file(f), str(f)), str(f)):
            if key == ALL_NODES:
                merged = _deep_merge(merged, params)
    return config_from_ros_parameters(flatten(merged))


def prepare(kind: str, argv, build) -> bool:
    """Build ``build(config)`` for the config of ``argv`` (:func:`config_from_argv`) and keep it for
    :func:`take` under ``kind`` (with the parameter descriptors the node declares after the go);
    False (nothing kept) on any error: the node then reports it as usual."""
    try:
        config = config_from_argv(argv)
        if config is None:
            return False
        _PREPARED[kind] = (config_key(config), build(config))
        with contextlib.suppress(ImportError):       # rcl_interfaces: only where ROS is installed
            from .params.ros import config_descriptors

            config_descriptors(config)
        return True
    except Exception:  # noqa: BLE001 - a speculative build; the node builds (and reports) again after the go
        _PREPARED.pop(kind, None)
        return False


def take(kind: str, config: Config, build):
    """The set-up :func:`prepare` built for ``kind`` if its config equals ``config``
    (:func:`~wt_drivetrain.params.config_key`), else ``build(config)``."""
    hit = _PREPARED.pop(kind, None)
    if hit is not None and hit[0] == config_key(config):
        return hit[1]
    return build(config)
