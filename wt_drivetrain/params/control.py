"""Controller, pitch-actuator and converter-torque parameters (issue 8; owned by :mod:`wt_drivetrain.control`).

None of these values is in the source paper (it simulates a fixed operating point with a fixed pitch and a
grid-connected machine).  The defaults define a variable-speed, pitch-regulated version of the paper's
56 m rotor, chosen and justified in ``docs/control.md``:

* rated rotor speed 24 rpm (tip speed 70.4 m/s), generator 831.7 rpm through the 34.654 gear ratio;
* rated electrical power 660 kW with a 95 % converter/generator efficiency (694.7 kW mechanical,
  rated generator torque 7.98 kN*m = 77 % of the SCIG's 10.3 kN*m pull-out at rated flux);
* fine pitch 1.5 deg = the pitch of the Cp maximum of this rotor's BEM surface (Cp 0.505 at lambda 7.3).

Sources: J. Jonkman et al., *Definition of a 5-MW Reference Wind Turbine for Offshore System Development*,
NREL/TP-500-38060 (2009), §7 (region-2 k*omega^2 law, gain-scheduled PI pitch control, 0.6 rad/s / 0.7 target
response, 0.25 Hz speed filter, 8 deg/s pitch rate); ROSCO documentation (https://rosco.readthedocs.io, the
DISCON.IN parameters and the toolbox tuning inputs).
"""
from __future__ import annotations

from dataclasses import dataclass

from .core import ConfigError, param

CONTROLLER_KINDS = ("none", "reference", "rosco", "external")


@dataclass(frozen=True, kw_only=True)
class ConverterParams:
    """Torque-controlled full-scale converter (``generator.supply: converter_torque``).

    The electromagnetic torque follows the braking-torque command through a first-order lag
    (the closed current/torque loop of a field-oriented converter); the induction machine's flux
    dynamics are not simulated in this mode.  Power delivered to the grid = efficiency x mechanical power.
    """

    time_constant: float = param("s", ge=0, le=1, default=0.02,
                                 doc="first-order lag of the torque loop (0 = torque equals the command)")
    max_torque: float = param("N*m", gt=0, default=9600.0,
                              doc="braking-torque limit at the generator (1.2 x rated 7976 N*m)")
    max_power: float = param("W", gt=0, default=800e3,
                             doc="mechanical power limit |T * Omega| (torque limited to max_power / Omega)")
    efficiency: float = param("-", gt=0, le=1, default=0.95,
                              doc="generator + converter efficiency: P_grid = efficiency * T_brake * Omega")
    initial_torque: float = param("N*m", ge=0, default=0.0,
                                  doc="braking torque at t = 0 when no controller sets it")


@dataclass(frozen=True, kw_only=True)
class PitchActuatorParams:
    """Collective pitch actuator between the controller's command and the aerodynamics."""

    order: int = param("-", ge=1, le=2, default=2, doc="1 = first-order lag, 2 = second-order (natural frequency, damping)")
    time_constant: float = param("s", gt=0, le=10, default=0.1, doc="order 1: time constant")
    natural_frequency: float = param("rad/s", gt=0, le=1000, default=6.2832,
                                     doc="order 2: natural frequency (1 Hz; not in the paper)")
    damping: float = param("-", gt=0, le=10, default=0.7, doc="order 2: damping ratio")
    rate_limit: float = param("deg/s", gt=0, le=100, default=8.0, doc="|pitch rate| limit (NREL 5-MW: 8 deg/s)")
    min_angle: float = param("deg", ge=-10, le=90, default=-5.0, doc="lower angle stop")
    max_angle: float = param("deg", ge=-10, le=90, default=90.0, doc="upper angle stop (feather)")

    def _validate(self, where: str) -> None:
        w = f"{where}." if where else ""
        if not self.min_angle < self.max_angle:
            raise ConfigError(f"{w}min_angle = {self.min_angle!r} deg: must be < max_angle = {self.max_angle:g} deg")


