"""The plain-simulation checks of a free-form field (what certifies an NLP's answer) and the
reference fields it is compared with.

:func:`verify_field` simulates a piecewise-constant field with the plain simulator at
:data:`VERIFY_RTOL` over the task window and beyond, and compares the NLP's mesh states and
straightness with it; :func:`wave_reference` finds the least travelling wave on the same control
grid that does the task (a bracketing root finder on plain simulations); :func:`pulse_field` and
:func:`wave_field_on` give the other starts.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.optimize import brentq

from ..integration.diagnostics import folded_compartments
from ..model.activation import PiecewiseConstantActivation
from ..model.arm import ArmModel
from ..parameters import SolverOptions, WaveParameters
from ..simulate import Simulator
from ..trajectory import Trajectory
from .task import Task, field_effort, task_measures

__all__ = [
    "MESH_AGREEMENT",
    "STATE_AGREEMENT",
    "S_AGREEMENT",
    "VERIFY_RTOL",
    "pulse_field",
    "verify_field",
    "wave_field_on",
    "wave_reference",
]

VERIFY_RTOL = 1.0e-8
"""The certification's plain simulation: rtol (atol 1e-10 m)."""
S_AGREEMENT = 1.0e-4
"""The NLP's straightness at the mesh points in the window must match the plain simulation's this closely."""
STATE_AGREEMENT = 1.0e-3
"""... and its mesh states within this many arm lengths."""
MESH_AGREEMENT = 0.01
"""Relative change of the effort when the mesh is doubled, at most."""
STATE_CHECK_STEP = 1.0e-3
"""Our choice: the plain simulation's states are checked for impossible shapes (a compartment folded
inside out or self-intersecting, a collapsed muscle: :mod:`octo_casadi.integration.diagnostics`)
at least this often [s]. The folds measured on the 4-segment arm's tip compartment last 5-29 ms,
between the mesh points of any transcription (42-100 ms apart on the documented grids)."""


def _states(traj: Trajectory) -> np.ndarray:
    """x = (q, v) at every output time (T, 8n), in the model's order."""
    n_t = len(traj.t)
    q = traj.points[:, 2:].reshape(n_t, -1)
    vel = np.empty_like(traj.points)
    vel[:, 0::2] = traj.ventral_velocity
    vel[:, 1::2] = traj.dorsal_velocity
    return np.concatenate([q, vel[:, 2:].reshape(n_t, -1)], axis=1)


def verify_field(
    task: Task,
    model: ArmModel,
    t_grid: np.ndarray,
    a: np.ndarray,
    *,
    step: float,
    mesh_times: np.ndarray | None = None,
    mesh_states: np.ndarray | None = None,
    rtol: float = VERIFY_RTOL,
) -> tuple[dict[str, Any], Trajectory]:
    """The plain simulation of field a on t_grid over [0, T* + hold + report_extra] (or to the last
    of ``mesh_times``, if later), judged.

    ``step``: output step [s]; every mesh time must be a multiple of it. After t_grid[-1] the
    last activation holds. With ``mesh_times``/``mesh_states`` (the NLP's states), also the
    largest differences of S and of the states (in arm lengths) on the window's mesh points.
    The task is judged, and the trajectory returned, at the output step; whether the motion is
    physically possible (``physically_possible``, ``impossible_state``, ``folded_time``: how
    long some compartment is folded [s]) on a grid at least :data:`STATE_CHECK_STEP` fine.
    """
    horizon = task.horizon + task.report_extra
    if mesh_times is not None:  # the controls may end after the window (ControlGrid): compare every mesh state
        horizon = max(horizon, float(np.asarray(mesh_times)[-1]))
    duration = step * math.ceil(horizon / step - 1e-9)
    sub = max(1, math.ceil(step / STATE_CHECK_STEP - 1e-9))
    opts = SolverOptions(rtol=rtol, atol=1e-10, duration=duration, output_step=step / sub, backend="vm")
    command = PiecewiseConstantActivation(np.asarray(t_grid)[:-1], np.clip(a, 0.0, 1.0))
    fine = Simulator(model.params, command, opts, model=model).run()
    out: dict[str, Any] = {"rtol": rtol, "end_time": duration, "simulation": fine.status}
    out.update(_physical_check(model, fine))
    traj = _every(fine, sub)
    if traj.status != "success":
        out.update({"satisfied": False, "message": traj.message})
        return out, traj
    X = _states(traj)
    out.update(task_measures(task, model, traj.t, X))
    if mesh_times is not None and mesh_states is not None:
        from .measure import straightness_function

        idx = np.rint(np.asarray(mesh_times) / step).astype(int)
        Xs = X[idx]
        t0, t1 = task.window
        win = (mesh_times >= t0 - 1e-9) & (mesh_times <= t1 + 1e-9)
        S_fn = straightness_function(model).map(len(idx))
        S_sim = np.asarray(S_fn(Xs.T)).ravel()
        S_nlp = np.asarray(S_fn(np.asarray(mesh_states).T)).ravel()
        L = float(model.params.geometry.length)
        out["straightness_difference"] = float(np.max(np.abs(S_sim - S_nlp)[win]))
        out["state_difference"] = float(np.max(np.abs(Xs[:, : model.n_q] - mesh_states[:, : model.n_q])) / L)
        out["reproduced"] = bool(
            out["straightness_difference"] <= S_AGREEMENT and out["state_difference"] <= STATE_AGREEMENT
        )
    return out, traj


