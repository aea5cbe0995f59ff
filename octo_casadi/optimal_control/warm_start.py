"""Warm starts of a collocation mesh from a coarser mesh's optimum (the mesh continuation's step).

:meth:`WarmStarting.warm_start_from` carries a coarser solution onto this mesh: the states are
interpolated, then made to meet this mesh's collocation equations with the controls fixed
(:meth:`~WarmStarting.march`, one mesh interval after another; else :meth:`~WarmStarting.project`,
the whole system at once), and the multipliers are this mesh's discrete adjoint
(:meth:`~WarmStarting.adjoint_multipliers`), so that IPOPT starts from a primal-dual point whose
Lagrangian is stationary in the states and pressures. A mixin of
:class:`~.collocation.CollocationTranscription`, whose mesh, scaling and NLP it uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from threadpoolctl import threadpool_limits

from ..parameters import ParameterError

if TYPE_CHECKING:
    from .collocation import CollocationSolution, CollocationTranscription

__all__ = ["WARM_IPOPT_OPTIONS", "WarmStart", "WarmStarting"]


WARM_IPOPT_OPTIONS = {"mumps_pivtol": 1e-4, "mumps_pivtolmax": 0.1}
"""IPOPT options of a warm-started finer mesh. Measured (4-segment arm, M = 3 -> 6): with MUMPS's
default pivot tolerance (1e-6) IPOPT's inertia test asked for a Hessian regularisation of 1e3-1e11
although the reduced Hessian was positive (+0.19), and it crawled (stopped after 40-180 iterations
at a dual infeasibility of 3.7e-3); with 1e-4 it needed no regularisation and converged in 52."""


@dataclass
class WarmStart:
    """A primal-dual point for one mesh (:meth:`CollocationTranscription.warm_start_from`)."""

    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    objective_scale: float


class WarmStarting:
    """The warm-start methods of :class:`~.collocation.CollocationTranscription`."""

    def project(self, w: np.ndarray, smoothing: float = 0.0, tol: float = 1e-8) -> tuple[np.ndarray, str]:
        """w with its controls kept and its states and pressures solving this mesh's collocation
        equations (Newton by IPOPT on the square system, objective 0); returns (w, IPOPT status)."""
        wv, J, g, lbg, ubg, lbx, ubx, n_eq, _ = self.build_nlp(smoothing)
        n_u = self.n * self.n_controls
        lo, hi = lbx.copy(), ubx.copy()
        lo[:n_u] = hi[:n_u] = np.clip(w[:n_u], 0.0, 1.0)
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": tol}
        opts["ipopt.constr_viol_tol"] = tol  # a square system stops at this violation (default 1e-4)
        solver = ca.nlpsol("collocation_projection", "ipopt", {"x": wv, "f": 0, "g": g[:n_eq]}, opts)
        out = solver(x0=w, lbx=lo, ubx=hi, lbg=0, ubg=0)
        return np.asarray(out["x"]).ravel(), str(solver.stats().get("return_status"))

    def _march_functions(self, smoothing: float, tol: float) -> tuple[ca.Function, ca.Function]:
        """One mesh interval's residual with its Jacobian, and CasADi's Newton rootfinder on it, for
        :meth:`march` (built once per smoothing and tolerance: the reduced-space route marches at
        every trial point)."""
        cache = self.__dict__.setdefault("_march_cache", {})
        key = (float(smoothing), float(tol))
        if key not in cache:
            d, nx, n, nz = self.degree, self.nx, self.n, self.nz
            F = self._interval_function(self.model(smoothing), variable_step=True)
            xs0, u, hs = ca.SX.sym("xs0", nx), ca.SX.sym("u", n), ca.SX.sym("hs")
            V = ca.SX.sym("V", nx * d + nz * d)
            Xs, Zs = ca.reshape(V[: nx * d], nx, d), ca.reshape(V[nx * d :], nz, d)
            dyn, alg = F(xs0, Xs, Zs, u, hs)
            r = ca.vertcat(ca.vec(dyn), ca.vec(alg))
            res = ca.Function("interval_residual", [V, ca.vertcat(xs0, u, hs)], [r, ca.jacobian(r, V)])
            fast = ca.rootfinder(
                "collocation_march",
                "newton",
                ca.Function("interval_r", [V, ca.vertcat(xs0, u, hs)], [r]),
                {"abstol": tol, "max_iter": 30, "error_on_fail": False},
            )
            cache[key] = (res, fast)
        return cache[key]

    def march(self, w: np.ndarray, smoothing: float = 0.0, tol: float = 1e-10) -> tuple[np.ndarray, str]:
        """w with its controls kept and its states and pressures solving this mesh's collocation
        equations, one mesh interval after the other (Radau IIA as a time stepper); returns (w, status).

        On each interval, Newton on its (8n + nz) d equations, started from w's own values there.
        Where that fails, a continuation in the step: the interval's equations solved for the step
        lambda h, lambda from 0.05 to 1 (the step shortened where Newton fails, lengthened where it
        succeeds), from the interval's start state, which solves them at lambda = 0. That follows
        the branch of discrete solutions that the Radau step is, and says where it folds (the
        status names the interval and the fraction of h). Measured on the 4-segment arm: the
        least wave marches at M = 12, 18 and 24 with 1-5 intervals continued (Newton and a line
        search from the interval's start failed there); the M = 6 optimum's field folds at M = 12 on
        the interval from 62.5 ms, at 0.80 h, where the linearised arm has a real unstable
        eigenvalue of up to 181 1/s (docs/optimal_control.md).

        The whole square system at once (:meth:`project`) can fail where this does not: measured on
        the 4-segment arm, IPOPT on the 6,480 equations of M = 12, started from a plain simulation of
        the M = 6 optimum's field, ended in ``Infeasible_Problem_Detected``.

        The dense solves run with one BLAS thread: measured on the 2-core machine under a load
        of 4-5, a 108 x 108 ``numpy.linalg.solve`` took 18.8 ms with OpenBLAS's threads against
        0.2 ms with one, and made 94% of a reduced-space solve's time."""
        with threadpool_limits(1, user_api="blas"):
            return self._march(w, smoothing, tol)

    def _march(self, w: np.ndarray, smoothing: float, tol: float) -> tuple[np.ndarray, str]:
        d, nx, n, nz, N = self.degree, self.nx, self.n, self.nz, self.N
        res, fast = self._march_functions(smoothing, tol)

        def solve(guess: np.ndarray, par: np.ndarray, max_iter: int = 40) -> np.ndarray | None:
            v = np.asarray(fast(guess, par)).ravel()
            if fast.stats().get("success", False) and np.all(np.isfinite(v)):
                return v
            # then plain Newton with a dense LU of the interval's Jacobian (108 x 108 at 4
            # segments), slower: measured, CasADi's 'newton' rootfinder failed on intervals that
            # this solves (the 4-segment arm's M = 6 field at M = 12 and 36)
            v = np.asarray(guess, dtype=float).copy()
            for _ in range(max_iter):
                rv, Jv = res(v, par)
                rv = np.asarray(rv).ravel()
                if not np.all(np.isfinite(rv)):
                    return None
                if np.abs(rv).max() < tol:
                    return v
                try:
                    v = v - np.linalg.solve(np.asarray(Jv), rv)
                except np.linalg.LinAlgError:
                    return None
            return None

        n_u = n * self.n_controls
        U = np.asarray(w[:n_u]).reshape(self.n_controls, n)
        X = np.asarray(w[n_u : n_u + nx * d * N]).reshape(d * N, nx).T.copy()
        Z = np.asarray(w[n_u + nx * d * N :]).reshape(d * N, nz).T.copy()
        x = self.initial_state() / self.xscale
        self.march_continued = []
        for k in range(N):
            cols = slice(k * d, (k + 1) * d)
            guess = np.concatenate([X[:, cols].ravel(order="F"), Z[:, cols].ravel(order="F")])
            par = np.concatenate([x, U[self.control_of[k]]])
            h_s = float(self.steps[k]) / self.task.target_time
            v = solve(guess, np.append(par, h_s))
            if v is None:  # continuation in the step from the interval's start
                prev = k * d - 1
                v = np.concatenate([np.tile(x, d), np.tile(Z[:, prev] if prev >= 0 else Z[:, 0], d)])
                lam, step = 0.0, 0.05
                while lam < 1.0:
                    trial = min(lam + step, 1.0)
                    v_new = solve(v, np.append(par, trial * h_s))
                    if v_new is None:
                        step /= 4.0
                        if step < 1e-4:
                            r = float(np.max(np.abs(np.asarray(res(v, np.append(par, trial * h_s))[0]))))
                            return w, (
                                f"Newton failed on mesh interval {k} (t = {self.mesh_times[k]:.4g} s): the "
                                f"continuation in the step stalls at {lam:.4f} h (residual {r:.2g})"
                            )
                        continue
                    v, lam, step = v_new, trial, min(2.0 * step, 0.5)
                self.march_continued.append(k)
            X[:, cols] = v[: nx * d].reshape(d, nx).T
            Z[:, cols] = v[nx * d :].reshape(d, nz).T
            x = X[:, (k + 1) * d - 1]
        return np.concatenate([np.asarray(w[:n_u]), X.ravel(order="F"), Z.ravel(order="F")]), "Solve_Succeeded"

    def adjoint_multipliers(self, w: np.ndarray, lam_task: np.ndarray, objective_scale: float) -> np.ndarray:
        """The collocation equations' multipliers that make the Lagrangian stationary in the states
        and pressures at w, given the task constraints' multipliers: one sparse LU of the
        collocation Jacobian's transpose (the discrete adjoint). For f = effort / objective_scale."""
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        wv, J, g, lbg, ubg, lbx, ubx, n_eq, _ = self.build_nlp(0.0)
        n_u = self.n * self.n_controls
        fn = ca.Function("adjoint_parts", [wv], [ca.gradient(J / objective_scale, wv), ca.jacobian(g, wv)])
        grad, jac = fn(w)
        Jg = sp.csc_matrix(jac.sparse())
        rhs = np.asarray(grad).ravel()[n_u:] + Jg[n_eq:, n_u:].T @ lam_task
        return spla.splu(sp.csc_matrix(Jg[:n_eq, n_u:].T)).solve(-rhs)

    def estimated_multipliers(
        self, w: np.ndarray, objective_scale: float, active_margin: float = 0.2
    ) -> tuple[np.ndarray, np.ndarray]:
        """Multipliers (lam_g, lam_x) for a primal point w that has none (CasADi's signs, for f =
        effort / objective_scale): the task rows' and the control bounds' by nonnegative least squares
        on the reduced gradient, the collocation equations' by the discrete adjoint.

        With the states following the controls through the collocation equations, the Lagrangian
        is stationary in the controls when grad_u f + R^T lam_task + lam_u = 0, R the reduced
        Jacobian of the task rows (one sparse LU of the collocation Jacobian). Only task rows within
        ``active_margin`` (scaled) of their bound, and controls within 1e-6 of a bound, may carry a
        multiplier, with the sign of an active bound (scipy.optimize.nnls). Zero multipliers
        instead (no estimate) make IPOPT's first direction switch every control off: measured on
        the 4-segment arm at M = 18 and 30, a direction of norm 4-5 (scaled), and the constraint
        violation rose from 1e-2 to 60-100 on a step of 0.03 of it.
        """
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla
        from scipy.optimize import nnls

        wv, J, g, lbg, ubg, lbx, ubx, n_eq, _ = self.build_nlp(0.0)
        n_u = self.n * self.n_controls
        fn = ca.Function("multiplier_parts", [wv], [ca.gradient(J / objective_scale, wv), ca.jacobian(g, wv), g])
        grad, jac, gval = fn(w)
        grad, gval = np.asarray(grad).ravel(), np.asarray(gval).ravel()
        Jg = sp.csc_matrix(jac.sparse())
        lu_t = spla.splu(sp.csc_matrix(Jg[:n_eq, n_u:].T))
        G_task = Jg[n_eq:]
        Y = lu_t.solve(np.asarray(G_task[:, n_u:].T.todense()))  # Jx^-T Gx^T
        R = np.asarray(G_task[:, :n_u].todense()) - Y.T @ np.asarray(Jg[:n_eq, :n_u].todense())
        lo, hi = lbg[n_eq:], ubg[n_eq:]
        near_lo = np.flatnonzero(np.isfinite(lo) & (gval[n_eq:] - lo < active_margin))
        near_hi = np.flatnonzero(np.isfinite(hi) & (hi - gval[n_eq:] < active_margin))
        u = np.asarray(w[:n_u])
        at_lo, at_hi = np.flatnonzero(u <= lbx[:n_u] + 1e-6), np.flatnonzero(u >= ubx[:n_u] - 1e-6)
        eye = np.eye(n_u)
        # columns: -R^T (lower task bounds, lam <= 0), +R^T (upper), -e_i (lower control bounds), +e_i
        A = np.hstack([-R[near_lo].T, R[near_hi].T, -eye[:, at_lo], eye[:, at_hi]])
        coef, _ = nnls(A, -grad[:n_u]) if A.shape[1] else (np.zeros(0), 0.0)
        k1, k2, k3 = len(near_lo), len(near_lo) + len(near_hi), len(near_lo) + len(near_hi) + len(at_lo)
        lam_task = np.zeros(len(lo))
        lam_task[near_lo], lam_task[near_hi] = -coef[:k1], coef[k1:k2]
        lam_x = np.zeros(len(w))
        lam_x[at_lo], lam_x[at_hi] = -coef[k2:k3], coef[k3:]
        lam_eq = lu_t.solve(-(grad[n_u:] + G_task[:, n_u:].T @ lam_task))
        return np.concatenate([lam_eq, lam_task]), lam_x

    def warm_start_from(
        self, coarse: CollocationTranscription, sol: CollocationSolution, *, project: bool = True
    ) -> WarmStart:
        """The coarse solve's primal-dual point carried onto this (finer) mesh, for :meth:`solve`.

        The states are the coarse collocation polynomials evaluated at this mesh's collocation
        points (exact: they are the coarse solution's own continuous states), the pressures the
        polynomials through the coarse pressures; the controls are kept (same control grid).
        The multipliers of the collocation equations approximate the adjoint times the mesh
        step, so each new one is the multiplier of the coarse point it falls on (same Radau
        index) times h_fine / h_coarse; a task constraint keeps its multiplier where its mesh
        point is a coarse one and starts at 0 where it is new. Sets this mesh's pressure scale
        to the coarse one's, so the scaled pressures carry over.

        With ``project`` (the default) the primal point is instead made to satisfy this mesh's
        collocation equations exactly for the coarse controls (:meth:`march`, else :meth:`project`,
        started from a plain simulation of the coarse field sampled on this mesh; ``projection_status``
        says which succeeded, or where the march failed). Measured on the 4-segment
        arm (3 -> 6 mesh intervals per control interval): the interpolated polynomials violate
        the fine equations by 1.5e3 (scaled; the stiff constraint forces and fast modes), and
        IPOPT from there made steps of 1e-4 of its direction and stopped at its iteration limit.
        After a successful projection, the collocation multipliers are the discrete adjoint of
        the fine mesh (:meth:`adjoint_multipliers`, given the carried task multipliers), so that
        the Lagrangian is stationary in the states and pressures; interpolated, they left a dual
        infeasibility of 5.5 there (measured, the same transfer).
        """
        if sol.w is None or sol.lam_g is None or sol.lam_x is None:
            raise ValueError("warm_start_from: the coarse solution keeps no primal-dual point")
        if not np.allclose(coarse.t_grid, self.t_grid) or coarse.task != self.task:
            raise ParameterError("warm_start_from: the coarse mesh is for another task or control grid")
        if coarse.constraints != self.constraints:
            raise ParameterError(
                f"warm_start_from: the coarse mesh imposes the constraints as {coarse.constraints!r}, "
                f"this one as {self.constraints!r}"
            )
        self.pscale = float(sol.pressure_scale)
        self._nlp_cache.clear()
        dc, Nc, nx, n, nz = coarse.degree, coarse.N, coarse.nx, coarse.n, coarse.nz
        n_u = n * coarse.n_controls
        Xc = np.asarray(sol.w[n_u : n_u + nx * dc * Nc]).reshape(dc * Nc, nx).T
        Zc = np.asarray(sol.w[n_u + nx * dc * Nc :]).reshape(dc * Nc, nz).T
        x0s = self.initial_state() / self.xscale
        starts = np.hstack([x0s[:, None], Xc[:, dc - 1 :: dc][:, : Nc - 1]])
        t_new = self.collocation_times()
        k_old = np.clip(np.searchsorted(coarse.mesh_times, t_new - 1e-12, "right") - 1, 0, Nc - 1)
        s_loc = (t_new - coarse.mesh_times[k_old]) / coarse.steps[k_old]

        def basis(nodes: np.ndarray, s: np.ndarray) -> np.ndarray:
            out = np.ones((len(s), len(nodes)))
            for r in range(len(nodes)):
                for q in range(len(nodes)):
                    if q != r:
                        out[:, r] *= (s - nodes[q]) / (nodes[r] - nodes[q])
            return out

        Bx = basis(coarse.tau, s_loc)  # (points, d + 1)
        Bz = basis(coarse.tau[1:], s_loc)
        X = np.empty((nx, len(t_new)))
        Z = np.empty((nz, len(t_new)))
        for i, k in enumerate(k_old):
            nodes_x = np.hstack([starts[:, [k]], Xc[:, k * dc : (k + 1) * dc]])
            X[:, i] = nodes_x @ Bx[i]
            Z[:, i] = Zc[:, k * dc : (k + 1) * dc] @ Bz[i]
        w = np.concatenate([np.asarray(sol.w[:n_u]), X.ravel(order="F"), Z.ravel(order="F")])
        # multipliers: the coarse point of the same Radau index in the coarse interval that holds
        # the fine one (nearest index when the degrees differ), scaled by the step ratio
        d = self.degree
        j_new = np.tile(np.arange(d), self.N)
        j_old = np.rint(j_new * (dc - 1) / max(d - 1, 1)).astype(int) if dc != d else j_new
        mid = self.mesh_times[:-1] + 0.5 * self.steps
        k_fine = np.clip(np.searchsorted(coarse.mesh_times, mid, "right") - 1, 0, Nc - 1)
        k_pt = np.repeat(k_fine, d)
        ratio = np.repeat(self.steps / coarse.steps[k_fine], d)[:, None]
        n_dyn_c, n_alg_c = nx * dc * Nc, nz * dc * Nc  # nz constraint rows per point, like its variables
        lam_dyn_c = np.asarray(sol.lam_g[:n_dyn_c]).reshape(Nc, dc, nx)
        lam_alg_c = np.asarray(sol.lam_g[n_dyn_c : n_dyn_c + n_alg_c]).reshape(Nc, dc, nz)
        lam_task_c = np.asarray(sol.lam_g[n_dyn_c + n_alg_c :])
        if self.constraints == "mixed":  # velocity-form rows stay velocity-form rows, position rows position rows
            j_alg = np.where(j_new == d - 1, dc - 1, np.minimum(j_old, dc - 2) if dc > 1 else 0)
        else:
            j_alg = j_old
        lam_dyn = ratio * lam_dyn_c[k_pt, j_old]
        lam_alg = ratio * lam_alg_c[k_pt, j_alg]
        t_task_c, t_task = coarse.task_row_times(), self.task_row_times()
        lam_task = np.zeros(len(t_task))
        for i, t in enumerate(t_task):
            hit = np.flatnonzero(np.abs(t_task_c - t) < 1e-9 * max(1.0, t))
            if hit.size:
                lam_task[i] = lam_task_c[hit[0] if self.task.kind != "rest" else i]
        lam_g = np.concatenate([lam_dyn.ravel(), lam_alg.ravel(), lam_task])
        lam_x = np.concatenate([np.asarray(sol.lam_x[:n_u]), np.zeros(len(w) - n_u)])
        if project:
            try:
                w_sim = self.initial_guess(self.field_of(w))  # sets this mesh's pressure scale
            except RuntimeError as exc:  # the plain simulation failed: keep the interpolated point
                self.projection_status = f"simulation failed: {str(exc).splitlines()[-1][:120]}"
                return WarmStart(w, lam_g, lam_x, float(sol.objective_scale))
            w, self.projection_status = self.march(w_sim)
            if self.projection_status != "Solve_Succeeded":  # the whole system at once, as a last resort
                march_status = self.projection_status
                w, self.projection_status = self.project(w_sim)
                self.projection_status += f" (after the march: {march_status})"
            if not self.projection_status.startswith(("Solve_Succeeded", "Feasible_Point_Found")):
                w = w_sim  # IPOPT's last iterate of a failed projection is no better a start
            else:
                lam_g[: len(lam_dyn.ravel()) + len(lam_alg.ravel())] = self.adjoint_multipliers(
                    w, lam_task, float(sol.objective_scale)
                )
        return WarmStart(w, lam_g, lam_x, float(sol.objective_scale))

    # ------------------------------------------------------------------ solve