@dataclass(frozen=True, kw_only=True)
class ControllerParams:
    """Turbine controller: which one, how it joins the lockstep, and the reference/ROSCO tuning inputs."""

    kind: str = param(choices=CONTROLLER_KINDS, default="none",
                      doc="'none' (fixed pitch, no torque command), 'reference' (k*omega^2 + gain-scheduled PI), "
                          "'rosco' (NREL ROSCO through DISCON), 'external' (a ROS node on the controller topics)")
    period: float = param("s", gt=0, le=1, default=0.01,
                          doc="control period; an integer multiple of simulation.step (N = period/step)")
    required: bool = param(default=False, doc="lockstep: the step waits for the command stamped for that control step")
    timeout: float = param("s", gt=0, le=3600, default=2.0,
                           doc="wall-clock wait for a required command before on_timeout applies")
    on_timeout: str = param(choices=("error", "hold"), default="error",
                            doc="missing command past timeout: end the run with an error, or hold the last command")
    # --- turbine rating (not in the paper; docs/control.md) ---
    rated_power: float = param("W", gt=0, default=660e3, doc="rated ELECTRICAL power")
    rated_rotor_speed: float = param("rpm", gt=0, le=200, default=24.0, doc="rated rotor speed")
    min_pitch: float = param("deg", ge=-10, le=90, default=1.5,
                             doc="fine pitch (region 2); 1.5 deg = pitch of this rotor's Cp maximum")
    max_pitch: float = param("deg", ge=-10, le=90, default=45.0, doc="largest pitch the controller commands")
    # --- reference controller ---
    region2_gain: float = param("N*m/(rad/s)^2", ge=0, default=0.0,
                                doc="k of T = k omega_g^2 at the generator; 0 = 1/2 rho pi R^5 Cp_max/(lambda_opt^3 G^3)")
    region25_width: float = param("-", gt=0, lt=0.5, default=0.05,
                                  doc="region 2.5: linear torque ramp over this fraction of rated speed below 99 %")
    region3: str = param(choices=("constant_power", "constant_torque"), default="constant_power",
                         doc="generator torque above rated")
    pitch_natural_frequency: float = param("rad/s", gt=0, le=10, default=0.6,
                                           doc="PI pitch loop target natural frequency (Jonkman 5-MW: 0.6)")
    pitch_damping: float = param("-", gt=0, le=5, default=0.7, doc="PI pitch loop target damping (Jonkman: 0.7)")
    speed_filter_corner: float = param("Hz", gt=0, le=100, default=0.25,
                                       doc="1st-order low-pass on measured generator speed (Jonkman: 0.25 Hz)")
    max_torque_rate: float = param("N*m/s", gt=0, default=15000.0, doc="generator torque command rate limit")
    damping_filter: bool = param(default=False,
                                 doc="drivetrain damping filter: band-pass on generator speed adds a torque ripple")
    damping_filter_frequency: float = param("Hz", gt=0, le=100, default=1.83,
                                            doc="band-pass centre (1.83 Hz = kinematic drivetrain mode)")
    damping_filter_damping: float = param("-", gt=0, le=5, default=0.5, doc="band-pass damping ratio")
    damping_filter_gain: float = param("N*m/(rad/s)", ge=0, default=60.0,
                                       doc="torque per rad/s of band-passed generator speed")
    # --- ROSCO ---
    rosco_library: str = param(default="", doc="path to libdiscon.so; empty = the one in the rosco package")
    rosco_discon: str = param(default="", doc="DISCON.IN path; empty = generate with the ROSCO toolbox")
    rosco_workdir: str = param(default="", doc="where to write DISCON.IN / Cp_Ct_Cq.txt; empty = a temp dir")

    def _validate(self, where: str) -> None:
        w = f"{where}." if where else ""
        if not self.min_pitch < self.max_pitch:
            raise ConfigError(f"{w}min_pitch = {self.min_pitch!r} deg: must be < max_pitch = {self.max_pitch:g} deg")