def _physical_check(model: ArmModel, traj: Trajectory) -> dict[str, Any]:
    """The first impossible state of a plain simulation (the simulator's own check at its output
    times; None if none) and how long a compartment is folded [s]."""
    points = traj.points
    folded = folded_compartments(points[..., 0], points[..., 1], model.layout.compartment_corners).any(axis=1)
    dt = float(traj.t[1] - traj.t[0]) if len(traj.t) > 1 else 0.0
    return {
        "physically_possible": traj.impossible_state is None,
        "impossible_state": traj.impossible_state,
        "folded_time": float(folded.sum()) * dt,
    }


def _every(traj: Trajectory, sub: int) -> Trajectory:
    """Every ``sub``-th output of a trajectory (the first and, on a whole number of steps, the last kept)."""
    if sub == 1:
        return traj
    keep = slice(None, None, sub)
    return dataclasses.replace(
        traj,
        t=traj.t[keep],
        ventral=traj.ventral[keep],
        dorsal=traj.dorsal[keep],
        ventral_velocity=traj.ventral_velocity[keep],
        dorsal_velocity=traj.dorsal_velocity[keep],
        pressure=traj.pressure[keep],
        activation=traj.activation[keep],
    )


def _margin(task: Task, check: dict[str, Any]) -> float:
    """How well a verified field does the task (>= 0: done): in units of the task's own bound."""
    if not check.get("simulation") == "success":
        return -1.0
    if task.kind == "hold":
        return (check["hold_min_straightness"] - task.threshold) / (1 - task.threshold)
    if task.kind == "rest":
        return min(
            (check["straightness_at_target"] - task.threshold) / (1 - task.threshold),
            1.0 - check["kinetic_energy_at_target"] / task.kinetic_bound,
        )
    return 1.0 - check["tip_max_distance"] / task.tolerance


class _MarginSearch:
    """The task margin (:func:`_margin`) of the plain simulation of ``field_of(x)``, as a function
    of one number x (a wave's amplitude, a field's scale): each x simulated once (brentq asks
    again for its bracket's ends), ``runs`` counted, ``progress(x, margin)`` after each run,
    ``checks[x]`` :func:`verify_field`'s check."""

    def __init__(self, task, model, t_grid, step, field_of, progress) -> None:
        self.task, self.model, self.t_grid, self.step = task, model, t_grid, step
        self.field_of, self.progress = field_of, progress
        self.checks: dict[float, dict[str, Any]] = {}
        self.margins: dict[float, float] = {}

    @property
    def runs(self) -> int:
        return len(self.margins)

    def __call__(self, x: float) -> float:
        if x not in self.margins:
            self.checks[x] = verify_field(self.task, self.model, self.t_grid, self.field_of(x), step=self.step)[0]
            self.margins[x] = _margin(self.task, self.checks[x])
            if self.progress is not None:
                self.progress(x, self.margins[x])
        return self.margins[x]

    def root(self, lo: float, hi: float, xtol: float) -> float:
        """The first x in [lo, hi] (lo fails, hi does the task) that does it, to ``xtol``: brentq's
        root, stepped by xtol to the feasible side where it lies just inside the infeasible one."""
        x = brentq(self, lo, hi, xtol=xtol)
        while self(x) < 0:
            x += xtol
        return x


def wave_field_on(wave: WaveParameters, t_grid: np.ndarray, n: int) -> np.ndarray:
    """The travelling wave sampled at the midpoints of the control intervals (K x n)."""
    from .freeform import wave_field

    t_grid = np.asarray(t_grid)
    return wave_field(wave, t_grid[:-1], float(t_grid[1] - t_grid[0]), n)


WAVE_SCAN_STEP = 0.05
"""Step of the amplitude scan of :func:`wave_reference` (our choice: a point task's feasible
amplitudes on the CI problem run from 0.3426 to between 0.40 and 0.45, measured; a feasible
interval narrower than the step, between two scan points, would be missed)."""


def wave_reference(
    task: Task,
    model: ArmModel,
    t_grid: np.ndarray,
    step: float,
    xtol: float = 1e-6,
    progress: Callable[[float, float], None] | None = None,
) -> dict[str, Any]:
    """The least wave amplitude (ac_t = T*, sampled on the control grid) that does the task.

    A bracketing root finder (brentq) on the task margin of plain simulations at rtol 1e-8.
    For a hold task, between 1e-3 and 1 (``search`` 'bracket'): its margin, S over the window, is
    taken to grow with the amplitude, as S(T*) does (measured on the paper's arm). The margins of
    the rest and point tasks need not: a strong wave overshoots a target point (on 8 segments
    the point task of docs/optimal_control.md is met at ac_a = 0.3, missed at 0.4 and met again
    from 0.6, where brentq on [1e-3, 1] returned 0.467), and the kinetic energy at T* need not
    fall as the amplitude grows. So for them, and for a hold task that ac_a = 1 does not do, the
    amplitudes are scanned upwards in steps of :data:`WAVE_SCAN_STEP` and brentq brackets the
    first one that does (``search``
    'scan'); ``None`` entries when none does. ``physically_possible`` and ``impossible_state``:
    :func:`verify_field`'s check of the least wave's motion. ``progress(ac_a, margin)`` is called
    after each plain simulation (margin >= 0: the wave does the task).
    """
    n = model.n_segments
    counted = _MarginSearch(
        task,
        model,
        t_grid,
        step,
        lambda ac_a: wave_field_on(WaveParameters(ac_a=ac_a, ac_t=task.target_time), t_grid, n),
        progress,
    )

    search, lo_a, hi_a = "bracket", 1e-3, 1.0
    if task.kind != "hold" or counted(1.0) < 0:
        search = "scan"
        scan = [a for a in np.round(np.arange(WAVE_SCAN_STEP, 1.0 + 1e-9, WAVE_SCAN_STEP), 12) if a > lo_a]
        feasible = None
        for a in scan:
            if counted(float(a)) >= 0:
                feasible = float(a)
                break
            lo_a = float(a)
        if feasible is None:
            return {
                "ac_a": None,
                "effort": None,
                "runs": counted.runs,
                "search": search,
                "message": f"no wave with ac_a <= 1 (scanned in steps of {WAVE_SCAN_STEP:g}) does the task",
            }
        hi_a = feasible
    a_star = 1e-3 if lo_a == 1e-3 and counted(1e-3) >= 0 else counted.root(lo_a, hi_a, xtol)
    a = wave_field_on(WaveParameters(ac_a=a_star, ac_t=task.target_time), t_grid, n)
    physical = {k: counted.checks[a_star].get(k) for k in ("physically_possible", "impossible_state")}
    return {
        "ac_a": a_star,
        "effort": field_effort(t_grid, a),
        "runs": counted.runs,
        "field": a,
        "xtol": xtol,
        "search": search,
    } | physical


def least_scale(
    task: Task,
    model: ArmModel,
    t_grid: np.ndarray,
    a: np.ndarray,
    step: float,
    xtol: float = 1e-4,
    progress: Callable[[float, float], None] | None = None,
) -> dict[str, Any]:
    """The least factor k for which the field clip(k a, 0, 1) does the task in a plain simulation
    (e.g. a coarser arm's optimum, carried over by :func:`.task.resample_segments`, made feasible).

    k is doubled from 1 until the field does the task (or every activation that is on is at 1),
    then brentq brackets it to ``xtol`` between the last two, as :func:`wave_reference` does for
    the wave's amplitude (k = 1 if the field already does the task; the margin is taken to grow
    with k between them, which the returned check confirms at k only). ``progress(k, margin)``:
    after each plain simulation. Returns ``scale``, ``field``, ``effort``, ``runs``, ``check``
    (:func:`verify_field`'s at k); ``scale`` None when no k does the task.
    """
    a = np.asarray(a, dtype=float)
    margin = _MarginSearch(task, model, t_grid, step, lambda k: np.clip(k * a, 0.0, 1.0), progress)
    lo, k = None, 1.0
    while margin(k) < 0:
        if np.all(k * a[a > 1e-9] >= 1.0):
            return {"scale": None, "runs": margin.runs, "message": "no factor makes this field do the task"}
        lo, k = k, 2.0 * k
    if lo is not None:
        k = margin.root(lo, k, xtol)
    field = np.clip(k * a, 0.0, 1.0)
    return {
        "scale": k,
        "field": field,
        "effort": field_effort(t_grid, field),
        "runs": margin.runs,
        "check": margin.checks[k],
    }


def pulse_field(t_grid: np.ndarray, n: int, task: Task, amplitude: float = 0.3) -> np.ndarray:
    """A travelling pulse: segment i is on (``amplitude``) during the control interval when a front
    moving from base to tip in T* passes it, off otherwise (K x n)."""
    t_mid = 0.5 * (np.asarray(t_grid)[:-1] + np.asarray(t_grid)[1:])
    passing = (np.arange(n) + 0.5) / n * task.target_time
    width = max(float(t_grid[1] - t_grid[0]), task.target_time / n)
    return amplitude * (np.abs(t_mid[:, None] - passing[None, :]) <= width).astype(float)
