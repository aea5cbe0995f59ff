"""The integrator inside a nonlinear program: the reach measure at one time, with exact sensitivities.

:func:`reach_function` wraps one ``casadi.integrator`` from 0 to the target time T* in an
MX function theta, u -> S(x(T*)) that IPOPT can differentiate. CasADi differentiates through
the integrator with SUNDIALS' own sensitivity equations, integrated with the state under
error control (``fsens_err_con``), so the derivatives are those of the integrated model,
not finite differences.

* Few parameters (the wave's ac_a and ac_t): forward sensitivities (``ad_weight = 0`` makes
  CasADi choose forward mode even for a scalar output).
* Many controls (free-form activation): adjoint (reverse) sensitivities, which need
  ``quad_err_con = True`` to be correct (the adjoint's quadratures must be under error
  control), and a checkpointing interpolation.

The initial pressures are the consistent ones of the initial state (which depend on theta
through the activation at t = 0), so IDAS starts consistently for every theta.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..formulation import Formulation
from ..parameters import SolverOptions
from ..simulate import _integrator_options
from .measure import straightness_function

__all__ = ["reach_function", "sensitivity_options"]


def sensitivity_options(options: SolverOptions, formulation: Formulation, mode: str) -> dict[str, Any]:
    """Integrator options for differentiating through it; mode 'forward' or 'reverse'."""
    if mode not in ("forward", "reverse"):
        raise ValueError(f"mode = {mode!r} is not allowed: use 'forward' or 'reverse'")
    n_z = formulation.model.n_segments if formulation.kind == "dae" else 0
    opts = _integrator_options(options, formulation.model.n_q, n_z)
    # IDAS derives the sensitivities' absolute tolerances from abstolv per state, which
    # CasADi's forward-sensitivity integrator does not accept: the scalar tolerance holds
    # velocities to atol (tighter, never looser, than the plain simulation).
    opts.pop("abstolv", None)
    opts["fsens_err_con"] = True
    if mode == "forward":
        opts["ad_weight"] = 0.0
    else:
        opts["ad_weight"] = 1.0
        opts["quad_err_con"] = True  # required for correct reverse-mode sensitivities
        pass
    return opts


def reach_function(
    formulation: Formulation,
    x0: np.ndarray,
    grid: np.ndarray,
    options: SolverOptions,
    mode: str = "forward",
) -> ca.Function:
    """(theta, u) -> (S, xf): straightness at the last grid time, and the state there.

    Parameters
    ----------
    formulation : the model's DAE (IDAS) or ODE (CVODES), with the command's theta and u.
    x0 : consistent initial state (8n,).
    grid : integration times [s], increasing from 0; the controls switch at grid[1:-1].
    options : solver and tolerances (its duration and output step are ignored).
    mode : 'forward' or 'reverse' sensitivities (see the module docstring).
    """
    grid = np.asarray(grid, dtype=float)
    dae = formulation.dae
    n_u = dae["u"].numel()
    n_int = len(grid) - 1
    opts = sensitivity_options(options, formulation, mode)
    theta = ca.MX.sym("theta", dae["p"].numel())
    u = ca.MX.sym("u", n_u, n_int)
    x: ca.MX = ca.MX(ca.DM(x0))
    # One integrator per interval, chained: CasADi's adjoint of a single integrator with
    # controls switching on its output grid crashed (segfault) for non-uniform controls.
    for k in range(n_int):
        integ = ca.integrator(f"reach_interval_{k}", options.solver, dae, float(grid[k]), [float(grid[k + 1])], opts)
        uk = u[:, k] if n_u else ca.DM(0, 1)
        args: dict[str, Any] = {"x0": x, "p": theta, "u": uk}
        if formulation.kind == "dae":
            args["z0"] = formulation.pressure(float(grid[k]), x, theta, uk)
        x = integ(**args)["xf"]
    xf = x
    S = straightness_function(formulation.model)(xf)
    return ca.Function("reach", [theta, u], [S, xf], ["theta", "u"], ["S", "xf"])
