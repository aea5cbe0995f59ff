"""Forward simulation: formulation + solver options -> casadi.integrator -> Trajectory.

:class:`Simulator` builds the model's formulation and the CasADi integrator once (IDAS
for the DAE with the pressures as algebraic states, CVODES for the ODE with the
pressures eliminated) and runs it for any value of the command's parameters; the
function :func:`simulate` is the one-call convenience.

A solver failure does not raise by default: the returned trajectory holds everything
computed up to the failure, its status is 'failed' and its message says when, why and
what to try (``raise_on_failure=True`` raises :class:`SimulationError`, which carries the
partial trajectory).
"""

from __future__ import annotations

import contextlib
import itertools
import re
import time
from dataclasses import asdict
from typing import Any

import casadi as ca
import numpy as np
from tqdm import tqdm

from .codegen import CompiledFunction, compile_function, dynamics_function
from .diagnostics import first_problem
from .formulation import Formulation, build_formulation, consistent_state
from .interrupt import check_interrupt, watch_interrupts
from .model.activation import Activation, TravellingWave, activation_from_metadata
from .model.arm import ArmModel, build_arm_model
from .ordering import OrderedIntegrator, ordered_integrator, reorder, state_order
from .parameters import (
    ArmParameters,
    SolverOptions,
    check_optional_types,
    parameters_from_dict,
    with_added_later,
)
from .trajectory import Trajectory, software_versions

__all__ = ["SimulationError", "SimulationInterrupted", "Simulator", "rerun", "simulate"]

_STAT_KEYS = {
    "nsteps": "steps",
    "nfevals": "rhs_evaluations",
    "n_call_jacF": "jacobian_evaluations",
    "nlinsetups": "linear_solver_setups",
    "netfails": "error_test_failures",
    "nncfails": "convergence_failures",
    "nniters": "newton_iterations",
    "hlast": "last_step_size",
    "qlast": "last_order",
    "t_proc_daeF": "residual_cpu_time",
    "t_proc_jacF": "jacobian_cpu_time",
}

_ADVICE = {
    "TOO_MUCH_WORK": "raise SolverOptions.max_num_steps, loosen rtol/atol, or try the other solver",
    "TOO_MUCH_ACC": "loosen rtol/atol: the requested accuracy is below machine precision here",
    "ERR_FAIL": "loosen rtol/atol, lower ac_a, or try the other solver (repeated error-test failures)",
    "CONV_FAIL": "lower ac_a, loosen rtol/atol, or try the other solver (the Newton iteration did not converge)",
    "LSETUP_FAIL": "check the state for an inverted compartment or a muscle of zero length",
    "LSOLVE_FAIL": "check the state for an inverted compartment or a muscle of zero length",
    "RHSFUNC_FAIL": "the model returned NaN or Inf: check for an inverted compartment or zero-length muscle",
    "RES_FAIL": "the model returned NaN or Inf: check for an inverted compartment or zero-length muscle",
}


def _flag(message: str) -> str:
    """The SUNDIALS return flag named in a CasADi integrator error, e.g. 'IDA_TOO_MUCH_WORK'."""
    match = re.search(r'returned "?([A-Z_]+)"?', message)
    return match.group(1) if match else "unknown"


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


_SUMMED_STATS = (
    "nsteps",
    "nfevals",
    "n_call_jacF",
    "nlinsetups",
    "netfails",
    "nncfails",
    "nniters",
    "t_proc_daeF",
    "t_proc_jacF",
)
"""Integrator counters that add up over the pieces of a run (the others are those of the last piece)."""


def _pieces(grid: np.ndarray, every: float) -> list[tuple[int, int]]:
    """Index ranges (start, end) of the integration grid, each about ``every`` [s] long (one piece if 0).

    A piece ends at the first grid time at or after each multiple of ``every``, so the pieces depend
    on the options alone and a rerun splits the run the same way.
    """
    last = len(grid) - 1
    if every <= 0.0:
        return [(0, last)]
    multiple = np.floor(grid / every * (1.0 + 1e-12))  # the multiples of ``every`` a grid time has reached
    ends = np.flatnonzero(np.diff(multiple) > 0) + 1
    bounds = [0, *(int(i) for i in ends if i < last), last]
    return list(itertools.pairwise(bounds))


