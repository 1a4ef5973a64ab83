# Physically consistent generator preset: an OVERLAY on the paper preset, changing only these keys.
#   wt-drivetrain generator config/paper.yaml config/generating.yaml
#   ros2 run ... --ros-args --params-file config/paper.yaml --params-file config/generating.yaml
# Why: with Table III on the 50 Hz grid (p = 2, 1500 rpm synchronous) the paper's generator speed
# 18 rpm x 34.654 = 623.8 rpm gives slip +0.584: the machine MOTORS, beyond pull-out (|s| > 0.029).
# Here the squirrel-cage machine is fed by a full-scale frequency converter (as in full-converter
# SCIG turbines) at 20.61 Hz with V/f scaling (U = 380 V * 20.61/50 = 156.6 V, rated flux), so at
# 623.8 rpm (electrical 20.79 Hz) the slip is -0.0089: it generates -2445 N*m (157 kW), within 0.5 % of
# the BEM aerodynamic torque at the operating point (85.1 kN*m / 34.654 = 2456 N*m, 160 kW; wt-drivetrain
# aero), so the coupled run starts near torque balance; well inside pull-out (slip -0.070, -10.3 kN*m).  Table III values, the drivetrain and the operating point are unchanged.
# See docs/generator.md.
/**:
  ros__parameters:
    generator:
      model: full                       # [-]      eq. (20): keeps the stator transient (exact integration)
      supply: converter                 # [-]      stator fed at converter_frequency with V/f-scaled voltage
      converter_frequency: 20.61        # [Hz]     synchronous speed 618.3 rpm -> slip -0.0089 at 623.8 rpm
