"""BEM solver options and wind-input parameters (owned by the aerodynamics module, :mod:`wt_drivetrain.aero`)."""
from __future__ import annotations

from dataclasses import dataclass

from .core import ConfigError, param


@dataclass(frozen=True, kw_only=True)
class AeroParams:
    """Blade-element-momentum options (paper §III, eqs. 4-16) and the Cp/Cq/Ct surface of the fast path."""

    n_elements: int = param("-", ge=2, le=500, default=30, doc="blade elements per blade (equal-width annuli)")
    tip_loss: bool = param(default=True, doc="Prandtl tip-loss factor F_tip")
    hub_loss: bool = param(default=True, doc="Prandtl hub-loss factor F_hub")
    high_induction: str = param(choices=("buhl", "none"), default="buhl",
                                doc="high-induction (turbulent wake state) correction, Buhl (2005) for a > 0.4")
    relaxation: float = param("-", gt=0, le=1, default=0.5, doc="under-relaxation of the a, a' update")
    tolerance: float = param("-", gt=0, le=1e-2, default=1e-6, doc="convergence tolerance on |da|, |da'|")
    max_iterations: int = param("-", ge=1, le=10000, default=200, doc="bound on the a, a' iteration count")
    fallback: bool = param(default=True,
                           doc="solve elements the fixed point did not converge by bracketing the flow angle "
                               "(Ning 2014 residual); reported separately")
    use_surface: bool = param(default=True, doc="runtime path: Cp/Cq/Ct surface lookup (false = direct BEM per step)")
    surface_tsr_max: float = param("-", gt=1, le=40, default=20.0, doc="surface tip-speed-ratio range 0..max")
    surface_tsr_step: float = param("-", gt=0, le=2, default=0.1, doc="surface tip-speed-ratio spacing")
    surface_pitch_min: float = param("deg", ge=-30, le=0, default=-10.0, doc="surface pitch range start")
    surface_pitch_max: float = param("deg", ge=10, le=120, default=90.0, doc="surface pitch range end")
    surface_pitch_step: float = param("deg", gt=0, le=10, default=0.5, doc="surface pitch spacing")


WIND_KINDS = ("steady", "step", "ramp", "gust", "turbulent")


@dataclass(frozen=True, kw_only=True)
class WindParams:
    """Hub-height wind input; the mean/initial speed is ``operating.wind_speed``.

    Every kind is precomputed on a time grid (``sample_step``) over ``simulation.duration``;
    after the end the last value is held.
    """

    kind: str = param(choices=WIND_KINDS, default="steady", doc="wind model")
    sample_step: float = param("s", gt=0, le=1, default=0.05, doc="time grid of the precomputed wind series")
    # step / ramp
    change_time: float = param("s", ge=0, default=10.0, doc="step: time of the step; ramp: start of the ramp")
    change: float = param("m/s", ge=-50, le=50, default=2.0, doc="step/ramp: speed change (final - initial)")
    ramp_duration: float = param("s", gt=0, default=5.0, doc="ramp: duration")
    # IEC 61400-1 extreme operating gust (ed. 3, 6.3.3.2 / ed. 4 6.3.3.2)
    gust_start: float = param("s", ge=0, default=10.0, doc="gust: start time")
    gust_period: float = param("s", gt=0, le=60, default=10.5, doc="gust: duration T (IEC: 10.5 s)")
    turbine_class: str = param(choices=("I", "II", "III"), default="III",
                               doc="IEC wind turbine class (V_ref 50/42.5/37.5 m/s)")
    turbulence_class: str = param(choices=("A+", "A", "B", "C"), default="A",
                                  doc="IEC turbulence category (I_ref 0.18/0.16/0.14/0.12), used by the gust")
    # turbulence
    spectrum: str = param(choices=("kaimal", "von_karman"), default="kaimal", doc="turbulence spectrum")
    turbulence_intensity: float = param("-", ge=0, le=1, default=0.12, doc="sigma_u / mean speed")
    length_scale: float = param("m", ge=0, default=0.0,
                                doc="turbulence length scale; 0 = IEC 61400-1 value for the spectrum and hub height "
                                    "(Kaimal L_u = 8.1 Lambda_1, von Karman L = 3.5 Lambda_1, "
                                    "Lambda_1 = 0.7 min(z_hub, 60 m))")
    seed: int = param("-", ge=0, default=1, doc="random seed of the turbulent series")
    # per-blade inflow (off by default: the paper has uniform steady inflow)
    shear_exponent: float = param("-", ge=0, le=1, default=0.0, doc="power-law shear exponent (0 = uniform; IEC 0.2)")
    hub_height: float = param("m", gt=0, default=50.0, doc="hub height (not in the paper)")
    tower_shadow: bool = param(default=False, doc="potential-flow tower shadow on the blade passing the tower")
    tower_radius: float = param("m", gt=0, default=1.5, doc="tower radius at the rotor-bottom height")
    tower_clearance: float = param("m", gt=0, default=4.0, doc="rotor-plane distance upstream of the tower axis")

    def _validate(self, where: str) -> None:
        w = f"{where}." if where else ""
        if self.kind == "turbulent" and self.turbulence_intensity <= 0:
            raise ConfigError(f"{w}turbulence_intensity = {self.turbulence_intensity!r} -: must be > 0 for "
                              f"kind 'turbulent', allowed 0 < value <= 1")
        if self.tower_shadow and not self.tower_radius < self.tower_clearance:
            raise ConfigError(f"{w}tower_radius = {self.tower_radius!r} m: must be < tower_clearance = "
                              f"{self.tower_clearance:g} m")
