"""The integrator inside a nonlinear program: the reach measure at one time, with exact sensitivities.

:func:`reach_function` wraps one ``casadi.integrator`` from 0 to the target time T* in an
MX function theta, u -> S(x(T*)) that IPOPT can differentiate. CasADi differentiates through
the integrator with SUNDIALS' own sensitivity equations, integrated with the state under
error control (``fsens_err_con``), so the derivatives are those of the integrated model,
not finite differences.

* Few parameters (the wave's ac_a and ac_t): :class:`ForwardReach` integrates the forward
  variational equations with the state itself, compiled to C; ``reach_function(...,
  'forward')`` is CasADi's own forward mode (``ad_weight = 0``), kept as the reference the
  tests compare it with.
* Many controls (free-form activation): adjoint (reverse) sensitivities, which need
  ``quad_err_con = True`` to be correct (the adjoint's quadratures must be under error
  control).

The initial pressures are the consistent ones of the initial state (which depend on theta
through the activation at t = 0), so IDAS starts consistently for every theta.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from ..codegen import dynamics_function, resolve_backend
from ..formulation import Formulation
from ..integration.options import integrator_options
from ..integration.ordering import ordered_integrator, reorder, state_order
from ..parameters import SolverOptions
from .measure import straightness_function

__all__ = ["ForwardReach", "reach_function", "sensitivity_options"]


def sensitivity_options(options: SolverOptions, formulation: Formulation, mode: str) -> dict[str, Any]:
    """Integrator options for differentiating through it; mode 'forward' or 'reverse'."""
    if mode not in ("forward", "reverse"):
        raise ValueError(f"mode = {mode!r} is not allowed: use 'forward' or 'reverse'")
    model = formulation.model
    n_z = model.n_segments if formulation.kind == "dae" else 0
    opts = integrator_options(options, model.n_q, n_z, model.params.perturbation)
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
    order = state_order(options.state_order, formulation.model.n_segments)
    dae = reorder(formulation.dae, order)  # the integrators see x[order]; x below is in the model's order
    n_u = dae["u"].numel()
    n_int = len(grid) - 1
    opts = sensitivity_options(options, formulation, mode)
    theta = ca.MX.sym("theta", dae["p"].numel())
    u = ca.MX.sym("u", n_u, n_int)
    x: ca.MX = ca.MX(ca.DM(x0))
    # One integrator per interval, chained: CasADi's adjoint of a single integrator with
    # controls switching on its output grid crashed (segfault) for non-uniform controls.
    for k in range(n_int):
        span = (float(grid[k]), [float(grid[k + 1])])
        integ = ordered_integrator(f"reach_interval_{k}", options.solver, dae, *span, opts, order).function()
        uk = u[:, k] if n_u else ca.DM(0, 1)
        args: dict[str, Any] = {"x0": x, "p": theta, "u": uk}
        if formulation.kind == "dae":
            args["z0"] = formulation.pressure(float(grid[k]), x, theta, uk)
        x = integ(**args)["xf"]
    xf = x
    S = straightness_function(formulation.model)(xf)
    return ca.Function("reach", [theta, u], [S, xf], ["theta", "u"], ["S", "xf"])


def _variational_dae(d: dict, directions: Sequence[int]) -> dict:
    """The DAE augmented with its forward variational equations for theta[directions].

    With S_x = dx/dtheta_j and S_z = dz/dtheta_j (j in directions):

        S_x' = f_x S_x + f_z S_z + f_theta_j,     0 = g_x S_x + g_z S_z + g_theta_j.

    The right-hand sides are forward-mode directional derivatives (``casadi.jtimes``), not the
    Jacobians f_x, f_z times S: the same numbers (to rounding) in about 2.5 times fewer
    operations (27k against 69k on the 20-segment DAE), so the C compiles and each residual
    call runs in a fraction of the time. ``d`` is a formulation's equations (CasADi's integrator
    dict form), in the order the integrator sees its state; returns the augmented equations in
    the same form.
    """
    x, p = d["x"], d["p"]
    z = d.get("z", ca.SX(0, 1))
    k = len(directions)
    Sx = ca.SX.sym("Sx", x.numel(), k)
    Sz = ca.SX.sym("Sz", z.numel(), k)
    unit = ca.DM.zeros(p.numel(), k)  # d theta / d theta_j
    for column, j in enumerate(directions):
        unit[j, column] = 1.0
    point, tangent = ca.vertcat(x, z, p), ca.vertcat(Sx, Sz, unit)

    def variational(expr):
        return ca.jtimes(expr, point, tangent)

    aug = {
        "x": ca.vertcat(x, ca.vec(Sx)),
        "p": p,
        "u": d["u"],
        "t": d["t"],
        "ode": ca.vertcat(d["ode"], ca.vec(variational(d["ode"]))),
    }
    if "alg" in d:
        aug["z"] = ca.vertcat(z, ca.vec(Sz))
        aug["alg"] = ca.vertcat(d["alg"], ca.vec(variational(d["alg"])))
    return aug


def newton_jacobian(fn: ca.Function, aug: dict, d: dict, k: int) -> ca.Function:
    """jac_<fn>: a block-diagonal Jacobian of the augmented DAE for the integrator's Newton iteration.

    It keeps the diagonal blocks (the model's own Jacobian, once per direction) and drops the
    second-derivative coupling of S into the state: a simplified Newton matrix, like the one
    SUNDIALS' staggered sensitivity corrector uses. It changes how the corrector converges,
    not the equations solved, so the sensitivities stay exact to the integration tolerance;
    and it compiles in a fraction of the time of the exact one. ``d``: the equations that ``aug``
    augments, in the same state order.
    """
    z = d.get("z", ca.SX(0, 1))
    eye = ca.DM.eye(k)
    blocks = {("ode", "x"): ca.jacobian(d["ode"], d["x"]), ("ode", "z"): ca.jacobian(d["ode"], z)}
    if "alg" in d:
        blocks[("alg", "x")] = ca.jacobian(d["alg"], d["x"])
        blocks[("alg", "z")] = ca.jacobian(d["alg"], z)
    inputs = [aug["t"], aug["x"], aug.get("z", ca.SX(0, 1)), aug["p"], aug["u"]]
    outs_sym = [ca.SX.sym("out_" + name, fn.sparsity_out(i)) for i, name in enumerate(fn.name_out())]
    outputs, names = [], []
    for i_out, o in enumerate(fn.name_out()):
        for i_in, name in enumerate(fn.name_in()):
            block = blocks.get((o, name))
            if block is not None and block.numel() > 0:
                outputs.append(ca.diagcat(block, ca.kron(eye, block)))
            else:
                outputs.append(ca.SX(fn.size1_out(i_out), fn.numel_in(i_in)))
            names.append(f"jac_{o}_{name}")
    return ca.Function(
        f"jac_{fn.name()}", inputs + outs_sym, outputs, fn.name_in() + ["out_" + o for o in fn.name_out()], names
    )


_BUILT: dict[tuple, tuple[Any, ...]] = {}
"""The augmented equations built per (model, kind, directions, state order, backend), so that the points of an
amplitude curve (one problem each, one shared model) build and load them once."""


def _dynamics(formulation: Formulation, dae: dict, options: SolverOptions, directions: list[int], backend: str):
    """(compiled library or None, the integrator's dynamics) of the augmented DAE for ``backend``.

    'compiled' builds the C now if it is not cached; 'vm' integrates the augmented equations on CasADi's
    virtual machine with CasADi's exact Jacobian; 'auto' uses the cached library, else the virtual
    machine with the simplified Newton Jacobian of the compiled code (CasADi's ``custom_jacobian``,
    the same iteration matrix, about 2.5 times slower than compiled on 20 segments) while a detached
    process builds the library for later runs (:func:`octo_casadi.codegen.build_in_background`).
    """
    if backend not in ("compiled", "vm", "auto"):
        raise ValueError(f"backend = {backend!r} is not allowed: use 'compiled', 'vm' or 'auto'")
    model = formulation.model
    key = (id(model), formulation.kind, tuple(directions), options.state_order, backend)
    if key in _BUILT and _BUILT[key][0] is model:
        return _BUILT[key][1:]
    k = len(directions)
    aug = _variational_dae(dae, directions)
    compiled, dynamics = None, aug
    if backend != "vm":
        name = f"octo_arm_sens{k}_{formulation.kind}_{model.n_segments}"
        if options.state_order != "model":
            name += "_" + options.state_order
        fn = dynamics_function(aug, name)
        jacobian = newton_jacobian(fn, aug, dae, k)
        what = f"the variational equations of {model.n_segments} segments ({k} direction{'s' * (k > 1)})"
        compiled = resolve_backend(fn, backend, what=what, jacobian=jacobian)
        if compiled is not None:
            dynamics = compiled.function
        else:
            inputs = fn.sx_in()
            options_vm = {"custom_jacobian": jacobian, "jac_penalty": 0}
            dynamics = ca.Function(name, inputs, fn(*inputs), fn.name_in(), fn.name_out(), options_vm)
    if backend != "auto" or compiled is not None:  # an 'auto' fallback looks for the library again next time
        if len(_BUILT) > 16:
            _BUILT.clear()
        _BUILT[key] = (model, compiled, dynamics)
    return compiled, dynamics


class ForwardReach:
    """S(x(T)) [-] and its exact gradient with respect to chosen entries of theta.

    The forward variational equations are integrated with the state, under the same error
    control, by one IDAS/CVODES run; with ``backend='compiled'`` the augmented equations and
    a simplified (block-diagonal) Newton Jacobian are compiled to C and cached, which on the
    20-segment arm makes a gradient about ten times cheaper than CasADi's own forward
    sensitivities through the virtual machine (docs/optimal_control.md). ``backend='vm'``
    integrates the same augmented equations with CasADi's exact Jacobian.

    Parameters
    ----------
    formulation : the model's DAE or ODE with the command's theta (no controls).
    x0 : consistent initial state (8n,).
    t_end : the time T [s] at which S is measured.
    options : solver and tolerances.
    directions : which entries of theta to differentiate with respect to.
    backend : 'compiled', 'vm' or 'auto' (the library if cached, else the virtual machine while
        it is built in the background; see :func:`_dynamics`).
    """

    def __init__(
        self,
        formulation: Formulation,
        x0: np.ndarray,
        t_end: float,
        options: SolverOptions,
        directions: Sequence[int],
        backend: str = "vm",
    ) -> None:
        if formulation.dae["u"].numel():
            raise ValueError("ForwardReach: the command has controls; use reach_function(..., mode='reverse')")
        self.formulation = formulation
        self.directions = list(directions)
        self.x0 = np.asarray(x0, dtype=float)
        k = len(self.directions)
        model = formulation.model
        n_x = 2 * model.n_q
        # The integrator sees the state, and each sensitivity, in the solver's order (integration.ordering).
        order = state_order(options.state_order, model.n_segments)
        dae = reorder(formulation.dae, order)
        n_z = model.n_segments if formulation.kind == "dae" else 0
        opts = integrator_options(options, model.n_q, n_z, model.params.perturbation)
        if "abstolv" in opts:  # sensitivities per unit parameter get the tolerance of their state
            tol = opts["abstolv"]
            opts["abstolv"] = tol[:n_x] * (1 + k) + tol[n_x:] * (1 + k)
        self.compiled, dynamics = _dynamics(formulation, dae, options, self.directions, backend)
        aug_order = np.concatenate([order + j * n_x for j in range(1 + k)])  # x and each column of S_x
        self.integrator = ordered_integrator(
            "reach_sensitivity", options.solver, dynamics, 0.0, [float(t_end)], opts, aug_order
        )
        xs = ca.SX.sym("x", n_x)
        S = straightness_function(model)(xs)
        self._measure = ca.Function("measure", [xs], [S, ca.jacobian(S, xs)])
        theta = ca.SX.sym("theta", formulation.dae["p"].numel())
        p0 = formulation.pressure(0.0, ca.DM(self.x0), theta, ca.DM(0, 1))
        self._z0 = ca.Function("z0", [theta], [p0, ca.jacobian(p0, theta)[:, self.directions]])
        self.evaluations = 0

    def __call__(self, theta: Sequence[float]) -> tuple[float, np.ndarray]:
        """(S, dS/dtheta[directions]) at theta."""
        theta = np.asarray(theta, dtype=float)
        k = len(self.directions)
        n_x = self.x0.size
        args: dict[str, Any] = {"x0": np.concatenate([self.x0, np.zeros(n_x * k)]), "p": theta}
        if self.formulation.kind == "dae":
            z0, dz0 = self._z0(theta)
            args["z0"] = np.concatenate([np.asarray(z0).ravel(), np.asarray(dz0).ravel(order="F")])
        xf = np.asarray(self.integrator(**args)["xf"]).ravel()
        self.evaluations += 1
        S, dS = self._measure(xf[:n_x])
        sens = xf[n_x:].reshape(k, n_x).T  # column j: dx/dtheta_j (vec stacks columns)
        return float(S), (np.asarray(dS) @ sens).ravel()
