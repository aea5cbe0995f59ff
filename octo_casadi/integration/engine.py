"""One integrator of the arm over a grid: run, run in pieces, recover, fail with advice, assemble the Trajectory.

:class:`GridIntegrator` is built from the equations the integrator solves (in its state order),
the consistent pressures and the segment activations of a state, the integration grid (output
times and the command's switch times), the solver options with the arm's perturbation (from
which :func:`octo_casadi.integration.options.integrator_options` makes the SUNDIALS options,
step rule included) and the state order. :class:`octo_casadi.Simulator` builds it from the live
model, :class:`octo_casadi.export.ExportedSimulator` from an export's functions; both run it.

A run in one piece calls one CasADi integrator with an output at every grid time. A run in
pieces (``SolverOptions.restart_every``) calls one integrator per piece, each restarted where
the last one ended. A call that fails is integrated again interval by interval up to the
interval that fails; the trajectory then keeps what was computed and its message says when,
why and what to try. One run at a time: :meth:`GridIntegrator.run` holds a lock, so threads
sharing one integrator take turns (CasADi's integrators keep their work memory in the object).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
from tqdm import tqdm

from ..files import software_versions
from ..parameters import PerturbationParameters, SolverOptions
from ..trajectory import IMPOSSIBLE_STATE, Trajectory
from .diagnostics import StateProblem
from .interrupt import check_interrupt, watch_interrupts
from .options import add_stats, advice, integrator_options, pieces, run_stats, sundials_flag
from .ordering import OrderedIntegrator, ordered_integrator

__all__ = ["GridIntegrator", "SimulationError", "SimulationInterrupted"]


class SimulationError(RuntimeError):
    """The integrator failed; ``trajectory`` holds what was computed before the failure."""

    def __init__(self, message: str, trajectory: Trajectory) -> None:
        super().__init__(message)
        self.trajectory = trajectory


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run in pieces (``SolverOptions.restart_every > 0``); ``trajectory`` holds the
    finished pieces (status 'interrupted'). A ``KeyboardInterrupt``, so it stops whatever called the run."""

    def __init__(self, message: str, trajectory: Trajectory) -> None:
        super().__init__(message)
        self.trajectory = trajectory


def _first(out: Any) -> Any:
    return out[0] if isinstance(out, (list, tuple)) else out


class GridIntegrator:
    """The arm's integrator on one grid, with everything a run needs around it.

    Parameters
    ----------
    dynamics : the equations in CasADi's integrator form, in the solver's state order (an SX dict
        for the virtual machine, or a Function (t, x, z, p, u) -> (ode, alg, quad, zero)).
    pressure : (t, x, p, u) -> consistent pressures [N/m] (x in the model's order).
    activation : (t, p, u) -> segment activations [-] (first output).
    grid : integration times [s] from 0; ``output_index`` the output times' places in it.
    options : solver, tolerances, ``restart_every``; ``perturbation`` the arm's (the step rule).
    order : the state order (x_solver = x[order]).
    base_points : the clamped base pair (2, 2) [m], to assemble the points.
    check : (t, points) -> the first impossible state of a run, or None (optional).
    """

    def __init__(
        self,
        dynamics: dict | ca.Function,
        pressure: ca.Function,
        activation: ca.Function,
        grid: np.ndarray,
        output_index: np.ndarray,
        options: SolverOptions,
        perturbation: PerturbationParameters,
        order: np.ndarray,
        *,
        base_points: np.ndarray,
        check: Callable[[np.ndarray, np.ndarray], StateProblem | None] | None = None,
    ) -> None:
        self.dynamics = dynamics
        self.pressure = pressure
        self.activation = activation
        self.grid = np.asarray(grid, dtype=float)
        self.output_index = np.asarray(output_index, dtype=int)
        self.solver = options.solver
        self.order = order
        self.base_points = np.asarray(base_points, dtype=float)
        self.check = check
        n_z = dynamics["z"].numel() if isinstance(dynamics, dict) and "z" in dynamics else 0
        if isinstance(dynamics, ca.Function):
            n_z = dynamics.numel_in("z")
        self.kind = "dae" if n_z else "ode"
        self.n_q = order.size // 2
        self.integrator_options = integrator_options(options, self.n_q, n_z, perturbation)
        """The SUNDIALS options of every integrator built here (octo_casadi.integration.options)."""
        self._integrator: OrderedIntegrator | None = None
        self.pieces = pieces(self.grid, options.restart_every)
        """Index ranges of the grid integrated one after the other (SolverOptions.restart_every)."""
        self.extra_stats: dict[str, Any] = {}
        """Added to every run's statistics (e.g. build time, backend)."""
        self._shifted: dict[tuple[float, ...], OrderedIntegrator] = {}
        self._lock = threading.Lock()
        if len(self.pieces) > 1:
            for i0, i1 in self.pieces:
                self.shifted_integrator(self.grid[i0 + 1 : i1 + 1] - self.grid[i0])

    @property
    def integrator(self) -> OrderedIntegrator:
        """The integrator over the whole grid, called like a CasADi integrator in the model's state
        order; ``.function()`` is it as a CasADi function. Built on first use: a run in pieces
        never needs it (building one takes 0.02 s compiled, 0.3 s on the virtual machine)."""
        if self._integrator is None:
            self._integrator = ordered_integrator(
                "arm", self.solver, self.dynamics, 0.0, self.grid[1:], self.integrator_options, self.order
            )
        return self._integrator

    # ------------------------------------------------------------------ building blocks
    def pressure_at(self, t: float, x: np.ndarray, theta: np.ndarray, controls: np.ndarray, k: int) -> np.ndarray:
        """The consistent pressures [N/m] of state ``x`` at time ``t`` under the control of interval ``k``."""
        u = controls[:, k : k + 1] if controls.size else np.zeros((0, 1))
        return np.asarray(self.pressure(t, x, theta, u)).ravel()

    def shifted_integrator(self, offsets: np.ndarray) -> OrderedIntegrator:
        """An integrator with outputs at ``offsets`` [s] after its start, of the dynamics shifted in
        time: p = (theta, t_start). Built once per distinct offsets (to 12 digits)."""
        key = tuple(float(f"{h:.12g}") for h in offsets)
        if key not in self._shifted:
            shifted: dict | ca.Function
            if isinstance(self.dynamics, dict):  # SX, for the virtual machine: shift t by substitution
                d, t_start = self.dynamics, ca.SX.sym("t_start")
                shifted = {**d, "p": ca.vertcat(d["p"], t_start)}
                for k in ("ode", "alg"):
                    if k in d:
                        shifted[k] = ca.substitute(d[k], d["t"], d["t"] + t_start)
            else:  # a Function (compiled, or loaded): call it at the shifted time
                dyn = self.dynamics
                t = ca.MX.sym("t")
                x = ca.MX.sym("x", dyn.size_in("x"))
                z = ca.MX.sym("z", dyn.size_in("z"))
                p = ca.MX.sym("p", dyn.size_in("p")[0] + 1)
                u = ca.MX.sym("u", dyn.size_in("u"))
                out = dyn(t + p[-1], x, z, p[:-1], u)
                shifted = ca.Function("arm_shifted", [t, x, z, p, u], list(out), ca.dyn_in(), ca.dyn_out())
            self._shifted[key] = ordered_integrator(
                "arm_piece", self.solver, shifted, 0.0, list(key), self.integrator_options, self.order
            )
        return self._shifted[key]

    def shifted_args(self, x: np.ndarray, theta: np.ndarray, controls: np.ndarray, i0: int, i1: int) -> dict:
        """Inputs of a :meth:`shifted_integrator` from state ``x`` at grid index ``i0`` to ``i1``."""
        t0 = float(self.grid[i0])
        args: dict[str, Any] = {"x0": x, "p": np.append(theta, t0), "u": controls[:, i0:i1]}
        if self.kind == "dae":
            args["z0"] = self.pressure_at(t0, x, theta, controls, i0)
        return args

    # ---------------------------------------------------------------------- run
    def run(
        self,
        x0: np.ndarray,
        theta: np.ndarray,
        controls: np.ndarray,
        metadata: dict[str, Any],
        *,
        custom_start: bool = False,
        raise_on_failure: bool = False,
        progress: bool = False,
    ) -> Trajectory:
        """Integrate from the consistent state ``x0`` with command parameters ``theta`` and controls
        (one column per grid interval); ``metadata`` (params, activation, solver, ...) goes into the
        trajectory's. Returns the trajectory; a failure keeps what was computed (``raise_on_failure``:
        raise :class:`SimulationError`), Ctrl-C during a run in pieces raises
        :class:`SimulationInterrupted` with the finished pieces. Threads take turns (a lock)."""
        run = _Run(self, np.asarray(x0, dtype=float), np.asarray(theta, dtype=float), controls, metadata, custom_start)
        with self._lock:
            if len(self.pieces) > 1:
                return run.in_pieces(raise_on_failure, progress)
            return run.in_one_piece(raise_on_failure, progress)

    def trajectory(self, X, theta, controls, stats, status, message, metadata, custom_start=False) -> Trajectory:
        """Assemble a Trajectory from states X on the first X.shape[1] points of the integration grid."""
        keep = self.output_index[self.output_index < X.shape[1]]
        X, t = X[:, keep], self.grid[keep]
        # the control of the interval that starts at each output time (the last one holds at the end)
        ctrl = controls[:, np.minimum(keep, max(controls.shape[1] - 1, 0))] if controls.size else np.zeros((0, len(t)))
        th = np.tile(np.asarray(theta, dtype=float)[:, None], (1, len(t)))
        # Pressures from the state (the eliminated formula) for both solvers: IDAS's algebraic
        # state at an output time where the controls switch is the one from before the switch.
        P = np.asarray(self.pressure.map(len(t))(t, X, th, ctrl))
        A = np.asarray(_first(self.activation.map(len(t))(t, th, ctrl)))
        q, v = X[: self.n_q].T, X[self.n_q :].T
        base = np.broadcast_to(self.base_points, (len(t), 2, 2))
        pts = np.concatenate([base, np.stack([q[:, 0::2], q[:, 1::2]], axis=-1)], axis=1)
        vel = np.concatenate([np.zeros((len(t), 2, 2)), np.stack([v[:, 0::2], v[:, 1::2]], axis=-1)], axis=1)
        problem = self.check(t, pts) if self.check is not None else None
        warnings = []
        if problem is not None and problem.kind == "geometry":
            # reported, not fatal: the paper's model does not forbid it (e.g. a coarse arm's long tip
            # compartment can cross itself while it whips), but no real arm can do it
            warnings.append(IMPOSSIBLE_STATE + problem.message)
        elif problem is not None:  # non-finite numbers: keep the sound part, say where and when
            k = problem.index
            t, pts, vel, P, A = t[:k], pts[:k], vel[:k], P[:, :k], A[:, :k]
            status = "failed"
            message = (
                f"{IMPOSSIBLE_STATE}{problem.message}. Try: a smaller ac_a, a gentler initial posture, or a "
                f"tighter rtol. The trajectory up to the last sound output time is kept."
                + (f" ({message})" if message else "")
            )
            stats = {**stats, "impossible_state_time": float(self.grid[keep][k]) if k < len(keep) else None}
        meta = {
            "status": status,
            "message": message,
            "stats": stats,
            **metadata,
            "initial_state": X[:, 0].tolist() if custom_start else None,
            "versions": software_versions(),
            "warnings": warnings,
        }
        return Trajectory.from_points(t, pts, vel, P.T, A.T, meta)


