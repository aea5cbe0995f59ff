"""Collocation on a fine mesh reached by continuation over coarser meshes.

A fine mesh is never started cold: the coarsest mesh of :func:`refinement_path` is solved from a
simulated start, and each finer one from the previous optimum (:mod:`.warm_start`).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..model.arm import ArmModel
from ..parameters import ArmParameters
from .collocation import CollocationSolution, CollocationTranscription
from .task import ControlGrid, Objective, Task
from .warm_start import WARM_IPOPT_OPTIONS, WarmStart

__all__ = ["MeshContinuation", "proximal_solve", "refinement_path"]


def refinement_path(mesh: int, coarsest: int = 3) -> tuple[int, ...]:
    """The meshes of a continuation ending at ``mesh``: halved while even and not below ``coarsest``
    (12 -> (3, 6, 12), 8 -> (4, 8), 3 -> (3,))."""
    path = [mesh]
    while path[-1] % 2 == 0 and path[-1] // 2 >= coarsest:
        path.append(path[-1] // 2)
    return tuple(reversed(path))


class MeshContinuation:
    """Collocation on a fine mesh reached by continuation over meshes (:func:`refinement_path`).

    The coarsest mesh is solved from a simulated start field with the smoothing continuation;
    each finer mesh starts from the previous optimum's primal-dual point interpolated onto it
    (:meth:`CollocationTranscription.warm_start_from`) and is solved with the exact model only.
    A fine mesh is never started cold: measured on the 4-segment arm, a cold start at 8 mesh
    intervals per control interval ends in IPOPT's restoration (docs/optimal_control.md).
    Same interface as :class:`CollocationTranscription` for :func:`.free_form_task.solve_task`.
    """

    method = "collocation"

    def __init__(
        self,
        task: Task,
        params: ArmParameters,
        *,
        objective: Objective | None = None,
        grid: ControlGrid | None = None,
        mesh: int = 12,
        degree: int = 3,
        coarsest: int = 3,
        constraints: str = "mixed",
    ) -> None:
        self.task, self.params, self.objective, self.grid, self.degree = task, params, objective, grid, degree
        self.constraints = constraints
        self.meshes = refinement_path(mesh, coarsest)
        first = CollocationTranscription(
            task, params, objective=objective, grid=grid, mesh=self.meshes[0], degree=degree, constraints=constraints
        )
        self.levels = [first] + [
            CollocationTranscription(
                task,
                params,
                objective=objective,
                grid=grid,
                mesh=m,
                degree=degree,
                models=first.built_models,
                constraints=constraints,
            )
            for m in self.meshes[1:]
        ]
        self.final = self.levels[-1]
        self.mesh, self.t_grid, self.h = self.final.mesh, self.final.t_grid, self.final.h

    def model(self, smoothing: float) -> ArmModel:
        return self.final.model(smoothing)

    def solve(
        self, start_field: np.ndarray, *, smoothing: tuple[float, ...] = (0.05, 0.0), reduced_hessian: bool = True, **kw
    ) -> CollocationSolution:
        """The continuation; the result is the finest mesh's, with every level's stages (key ``mesh``)."""
        start = time.perf_counter()
        stages: list[dict[str, Any]] = []
        iterations = 0
        sol: CollocationSolution | None = None
        prev: CollocationTranscription | None = None
        for level in self.levels:
            last = level is self.final
            if sol is None:
                sol = level.solve(start_field, smoothing=smoothing, reduced_hessian=reduced_hessian and last, **kw)
            else:
                assert prev is not None
                warm = level.warm_start_from(prev, sol)
                sol = level.solve(
                    None,
                    smoothing=(smoothing[-1],),
                    warm=warm,
                    reduced_hessian=reduced_hessian and last,
                    ipopt_options=WARM_IPOPT_OPTIONS,
                    **kw,
                )
            stages += [{**st, "mesh": level.mesh} for st in sol.stages]
            iterations += sol.iterations
            prev = level
        assert sol is not None
        sol.stages, sol.iterations, sol.wall_time = stages, iterations, time.perf_counter() - start
        return sol

    def doubled(self, sol: CollocationSolution, **kw) -> CollocationSolution:
        """The same problem on twice the final mesh, warm-started from ``sol`` (the mesh check)."""
        finer = CollocationTranscription(
            self.task,
            self.params,
            objective=self.objective,
            grid=self.grid,
            mesh=2 * self.mesh,
            degree=self.degree,
            models=self.final.built_models,
            constraints=self.constraints,
        )
        warm = finer.warm_start_from(self.final, sol)
        kw.setdefault("smoothing", (0.0,))
        return finer.solve(None, warm=warm, reduced_hessian=False, ipopt_options=WARM_IPOPT_OPTIONS, **kw)


def proximal_solve(
    tr: CollocationTranscription,
    warm: WarmStart,
    *,
    rho: float = 10.0,
    shrink: float = 3.0,
    rho_min: float = 1e-5,
    step_tol: float = 1e-6,
    max_outer: int = 30,
    inner_iter: int = 40,
    final_iter: int = 100,
    tol: float = 1e-6,
    constr_viol_tol: float = 1e-8,
    ipopt_options: dict[str, Any] | None = None,
) -> CollocationSolution:
    """IPOPT on a fine mesh by proximal-point continuation in the states, then on the NLP itself.

    Each outer solve minimises effort / scale + rho/2 |X - X_k|^2 (X the scaled collocation states,
    X_k the last outer solution) under all the constraints, from the last primal-dual point; rho
    falls by ``shrink`` after every converged outer solve (down to ``rho_min``) and rises 4-fold
    after a failed one (whose point is dropped). When an outer solve moves the states by less
    than ``step_tol`` (scaled), or after ``max_outer`` solves, IPOPT solves the NLP itself (rho = 0)
    from there; its status is the answer's.

    Why: started at a marched point with estimated multipliers, IPOPT's own steps on the 4-segment
    arm's M = 18 mesh needed a Hessian regularisation of 1-25 and then threw the constraint
    violation from 1e-5 to 5e2 (docs/optimal_control.md); the proximal term makes every outer
    problem's Hessian positive in the states and bounds its steps (measured: each outer solve
    converged in 6-18 iterations).
    """
    import casadi as ca

    from .task import field_effort

    start = time.perf_counter()
    wv, J, g, lbg, ubg, lbx, ubx, n_eq, _ = tr._build(0.0)
    n_u = tr.n * tr.n_controls
    nX = tr.nx * tr.degree * tr.N
    ref, weight = ca.MX.sym("ref", nX), ca.MX.sym("rho")
    e_ref = float(warm.objective_scale)
    f = J / e_ref + 0.5 * weight * ca.sumsqr(wv[n_u : n_u + nX] - ref)
    opts: dict[str, Any] = {
        "ipopt.tol": tol,
        "ipopt.constr_viol_tol": constr_viol_tol,
        "ipopt.acceptable_iter": 0,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "expand": True,
        "ipopt.mu_strategy": "monotone",
        "ipopt.mu_init": 1e-6,
        "ipopt.warm_start_init_point": "yes",
        "ipopt.warm_start_bound_push": 1e-9,
        "ipopt.warm_start_mult_bound_push": 1e-9,
        "ipopt.nlp_scaling_method": "gradient-based",
        **{f"ipopt.{k}": v for k, v in {**WARM_IPOPT_OPTIONS, **(ipopt_options or {})}.items()},
    }

    def solver(max_iter: int) -> ca.Function:
        o = {**opts, "ipopt.max_iter": max_iter}
        return ca.nlpsol("collocation_proximal", "ipopt", {"x": wv, "f": f, "g": g, "p": ca.vertcat(ref, weight)}, o)

    inner, final = solver(inner_iter), solver(final_iter)
    g_of = ca.Function("g", [wv], [g])
    bounds = {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
    w, lam_g, lam_x = warm.w, warm.lam_g, warm.lam_x
    stages: list[dict[str, Any]] = []
    iterations = 0
    for _ in range(max_outer):
        out = inner(x0=w, lam_g0=lam_g, lam_x0=lam_x, p=np.append(w[n_u : n_u + nX], rho), **bounds)
        status, it = str(inner.stats()["return_status"]), int(inner.stats()["iter_count"])
        iterations += it
        w_new = np.asarray(out["x"]).ravel()
        step = float(np.abs(w_new[n_u : n_u + nX] - w[n_u : n_u + nX]).max())
        effort = field_effort(tr.t_grid, tr.field_of(w_new), tr.objective)
        stages.append({"rho": rho, "ipopt_status": status, "iterations": it, "effort": effort, "state_step": step})
        if status != "Solve_Succeeded":
            rho *= 4.0
            continue
        w, lam_g, lam_x = w_new, np.asarray(out["lam_g"]).ravel(), np.asarray(out["lam_x"]).ravel()
        if step < step_tol:
            break
        rho = max(rho / shrink, rho_min)
    out = final(x0=w, lam_g0=lam_g, lam_x0=lam_x, p=np.append(w[n_u : n_u + nX], 0.0), **bounds)
    stats = final.stats()
    iterations += int(stats["iter_count"])
    w, lam_g, lam_x = np.asarray(out["x"]).ravel(), np.asarray(out["lam_g"]).ravel(), np.asarray(out["lam_x"]).ravel()
    effort = field_effort(tr.t_grid, tr.field_of(w), tr.objective)
    stages.append(
        {
            "rho": 0.0,
            "ipopt_status": str(stats["return_status"]),
            "iterations": int(stats["iter_count"]),
            "effort": effort,
        }
    )
    it_stats = stats.get("iterations", {})
    kkt = max(float(it_stats["inf_pr"][-1]), float(it_stats["inf_du"][-1])) if it_stats.get("inf_pr") else float("nan")
    gv = np.asarray(g_of(w)).ravel()
    viol = float(max(np.max(np.maximum(lbg - gv, 0.0)), np.max(np.maximum(gv - ubg, 0.0))))
    jac_nnz = ca.Function("jg", [wv], [ca.jacobian(g, wv)]).sparsity_out(0).nnz()
    return CollocationSolution(
        ipopt_status=str(stats["return_status"]),
        t_grid=tr.t_grid,
        activation=tr.field_of(w),
        effort=effort,
        iterations=iterations,
        mesh_times=tr.mesh_times,
        mesh_states=tr.mesh_states(w),
        kkt_error=kkt,
        constraint_violation=viol,
        stages=stages,
        wall_time=time.perf_counter() - start,
        size={"variables": int(wv.numel()), "constraints": int(g.numel()), "jacobian_nonzeros": int(jac_nnz)},
        w=w,
        lam_g=lam_g,
        lam_x=lam_x,
        objective_scale=e_ref,
        pressure_scale=tr.pscale,
    )
