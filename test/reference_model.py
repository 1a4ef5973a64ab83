"""Independent reference for the coupled solver: the paper's equations written out directly
(eq. (2) mechanics, eqs. (17)-(21) full d-q machine) and integrated by scipy's ``solve_ivp``.

No zero-order hold, no exact exponentials, no shared kernels except the aerodynamic surface lookup
(the same algebraic function of wind, speed and pitch).  Used by the tests and the benchmarks.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def reference_rhs(sim):
    """RHS f(t, y), y = [phi (8), phi' (8), Re/Im psi_s, Re/Im psi_r], for a built Simulation."""
    from wt_drivetrain.aero.component import aero_step_kernel
    from wt_drivetrain.generator.machine import machine_from_params

    c, model = sim.config, sim.model
    m = machine_from_params(c.generator)
    J, C, D = (np.asarray(a) for a in (model.J, model.C, model.D))
    Jinv = np.linalg.inv(J)
    aero_args = sim.aero.kernel_args()
    we, us, d, pitch = m.w_supply, m.u_supply, m.lss * m.lrr - m.lm ** 2, c.operating.pitch

    def rhs(t, y):
        phi, phid = y[:8], y[8:16]
        ps, pr = complex(y[16], y[17]), complex(y[18], y[19])
        i_s = (m.lrr * ps - m.lm * pr) / d                           # eq. (19)
        i_r = (-m.lm * ps + m.lss * pr) / d
        dps = us - m.rs * i_s - 1j * we * ps                         # eq. (17)
        dpr = -m.rr * i_r - 1j * (we - m.pole_pairs * phid[7]) * pr  # eq. (18), u_r = 0
        tg = 1.5 * m.pole_pairs * m.lm / d * (ps * pr.conjugate()).imag  # eq. (21)
        ta = aero_step_kernel(t, phid[0], phi[0], pitch, *aero_args)[0]
        ext = np.zeros(8)
        ext[0], ext[7] = ta, tg
        acc = Jinv @ (ext - C @ phi - D @ phid)                      # eq. (2)
        return np.concatenate([phid, acc, [dps.real, dps.imag, dpr.real, dpr.imag]])

    return rhs


def solve_reference(sim, duration, t_eval, rtol=1e-10, atol=1e-12, method="Radau", max_step=2e-4):
    """Integrate from the Simulation's current initial state (before ``run``)."""
    y0 = np.concatenate([sim.drivetrain.state, sim.generator.state])
    sol = solve_ivp(reference_rhs(sim), (0, duration), y0, method=method, t_eval=t_eval, rtol=rtol,
                    atol=atol, max_step=max_step)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol
