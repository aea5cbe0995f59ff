"""Forward simulation: the live model's formulation on the integration engine -> Trajectory.

:class:`Simulator` builds the model's formulation and the CasADi integrator once (IDAS
for the DAE with the pressures as algebraic states, CVODES for the ODE with the
pressures eliminated) and runs it for any value of the command's parameters, on
:class:`octo_casadi.integration.engine.GridIntegrator`; the function :func:`simulate` is the
one-call convenience.

A solver failure does not raise by default: the returned trajectory holds everything
computed up to the failure, its status is 'failed' and its message says when, why and
what to try (``raise_on_failure=True`` raises :class:`SimulationError`, which carries the
partial trajectory).
"""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import Any

import casadi as ca
import numpy as np

from .codegen import CompiledFunction, dynamics_function, resolve_backend
from .formulation import Formulation, build_formulation, consistent_state
from .integration.diagnostics import first_problem
from .integration.engine import GridIntegrator, SimulationError, SimulationInterrupted
from .integration.options import integration_grid, output_times
from .integration.ordering import reorder, state_order
from .model.activation import Activation, TravellingWave, activation_from_metadata
from .model.arm import ArmModel, build_arm_model
from .parameters import (
    ArmParameters,
    SolverOptions,
    check_optional_types,
    parameters_from_dict,
    with_added_later,
)
from .trajectory import Trajectory

__all__ = ["SimulationError", "SimulationInterrupted", "Simulator", "rerun", "simulate"]


class Simulator:
    """A model, a kind of command and solver options, with the integrator built once.

    Parameters
    ----------
    params : the arm (ignored if ``model`` is given); default: the paper's arm.
    activation : the command; its numeric parameters are the default of :meth:`run`.
    options : solver and output grid.
    model : a prebuilt :class:`ArmModel` to reuse.

    Threads: one Simulator may be shared by several threads; their :meth:`run` calls take turns
    (a lock around the integrator, whose work memory lives in the object), so they are safe but
    not parallel. For parallel runs give each thread (or process) its own Simulator; ``model``
    can be shared. ``integrator`` called directly is not guarded.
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
        self.output_times = output_times(self.options)
        self.grid, self.output_index = integration_grid(self.output_times, self.activation.switch_times())
        # four samples per integration interval: an expression's values are not checked when it is made
        fine = (self.grid[:-1, None] + np.diff(self.grid)[:, None] * np.arange(4) / 4).ravel()
        self.activation.check_range(np.append(fine, self.grid[-1]))
        start = time.perf_counter()
        self.compiled: CompiledFunction | None = None
        self.compile_source: ca.Function | None = None
        """The function the compiled backend compiles (None with 'vm'): with 'auto' on the virtual
        machine, ``codegen.find_cached(compile_source)`` says whether its library is ready now."""
        self.state_order = state_order(self.options.state_order, self.model.n_segments)
        """x_solver = x[state_order]: the order in which the integrator sees the state (integration.ordering)."""
        solver_dae = reorder(self.formulation.dae, self.state_order)
        self.dynamics: dict | ca.Function = solver_dae
        """The equations the integrator solves, in its state order (compiled, with the compiled backend)."""
        if self.options.backend != "vm":
            name = f"octo_arm_{self.formulation.kind}_{self.model.n_segments}"
            if self.options.state_order != "model":
                name += "_" + self.options.state_order
            what = f"the {self.model.n_segments}-segment model"
            self.compile_source = dynamics_function(solver_dae, name)
            self.compiled = resolve_backend(self.compile_source, self.options.backend, what=what)
            if self.compiled is not None:  # None: 'auto' without a cached library runs on the virtual machine
                self.dynamics = self.compiled.function
        m = self.model
        self.engine = GridIntegrator(
            self.dynamics,
            self.formulation.pressure,
            self.formulation.segment_activation,
            self.grid,
            self.output_index,
            self.options,
            m.params.perturbation,
            self.state_order,
            base_points=m.base_points,
            check=lambda t, pts: first_problem(t, pts, m.layout, m.muscle_relaxed_length),
        )
        """The integrator on this grid that runs, runs in pieces, recovers and assembles the trajectory."""
        self.integrator_options = self.engine.integrator_options
        """The SUNDIALS options (integration.options.integrator_options, the perturbation step rule included)."""
        self.pieces = self.engine.pieces
        """Index ranges of the integration grid integrated one after the other (SolverOptions.restart_every)."""
        self.build_time = time.perf_counter() - start
        """Seconds spent building the formulation, compiling (or finding) the library and the integrators."""
        backend = "vm" if self.compiled is None else "compiled"  # what ran ('auto' resolves to one)
        stats: dict[str, Any] = {"build_time": self.build_time, "backend": backend}
        if self.compiled is not None:
            stats["compile_time"] = self.compiled.compile_time
            stats["compiled_cached"] = self.compiled.cached
            stats["compiled_library"] = str(self.compiled.library)
        self.engine.extra_stats = stats

    @property
    def integrator(self):
        """Called like a CasADi integrator, in the model's state order; ``.function()`` is it as a
        CasADi function (built on first use: GridIntegrator.integrator)."""
        return self.engine.integrator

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
        return self.engine.run(
            x0,
            activation.parameter_values(),
            self._controls(activation),
            self._metadata(activation),
            custom_start=custom_start,
            raise_on_failure=raise_on_failure,
            progress=progress,
        )

    def _metadata(self, activation: Activation) -> dict[str, Any]:
        """What a trajectory's metadata says of the model, the command and the options."""
        m = self.model
        return {
            "params": asdict(m.params),
            "activation": activation.metadata(),
            "solver": asdict(self.options),
            "target_area": m.target_area.tolist(),
        }

    def trajectory(
        self,
        activation: Activation,
        X: np.ndarray,
        stats: dict[str, Any],
        status: str = "success",
        message: str = "",
        custom_start: bool = False,
    ) -> Trajectory:
        """The Trajectory of states X (8n, k) on the first k times of the integration grid under ``activation``."""
        return self.engine.trajectory(
            X, activation.parameter_values(), self._controls(activation), stats, status, message,
            self._metadata(activation), custom_start,
        )  # fmt: skip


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