def _add_stats(total: dict[str, Any], piece: dict[str, Any]) -> None:
    """Add one integrator call's statistics to a run's: counters add up, the rest is the latest."""
    summed = {k: total.get(k, 0) + piece.get(k, 0) for k in _SUMMED_STATS}
    total.update(piece)
    total.update(summed)


def _output_times(options: SolverOptions) -> np.ndarray:
    n = max(1, int(np.ceil(options.duration / options.output_step - 1e-9)))
    return np.linspace(0.0, options.duration, n + 1)


QR_FROM_SEGMENTS = 60
"""'auto' linear solver in the model's state order: CasADi's sparse QR from this many segments on,
its sparse LU below (SolverOptions.linear_solver; measured in docs/performance.md)."""


def resolved_linear_solver(options: SolverOptions, n_segments: int) -> str:
    """The linear solver the integrator uses: ``options.linear_solver`` with 'auto' resolved.

    In nested-dissection order the sparse LU stays the cheaper at every resolution (at 80
    segments 0.82 of the QR's instructions per step); in the model's order its factors fill
    in, and the QR, which orders its columns itself, is the cheaper from 60 segments on.
    """
    if options.linear_solver != "auto":
        return options.linear_solver
    if options.state_order == "model" and n_segments >= QR_FROM_SEGMENTS:
        return "qr"
    return "csparse"


