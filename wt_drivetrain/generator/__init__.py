"""ROS-free induction generator: d-q models of the paper's section IV (eqs. 17-23).

* :mod:`.machine`  parameters -> inductances, voltage amplitude convention
* :mod:`.grid`     supply voltage / frequency events vs time (kernel functions)
* :mod:`.models`   full (eq. 20) and reduced (eqs. 22-23) models, exact step kernels
* :mod:`.steady`   equivalent circuit, pull-out
* :mod:`.component` :class:`GeneratorComponent` (coupling step contract)
"""
from .component import (GeneratorComponent, OperatingPointCheck, OperatingPointWarning, check_operating_point,
                        kernel_args_of, operating_speed)
from .machine import Machine, machine_from_params, voltage_amplitude
from .models import (ELECTRICAL_FIELDS, generator_electrical_kernel, generator_steady_state_kernel,
                     generator_step_kernel, simulate_constant_speed)
from .steady import (Pullout, SteadyPoint, eigenvalues, equivalent_circuit, pullout, settling_time, slip_of_speed,
                     speed_of_slip, torque_speed_curve)

__all__ = [
    "ELECTRICAL_FIELDS", "GeneratorComponent", "Machine", "OperatingPointCheck", "OperatingPointWarning", "Pullout",
    "SteadyPoint", "check_operating_point", "eigenvalues", "equivalent_circuit", "settling_time", "generator_electrical_kernel",
    "generator_steady_state_kernel", "generator_step_kernel", "kernel_args_of", "machine_from_params",
    "operating_speed", "pullout", "simulate_constant_speed", "slip_of_speed", "speed_of_slip",
    "torque_speed_curve", "voltage_amplitude",
]
