# Physically consistent generator preset: an OVERLAY on the paper preset, changing only these keys.
#   wt-drivetrain generator config/paper.yaml config/generating.yaml
#   ros2 run ... --ros-args --params-file config/paper.yaml --params-file config/generating.yaml
# Why: with Table III on the 50 Hz grid (p = 2, 1500 rpm synchronous) the paper's generator speed
# 18 rpm x 34.654 = 623.8 rpm gives slip +0.584: the machine MOTORS, beyond pull-out (|s| > 0.029).
# Here the squirrel-cage machine is fed by a full-scale frequency converter (as in full-converter
# SCIG turbines) at 20.65 Hz with V/f scaling (U = 380 V * 20.65/50 = 156.9 V, rated flux), so at
# 623.8 rpm (electrical 20.79 Hz) the slip is -0.0069: it generates about -1.9 kN*m (123 kW), close to
# the aerodynamic torque expected at 6 m/s (~130 kW / 65.3 rad/s ~ 2.0 kN*m), well inside pull-out
# (slip -0.070, -10.3 kN*m).  Table III values, the drivetrain and the operating point are unchanged.
# See docs/generator.md.
/**:
  ros__parameters:
    generator:
      model: full                       # [-]      eq. (20): keeps the stator transient (exact integration)
      supply: converter                 # [-]      stator fed at converter_frequency with V/f-scaled voltage
      converter_frequency: 20.65        # [Hz]     synchronous speed 619.5 rpm -> slip -0.0069 at 623.8 rpm
