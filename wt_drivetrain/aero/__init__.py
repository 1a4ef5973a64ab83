"""ROS-free rotor aerodynamics (paper §III): polars, BEM, Cp/Cq/Ct surfaces, wind inputs, step component."""