def _integrator_options(options: SolverOptions, n_q: int, n_z: int) -> dict[str, Any]:
    """CasADi/SUNDIALS options for the integrator."""
    opts: dict[str, Any] = {
        "abstol": options.atol,
        "reltol": options.rtol,
        "max_num_steps": options.max_num_steps,
        "max_order": float(options.max_order),
        "linear_solver": resolved_linear_solver(options, n_q // 4),
        "disable_internal_warnings": True,
    }
    if options.solver == "idas":
        # Per-component absolute tolerances: positions atol, velocities atol / time scale,
        # pressures (outside the error test anyway). CasADi's CVODES interface takes only a
        # scalar, so CVODES holds the velocities to atol itself.
        abstolv = [options.atol] * n_q + [options.atol / options.velocity_time_scale] * n_q + [1.0] * n_z
        opts.update({"calc_ic": True, "suppress_algebraic": True, "abstolv": abstolv})
    return opts


class Simulator:
    """A model, a kind of command and solver options, with the integrator built once.

    Parameters
    ----------
    params : the arm (ignored if ``model`` is given); default: the paper's arm.
    activation : the command; its numeric parameters are the default of :meth:`run`.
    options : solver and output grid.
    model : a prebuilt :class:`ArmModel` to reuse.
    """

    def __init__(
        self,
        params: ArmParameters | None = None,
        activation: Activation | None = None,
        options: SolverOptions | None = None,
        *,
        model: ArmModel | None = None,
    ) -> None:
        check_optional_types(
            "Simulator",
            ("params", params, ArmParameters),
            ("options", options, SolverOptions),
            ("activation", activation, Activation),
            ("model", model, ArmModel),
        )
        self.model = model or build_arm_model(params)
        self.activation = activation or TravellingWave()
        self.options = options or SolverOptions()
        self.formulation: Formulation = build_formulation(self.model, self.activation, self.options.solver)
        self.output_times = _output_times(self.options)
        switches = self.activation.switch_times()
        switches = switches[(switches > 0.0) & (switches < self.options.duration)]
        self.grid = np.unique(np.concatenate([self.output_times, switches]))
        self.output_index = np.searchsorted(self.grid, self.output_times)
        # four samples per integration interval: an expression's values are not checked when it is made
        fine = (self.grid[:-1, None] + np.diff(self.grid)[:, None] * np.arange(4) / 4).ravel()
        self.activation.check_range(np.append(fine, self.grid[-1]))
        start = time.perf_counter()
        self.compiled: CompiledFunction | None = None
        self.state_order = state_order(self.options.state_order, self.model.n_segments)
        """x_solver = x[state_order]: the order in which the integrator sees the state (octo_casadi.ordering)."""
        solver_dae = reorder(self.formulation.dae, self.state_order)
        self.dynamics: dict | ca.Function = solver_dae
        """The equations the integrator solves, in its state order (compiled, with the compiled backend)."""
        if self.options.backend == "compiled":
            name = f"octo_arm_{self.formulation.kind}_{self.model.n_segments}"
            if self.options.state_order != "model":
                name += "_" + self.options.state_order
            self.compiled = compile_function(dynamics_function(solver_dae, name))
            self.dynamics = self.compiled.function
        self.integrator = ordered_integrator(
            "arm", self.options.solver, self.dynamics, 0.0, self.grid[1:], self._options(), self.state_order
        )
        """Called like a CasADi integrator, in the model's state order; ``.function()`` is it as a CasADi function."""
        self.pieces = _pieces(self.grid, self.options.restart_every)
        """Index ranges of the integration grid integrated one after the other (SolverOptions.restart_every)."""
        self._shifted_integrators: dict[tuple[float, ...], OrderedIntegrator] = {}
        if len(self.pieces) > 1:
            for i0, i1 in self.pieces:
                self._shifted_integrator(self.grid[i0 + 1 : i1 + 1] - self.grid[i0])
        self.build_time = time.perf_counter() - start
        """Seconds spent building the formulation, compiling (or finding) the library and the integrators."""

    # ------------------------------------------------------------------ helpers
    def _options(self) -> dict[str, Any]:
        z = self.model.n_segments if self.formulation.kind == "dae" else 0
        opts = _integrator_options(self.options, self.model.n_q, z)
        pert = self.model.params.perturbation
        if pert.kind != "none":
            # an arm at rest takes long steps and could step over a short pulse unseen
            opts["max_step_size"] = 0.5 * (pert.ramp if pert.ramp > 0 else pert.duration)
        return opts

    def initial_state(self, q: np.ndarray | None = None, v: np.ndarray | None = None) -> np.ndarray:
        """A consistent initial state x0 = (q, v): the model's posture at rest by default.

        User-given positions and velocities are projected onto the constraints and their
        derivative (the target areas stay those of the model's initial posture).
        """
        m = self.model
        if q is None and v is None:
            return np.concatenate([m.q0, np.zeros(m.n_q)])
        q = m.q0 if q is None else np.asarray(q, dtype=float)
        v = np.zeros(m.n_q) if v is None else np.asarray(v, dtype=float)
        q, v = consistent_state(m, q, v)  # checks shapes and values
        return np.concatenate([q, v])

    def _controls(self, activation: Activation) -> np.ndarray:
        return activation.control_values(self.grid[:-1], self.model.n_segments)

    # ---------------------------------------------------------------------- run
    def run(
        self,
        activation: Activation | None = None,
        x0: np.ndarray | None = None,
        *,
        raise_on_failure: bool = False,
        progress: bool = False,
    ) -> Trajectory:
        """Integrate over the output grid.

        Parameters
        ----------
        activation : a command of the same kind and size as the simulator's (its numeric
            parameters and controls are used); default: the simulator's own.
        x0 : consistent initial state (see :meth:`initial_state`); default: posture at rest.
        raise_on_failure : raise :class:`SimulationError` instead of returning a partial run.
        progress : show a progress bar over simulated time; it moves once per piece
            (``SolverOptions.restart_every``).

        A Ctrl-C during a run in pieces raises :class:`SimulationInterrupted`, which holds the
        finished pieces; a run in one piece keeps nothing.
        """
        activation = activation or self.activation
        check_optional_types("Simulator.run", ("activation", activation, Activation))
        if activation.structure() != self.activation.structure():
            raise ValueError(
                "Simulator.run: this activation differs from the one the simulator was built for in more "
                "than its parameters (ac_a, ac_t) or control values; build a new Simulator for it"
            )
        custom_start = x0 is not None
        x0 = self.initial_state() if x0 is None else np.asarray(x0, dtype=float)
        if x0.shape != (2 * self.model.n_q,):
            raise ValueError(f"Simulator.run: x0 has shape {x0.shape}: use ({2 * self.model.n_q},) = (q, v)")
        if not np.all(np.isfinite(x0)):
            raise ValueError("Simulator.run: x0 contains NaN or Inf: use a finite state (q, v)")
        theta = activation.parameter_values()
        controls = self._controls(activation)
        if len(self.pieces) > 1:
            return self._run_in_pieces(activation, x0, theta, controls, raise_on_failure, progress, custom_start)
        args: dict[str, Any] = {"x0": x0, "p": theta, "u": controls}
        if self.formulation.kind == "dae":
            args["z0"] = self._pressure(0.0, x0, theta, controls, 0)
        start = time.perf_counter()
        with watch_interrupts(), tqdm(total=1, desc="simulate", unit="piece", disable=not progress) as bar:
            try:
                out = self.integrator(**args)
            except RuntimeError as exc:
                check_interrupt()  # Ctrl-C, which CasADi reports as a failed residual, is not a failure
                return self._recover(activation, x0, str(exc), raise_on_failure, custom_start)
            bar.update()
        wall = time.perf_counter() - start
        X = np.hstack([x0[:, None], np.asarray(out["xf"])])
        return self._trajectory(activation, X, self._stats(wall, self.integrator.stats()), "success", "", custom_start)

    def _run_in_pieces(self, activation, x0, theta, controls, raise_on_failure, progress, custom_start) -> Trajectory:
        """:meth:`run` piece by piece, each piece a fresh integrator start from where the last one ended.
        A piece that fails is integrated again interval by interval (as a run in one piece is)."""
        start = time.perf_counter()
        cols = [x0]  # the state at each grid time reached
        raw: dict[str, Any] = {}
        finished, recovered = 0, []
        bar = tqdm(
            total=float(self.grid[-1]),
            desc="simulate",
            unit="s",
            disable=not progress,
            bar_format="{l_bar}{bar}| {n:.5g}/{total:.5g} s simulated [{elapsed}<{remaining}]",
        )

        def stats() -> dict[str, Any]:
            return {
                **self._stats(time.perf_counter() - start, raw),
                "pieces": len(self.pieces),
                "pieces_finished": finished,
            }

        try:
            with watch_interrupts(), bar:
                for i0, i1 in self.pieces:
                    t0 = float(self.grid[i0])
                    integ = self._shifted_integrator(self.grid[i0 + 1 : i1 + 1] - t0)
                    try:
                        out = integ(**self._shifted_args(cols[-1], theta, controls, i0, i1))
                    except RuntimeError as exc:
                        check_interrupt()  # Ctrl-C, which CasADi reports as a failed residual, is not a failure
                        failure = self._intervals(activation, cols, i1, raw)
                        if failure is not None:
                            return self._failed(activation, cols, failure, stats(), raise_on_failure, custom_start)
                        recovered.append(f"{t0:.6g} s ({_flag(str(exc))})")
                    else:
                        # a Ctrl-C right at a piece's start can be swallowed inside CasADi, which then
                        # finishes the piece (seen about 1 time in 5): keep only pieces it did not touch
                        check_interrupt()
                        cols.extend(np.asarray(out["xf"]).T)
                        _add_stats(raw, integ.stats())
                    finished += 1
                    bar.update(float(self.grid[i1]) - t0)
        except KeyboardInterrupt:
            at = float(self.grid[len(cols) - 1])
            t_out = float(self.grid[self.output_index[self.output_index < len(cols)][-1]])
            message = f"interrupted (Ctrl-C) at t = {at:.6g} s of {self.grid[-1]:g} s; " + (
                f"the trajectory up to t = {t_out:.6g} s is kept" if t_out > 0 else "nothing after t = 0 is kept"
            )
            stats_at = {**stats(), "interrupted_at": at}
            traj = self._trajectory(activation, np.stack(cols, axis=1), stats_at, "interrupted", message, custom_start)
            raise SimulationInterrupted(message, traj) from None
        note = ""
        if recovered:
            note = "integrated interval by interval after a first attempt failed: the pieces from " + ", ".join(
                recovered
            )
        return self._trajectory(activation, np.stack(cols, axis=1), stats(), "success", note, custom_start)

    def _shifted_args(self, x: np.ndarray, theta: np.ndarray, controls: np.ndarray, i0: int, i1: int) -> dict:
        """Inputs of a :meth:`_shifted_integrator` from state ``x`` at grid index ``i0`` to ``i1``."""
        t0 = float(self.grid[i0])
        args: dict[str, Any] = {"x0": x, "p": np.append(theta, t0), "u": controls[:, i0:i1]}
        if self.formulation.kind == "dae":
            args["z0"] = self._pressure(t0, x, theta, controls, i0)
        return args

    def _pressure(self, t: float, x: np.ndarray, theta: np.ndarray, controls: np.ndarray, k: int) -> np.ndarray:
        u = controls[:, k : k + 1] if controls.size else np.zeros((0, 1))
        return np.asarray(self.formulation.pressure(t, x, theta, u)).ravel()

    def _stats(self, wall: float, raw: dict[str, Any]) -> dict[str, Any]:
        """The run's statistics from the integrator's (``raw``)."""
        stats = {new: raw.get(old) for old, new in _STAT_KEYS.items() if old in raw}
        stats = {k: (float(v) if isinstance(v, float) else v) for k, v in stats.items()}
        stats["wall_time"] = wall
        stats["build_time"] = self.build_time
        stats["backend"] = self.options.backend
        if self.compiled is not None:
            stats["compile_time"] = self.compiled.compile_time
            stats["compiled_cached"] = self.compiled.cached
            stats["compiled_library"] = str(self.compiled.library)
        return stats

    def _shifted_integrator(self, offsets: np.ndarray) -> OrderedIntegrator:
        """An integrator with outputs at ``offsets`` [s] after its start, of the dynamics shifted in
        time: p = (theta, t_start). Built once per distinct offsets (to 12 digits)."""
        key = tuple(float(f"{h:.12g}") for h in offsets)
        if key not in self._shifted_integrators:
            shifted: dict | ca.Function
            if isinstance(self.dynamics, dict):  # SX, for the virtual machine: shift t by substitution
                d, t_start = self.dynamics, ca.SX.sym("t_start")
                shifted = {**d, "p": ca.vertcat(d["p"], t_start)}
                for k in ("ode", "alg"):
                    if k in d:
                        shifted[k] = ca.substitute(d[k], d["t"], d["t"] + t_start)
            else:  # compiled: call the library at the shifted time
                dyn = self.dynamics
                t = ca.MX.sym("t")
                x = ca.MX.sym("x", dyn.size_in("x"))
                z = ca.MX.sym("z", dyn.size_in("z"))
                p = ca.MX.sym("p", dyn.size_in("p")[0] + 1)
                u = ca.MX.sym("u", dyn.size_in("u"))
                out = dyn(t + p[-1], x, z, p[:-1], u)
                shifted = ca.Function("arm_shifted", [t, x, z, p, u], list(out), ca.dyn_in(), ca.dyn_out())
            self._shifted_integrators[key] = ordered_integrator(
                "arm_piece", self.options.solver, shifted, 0.0, list(key), self._options(), self.state_order
            )
        return self._shifted_integrators[key]

    def _intervals(
        self, activation, cols: list[np.ndarray], end: int, raw: dict[str, Any]
    ) -> tuple[float, str, float] | None:
        """Integrate interval by interval from the last state of ``cols`` (one per grid time from the
        start) up to grid index ``end``, appending each new state to ``cols`` and adding the counters
        to ``raw``; the failure (its interval's start [s], CasADi's message, the last step size [s]),
        or None if every interval succeeded."""
        theta = activation.parameter_values()
        controls = self._controls(activation)
        step = float("nan")
        for k in range(len(cols) - 1, end):
            check_interrupt()
            t0, t1 = self.grid[k], self.grid[k + 1]
            integ = self._shifted_integrator(np.array([t1 - t0]))
            try:
                res = integ(**self._shifted_args(cols[-1], theta, controls, k, k + 1))
            except RuntimeError as exc:
                with contextlib.suppress(Exception):  # the failed call's own last step, when CasADi kept it
                    step = float(integ.stats().get("hlast", step))
                return float(t0), str(exc), step
            _add_stats(raw, integ.stats())
            step = float(raw.get("hlast", float("nan")))
            cols.append(np.asarray(res["xf"]).ravel())
        return None

    def _recover(self, activation, x0, first_failure: str, raise_on_failure: bool, custom_start: bool) -> Trajectory:
        """After a run in one piece failed: integrate interval by interval up to the failure, keep what
        succeeded, explain it."""
        start = time.perf_counter()
        cols, raw = [x0], {}
        failure = self._intervals(activation, cols, len(self.grid) - 1, raw)
        stats = self._stats(time.perf_counter() - start, raw)
        if failure is None:
            flag = _flag(first_failure)
            note = f"integrated interval by interval after the one-shot integration failed ({flag})"
            stats["first_attempt_flag"] = flag
            return self._trajectory(activation, np.stack(cols, axis=1), stats, "success", note, custom_start)
        return self._failed(activation, cols, failure, stats, raise_on_failure, custom_start)

    def _failed(self, activation, cols, failure, stats, raise_on_failure: bool, custom_start: bool) -> Trajectory:
        """The trajectory up to a failure (see :meth:`_intervals`), with when, why and what to try."""
        fail_time, text, step = failure
        flag = _flag(text)
        advice = next(
            (advice for key, advice in _ADVICE.items() if key in flag), "loosen rtol/atol or try the other solver"
        )
        message = (
            f"{self.options.solver.upper()} failed in the interval from t = {fail_time:.6g} s "
            f"({flag}){f'; last step size {step:.3g} s' if np.isfinite(step) else ''}. Try: {advice}. "
            f"The trajectory up to t = {self.grid[len(cols) - 1]:.6g} s is kept."
        )
        stats = {**stats, "sundials_flag": flag, "failure_time": fail_time}
        traj = self._trajectory(activation, np.stack(cols, axis=1), stats, "failed", message, custom_start)
        if raise_on_failure:
            raise SimulationError(message, traj)
        return traj

    def _trajectory(self, activation, X, stats, status, message, custom_start) -> Trajectory:
        """Assemble a Trajectory from states X on the first X.shape[1] points of the integration grid."""
        m, f = self.model, self.formulation
        controls = self._controls(activation)
        keep = self.output_index[self.output_index < X.shape[1]]
        X, t = X[:, keep], self.grid[keep]
        # the control of the interval that starts at each output time (the last one holds at the end)
        ctrl = controls[:, np.minimum(keep, max(controls.shape[1] - 1, 0))] if controls.size else np.zeros((0, len(t)))
        theta = np.tile(activation.parameter_values()[:, None], (1, len(t)))
        # Pressures from the state (the eliminated formula) for both solvers: IDAS's algebraic
        # state at an output time where the controls switch is the one from before the switch.
        P = np.asarray(f.pressure.map(len(t))(t, X, theta, ctrl))
        A = np.asarray(f.segment_activation.map(len(t))(t, theta, ctrl))
        q, v = X[: m.n_q].T, X[m.n_q :].T
        px, py = m.points(q)
        vx, vy = m.points(v)
        vx[:, :2] = 0.0
        vy[:, :2] = 0.0
        pts = np.stack([px, py], axis=-1)
        vel = np.stack([vx, vy], axis=-1)
        problem = first_problem(t, pts, m.layout, m.muscle_relaxed_length)
        warnings = []
        if problem is not None and problem.kind == "geometry":
            # reported, not fatal: the paper's model does not forbid it (e.g. a coarse arm's long tip
            # compartment can cross itself while it whips), but no real arm can do it
            warnings.append(f"impossible state: {problem.message}")
        elif problem is not None:  # non-finite numbers: keep the sound part, say where and when
            k = problem.index
            t, pts, vel, P, A = t[:k], pts[:k], vel[:k], P[:, :k], A[:, :k]
            status = "failed"
            message = (
                f"impossible state: {problem.message}. Try: a smaller ac_a, a gentler initial posture, or a "
                f"tighter rtol. The trajectory up to the last sound output time is kept."
                + (f" ({message})" if message else "")
            )
            stats = {**stats, "impossible_state_time": float(self.grid[keep][k]) if k < len(keep) else None}
        meta = {
            "status": status,
            "message": message,
            "stats": stats,
            "params": asdict(m.params),
            "activation": activation.metadata(),
            "solver": asdict(self.options),
            "initial_state": X[:, 0].tolist() if custom_start else None,
            "target_area": m.target_area.tolist(),
            "versions": software_versions(),
            "warnings": warnings,
        }
        return Trajectory.from_points(t, pts, vel, P.T, A.T, meta)


def simulate(
    params: ArmParameters | None = None,
    activation: Activation | None = None,
    options: SolverOptions | None = None,
    *,
    model: ArmModel | None = None,
    initial_q: np.ndarray | None = None,
    initial_v: np.ndarray | None = None,
    raise_on_failure: bool = False,
    progress: bool = False,
) -> Trajectory:
    """Simulate the arm once.

    Parameters
    ----------
    params : the arm; default: the paper's (:class:`ArmParameters`).
    activation : the command; default: the standard travelling wave (ac_a 0.625, ac_t 1 s).
    options : solver, tolerances and output grid; default: IDAS, rtol 1e-6, 1.5 s.
    model : a prebuilt model to reuse (then ``params`` is ignored).
    initial_q, initial_v : initial free positions [m] and velocities [m/s] (4n,); they
        are projected onto the constraints. Default: the model's posture at rest.
    raise_on_failure : raise :class:`SimulationError` rather than return a partial run.
    progress : show a progress bar (it moves once per piece: ``SolverOptions.restart_every``).
    """
    sim = Simulator(params, activation, options, model=model)
    x0 = sim.initial_state(initial_q, initial_v) if (initial_q is not None or initial_v is not None) else None
    return sim.run(x0=x0, raise_on_failure=raise_on_failure, progress=progress)


def rerun(trajectory_or_metadata: Trajectory | dict[str, Any], **option_changes: Any) -> Trajectory:
    """Run again the simulation a trajectory's metadata describes (optionally with changed solver options)."""
    meta = trajectory_or_metadata.metadata if isinstance(trajectory_or_metadata, Trajectory) else trajectory_or_metadata
    _check_rerun_metadata(meta)
    stored = with_added_later({**meta["params"], "solver": meta["solver"]})  # older files: see ADDED_LATER
    solver = stored.pop("solver")
    params = parameters_from_dict(ArmParameters, stored, "params")
    options = parameters_from_dict(SolverOptions, solver, "solver")
    if option_changes:
        options = options.replace(**option_changes)
    try:
        activation = activation_from_metadata(meta["activation"])
    except (KeyError, TypeError, ValueError) as exc:
        from .parameters import ParameterError

        what = f"{meta['activation']!r:.100}"
        raise ParameterError(f"rerun: metadata['activation'] = {what} is not a stored command: {exc}") from None
    sim = Simulator(params, activation, options)
    x0 = None if meta.get("initial_state") is None else np.asarray(meta["initial_state"])
    return sim.run(x0=x0)


def _check_rerun_metadata(meta: Any) -> None:
    """ParameterError unless ``meta`` has the tables :func:`rerun` reads (a trajectory's metadata)."""
    from .parameters import ParameterError

    if not isinstance(meta, dict):
        raise ParameterError(f"rerun: {type(meta).__name__} {meta!r:.100} is not a trajectory's metadata (a dict)")
    for key in ("params", "solver", "activation"):
        if not isinstance(meta.get(key), dict):
            found = "missing" if key not in meta else f"{type(meta[key]).__name__} {meta[key]!r:.60}"
            raise ParameterError(
                f"rerun: metadata[{key!r}] is {found}: use a Trajectory or its metadata as octo_casadi wrote it"
            )