class _Run:
    """One run of a :class:`GridIntegrator` (its inputs and the stages it goes through)."""

    def __init__(self, engine: GridIntegrator, x0, theta, controls, metadata, custom_start) -> None:
        self.engine, self.x0, self.theta, self.controls = engine, x0, theta, controls
        self.metadata, self.custom_start = metadata, custom_start

    def stats(self, wall: float, raw: dict[str, Any]) -> dict[str, Any]:
        return {**run_stats(raw), "wall_time": wall, **self.engine.extra_stats}

    def trajectory(self, cols, stats, status, message) -> Trajectory:
        X = cols if isinstance(cols, np.ndarray) else np.stack(cols, axis=1)
        e = self.engine
        return e.trajectory(X, self.theta, self.controls, stats, status, message, self.metadata, self.custom_start)

    def in_one_piece(self, raise_on_failure: bool, progress: bool) -> Trajectory:
        e, x0 = self.engine, self.x0
        args: dict[str, Any] = {"x0": x0, "p": self.theta, "u": self.controls}
        if e.kind == "dae":
            args["z0"] = e.pressure_at(0.0, x0, self.theta, self.controls, 0)
        integrator = e.integrator  # built before the clock starts (on first use)
        start = time.perf_counter()
        with watch_interrupts(), tqdm(total=1, desc="simulate", unit="piece", disable=not progress) as bar:
            try:
                out = integrator(**args)
            except RuntimeError as exc:
                check_interrupt()  # Ctrl-C, which CasADi reports as a failed residual, is not a failure
                return self.recover(str(exc), raise_on_failure)
            bar.update()
        wall = time.perf_counter() - start
        X = np.hstack([x0[:, None], np.asarray(out["xf"])])
        return self.trajectory(X, self.stats(wall, integrator.stats()), "success", "")

    def in_pieces(self, raise_on_failure: bool, progress: bool) -> Trajectory:
        """Piece by piece, each piece a fresh integrator start from where the last one ended.
        A piece that fails is integrated again interval by interval (as a run in one piece is)."""
        e, grid = self.engine, self.engine.grid
        start = time.perf_counter()
        cols = [self.x0]  # the state at each grid time reached
        raw: dict[str, Any] = {}
        finished, recovered = 0, []
        bar = tqdm(
            total=float(grid[-1]),
            desc="simulate",
            unit="s",
            disable=not progress,
            bar_format="{l_bar}{bar}| {n:.5g}/{total:.5g} s simulated [{elapsed}<{remaining}]",
        )

        def stats() -> dict[str, Any]:
            return {
                **self.stats(time.perf_counter() - start, raw),
                "pieces": len(e.pieces),
                "pieces_finished": finished,
            }

        try:
            with watch_interrupts(), bar:
                for i0, i1 in e.pieces:
                    t0 = float(grid[i0])
                    integ = e.shifted_integrator(grid[i0 + 1 : i1 + 1] - t0)
                    try:
                        out = integ(**e.shifted_args(cols[-1], self.theta, self.controls, i0, i1))
                    except RuntimeError as exc:
                        check_interrupt()  # Ctrl-C, which CasADi reports as a failed residual, is not a failure
                        failure = self.intervals(cols, i1, raw)
                        if failure is not None:
                            return self.failed(cols, failure, stats(), raise_on_failure)
                        recovered.append(f"{t0:.6g} s ({sundials_flag(str(exc))})")
                    else:
                        # a Ctrl-C right at a piece's start can be swallowed inside CasADi, which then
                        # finishes the piece (seen about 1 time in 5): keep only pieces it did not touch
                        check_interrupt()
                        cols.extend(np.asarray(out["xf"]).T)
                        add_stats(raw, integ.stats())
                    finished += 1
                    bar.update(float(grid[i1]) - t0)
        except KeyboardInterrupt:
            at = float(grid[len(cols) - 1])
            t_out = float(grid[e.output_index[e.output_index < len(cols)][-1]])
            message = f"interrupted (Ctrl-C) at t = {at:.6g} s of {grid[-1]:g} s; " + (
                f"the trajectory up to t = {t_out:.6g} s is kept" if t_out > 0 else "nothing after t = 0 is kept"
            )
            traj = self.trajectory(cols, {**stats(), "interrupted_at": at}, "interrupted", message)
            raise SimulationInterrupted(message, traj) from None
        note = ""
        if recovered:
            note = "integrated interval by interval after a first attempt failed: the pieces from " + ", ".join(
                recovered
            )
        return self.trajectory(cols, stats(), "success", note)

    def intervals(self, cols: list[np.ndarray], end: int, raw: dict[str, Any]) -> tuple[float, str, float] | None:
        """Integrate interval by interval from the last state of ``cols`` (one per grid time from the
        start) up to grid index ``end``, appending each new state to ``cols`` and adding the counters
        to ``raw``; the failure (its interval's start [s], CasADi's message, the last step size [s]),
        or None if every interval succeeded."""
        e = self.engine
        step = float("nan")
        for k in range(len(cols) - 1, end):
            check_interrupt()
            t0, t1 = e.grid[k], e.grid[k + 1]
            integ = e.shifted_integrator(np.array([t1 - t0]))
            try:
                res = integ(**e.shifted_args(cols[-1], self.theta, self.controls, k, k + 1))
            except RuntimeError as exc:
                with contextlib.suppress(Exception):  # the failed call's own last step, when CasADi kept it
                    step = float(integ.stats().get("hlast", step))
                return float(t0), str(exc), step
            add_stats(raw, integ.stats())
            step = float(raw.get("hlast", float("nan")))
            cols.append(np.asarray(res["xf"]).ravel())
        return None

    def recover(self, first_failure: str, raise_on_failure: bool) -> Trajectory:
        """After a run in one piece failed: integrate interval by interval up to the failure, keep what
        succeeded, explain it."""
        start = time.perf_counter()
        cols, raw = [self.x0], {}
        failure = self.intervals(cols, len(self.engine.grid) - 1, raw)
        stats = self.stats(time.perf_counter() - start, raw)
        if failure is None:
            flag = sundials_flag(first_failure)
            note = f"integrated interval by interval after the one-shot integration failed ({flag})"
            return self.trajectory(cols, {**stats, "first_attempt_flag": flag}, "success", note)
        return self.failed(cols, failure, stats, raise_on_failure)

    def failed(self, cols, failure, stats, raise_on_failure: bool) -> Trajectory:
        """The trajectory up to a failure (see :meth:`intervals`), with when, why and what to try."""
        fail_time, text, step = failure
        flag = sundials_flag(text)
        message = (
            f"{self.engine.solver.upper()} failed in the interval from t = {fail_time:.6g} s "
            f"({flag}){f'; last step size {step:.3g} s' if np.isfinite(step) else ''}. Try: {advice(flag)}. "
            f"The trajectory up to t = {self.engine.grid[len(cols) - 1]:.6g} s is kept."
        )
        traj = self.trajectory(cols, {**stats, "sundials_flag": flag, "failure_time": fail_time}, "failed", message)
        if raise_on_failure:
            raise SimulationError(message, traj)
        return traj
