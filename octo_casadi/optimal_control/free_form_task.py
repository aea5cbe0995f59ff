"""Solve a free-form task with a chosen transcription, certify the answer, compare with the wave.

:func:`solve_task` is what ``octo-arm free-form`` calls. For each start (the least wave that
does the task on the same control grid, a travelling pulse, zero activation) it runs the
transcription, then judges the returned field on a plain simulation (:func:`verify_field`),
and keeps the best verified one. The certification (:class:`TaskResult`) holds:

* IPOPT's status and its tolerances (tol, constraint violation), the KKT error;
* the plain simulation at rtol 1e-8 over [0, T* + hold + report_extra]: the window's smallest
  straightness, how far the NLP's mesh states and straightness are from it, and whether the
  motion is physically possible (no compartment folded inside out, checked every 1 ms);
* the change of the effort when the mesh is doubled (``mesh_change``);
* the smallest eigenvalue of the reduced Hessian (collocation);
* the least travelling wave (ac_t = T*, sampled on the same control grid) that does the task,
  found by a bracketing root finder on plain simulations, and its effort;
* every start's outcome and the distinct local minima found;
* the answer's shape: whether its activity moves from base to tip, and how fast
  (:func:`~.field_shape.field_shape`).

The answer's status is that of :func:`.task.status_of`, except that ``optimal`` becomes
``not_certified`` unless every check above passed (and all three starts ran).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from ..integration.interrupt import interrupt_requested, watch_interrupts
from ..parameters import ArmParameters, ParameterError, WaveParameters
from ..trajectory import Trajectory, json_clean
from .field_shape import field_shape
from .hessian_refresh import check_refresh
from .stages import check_ipopt_options
from .task import ControlGrid, Objective, Task, status_of
from .verification import (
    MESH_AGREEMENT,
    S_AGREEMENT,
    STATE_AGREEMENT,
    VERIFY_RTOL,
    pulse_field,
    verify_field,
    wave_field_on,
    wave_reference,
)

if TYPE_CHECKING:
    from .checkpoint import StartCheckpoints

__all__ = [
    "CERTIFIED_OPTIONS",
    "METHODS",
    "START_KINDS",
    "TaskResult",
    "arm_variant",
    "checked_ipopt_options",
    "is_certified",
    "solve_task",
    "verify_field",
    "wave_reference",
]

METHODS = ("collocation", "multiple-shooting", "single-shooting")
START_KINDS = ("wave", "pulse", "zero")
CONTINUATIONS = ("mesh", "reduced-space")


class FreeFormFailure(RuntimeError):
    """No start of a free-form solve gave a point to report (each start's reason in the message)."""


@dataclass
class TaskResult:
    """A certified (or honestly uncertified) free-form optimum; ``to_dict`` is the JSON."""

    status: str
    ipopt_status: str
    method: str
    task: dict[str, Any]
    t_grid: np.ndarray
    activation: np.ndarray
    effort: float
    wave_effort: float | None
    wave_ac_a: float | None
    hold_min_straightness: float | None
    kkt_error: float | None
    constraint_violation: float | None
    mesh_change: float | None
    iterations: int
    wall_time: float
    starts: list[dict[str, Any]]
    minima: list[dict[str, Any]]
    verification: dict[str, Any]
    certification: dict[str, Any]
    size: dict[str, int] = field(default_factory=dict)
    smoothing_stages: list[dict[str, Any]] = field(default_factory=list)
    reduced_hessian_min_eig: float | None = None
    message: str = ""
    arm: dict[str, Any] = field(default_factory=dict)
    """Which arm was solved (:func:`arm_variant`): segments, shear viscosity, and whether it is Y05's model."""
    shape: dict[str, Any] = field(default_factory=dict)
    """The field's front (:func:`~.field_shape.field_shape`): onsets, active times, front speed and
    correlation, against the wave's front speed n / T*."""
    timing: dict[str, Any] = field(default_factory=dict)
    """Where the wall time went [s]: the least wave's search, the reduced Hessian, the mesh check
    (each start's own, with its plain-simulation check and Hessians, is in ``starts``)."""
    trajectory: Trajectory | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        data = {k: v for k, v in asdict(self).items() if k != "trajectory"}
        data["t_grid"] = np.asarray(self.t_grid).tolist()
        data["activation"] = np.asarray(self.activation).tolist()
        return json_clean(data)

    def _motion(self) -> str:
        """Whether the plain simulation's motion is physically possible (the certification's check)."""
        possible = self.certification.get("physically_possible_in_plain_simulation")
        if possible is None:
            return "-"
        if possible:
            return "physically possible (plain simulation checked every 1 ms)"
        return f"NOT physically possible: {self.certification.get('impossible_state')}"

    def _front(self) -> str:
        """The field's front against the wave's (:func:`~.field_shape.field_shape`)."""
        sh = self.shape
        if not sh:
            return "-"
        onsets = ", ".join("-" if not math.isfinite(x) else f"{x:.3g}" for x in sh["onset"])
        speed = sh.get("front_speed")
        fit = (
            "no fit (fewer than 3 active segments with distinct onsets)"
            if speed is None
            else f"{speed:.3g} segments/s (correlation {sh['front_correlation']:.2f})"
        )
        return f"onsets [{onsets}] s; {fit}; the wave's front {sh.get('wave_front_speed', math.nan):.3g} segments/s"

    def summary(self) -> str:
        """A few lines for the command line: status, effort against the wave's, the checks, the minima."""

        def shown(value: float | None, spec: str) -> str:
            return "-" if value is None else f"{value:{spec}}"

        wave = "-" if self.wave_effort is None else f"{self.wave_effort:.6g} s"
        return "\n".join(
            [
                f"  status            {self.status} (IPOPT {self.ipopt_status})",
                f"  effort            {self.effort:.6g} s (least wave on the same grid: {wave})",
                f"  hold min S        {shown(self.hold_min_straightness, '.5f')} (plain simulation, rtol 1e-8)",
                f"  KKT error         {shown(self.kkt_error, '.2e')}; mesh change {shown(self.mesh_change, '.2e')}",
                f"  motion            {self._motion()}",
                f"  front             {self._front()}",
                f"  certified         {self.certification['certified']}",
                "  minima            " + ", ".join(f"{m['start']}: {m['effort']:.6g} s" for m in self.minima),
                f"  arm               {self.arm.get('description', '-')}",
                f"  wall time         {self.wall_time:.1f} s",
                f"  {self.message}",
            ]
        )


def arm_variant(params: ArmParameters) -> dict[str, Any]:
    """Which arm a free-form answer is for, so that no reader takes a changed model for Y05's:
    its segments, muscle model, shear viscosity [N s/m^2] (0 is Y05's model; > 0 is the opt-in
    damped variant, a model change, docs/model.md "Shear viscosity") and a one-line description."""
    alpha = float(params.muscle.shear_viscosity)
    n = int(params.geometry.n_segments)
    faithful = alpha == 0.0
    if faithful:
        text = f"{n} segments, Y05's model (no shear viscosity)"
    else:
        text = f"{n} segments, damped variant: shear viscosity {alpha:g} N s/m^2 (a model change, not Y05's model)"
    return {
        "n_segments": n,
        "muscle_model": params.muscle.model,
        "shear_viscosity": alpha,
        "variant": "faithful" if faithful else "damped",
        "description": text,
    }


def is_certified(cert: dict[str, Any]) -> bool:
    """Whether every item of a certification (``TaskResult.certification``) passed: IPOPT
    ``Solve_Succeeded``, the task done and the NLP's states reproduced by the plain simulation,
    the mesh converged, the reduced Hessian positive definite (when computed), the effort at or
    below the least wave's, all three starts run, and the plain simulation's motion physically
    possible (no compartment folded inside out, no muscle collapsed)."""
    eig = cert.get("reduced_hessian_min_eig")
    return bool(
        cert.get("ipopt_solve_succeeded") is True
        and cert.get("task_satisfied_in_plain_simulation") is True
        and cert.get("reproduced_by_plain_simulation") is True
        and cert.get("physically_possible_in_plain_simulation") is True
        and cert.get("mesh_converged") is True
        and (eig is None or eig > 0)
        and cert.get("at_or_below_wave") is True
        and int(cert.get("starts") or 0) >= len(START_KINDS)
        and not cert.get("interrupted")
    )


def distinct_minima(minima: list[dict[str, Any]], rel: float = 1e-3) -> list[dict[str, Any]]:
    """The converged starts' answers (``optimal`` or ``acceptable``: verified, and IPOPT's
    optimality test passed), one per distinct effort (within ``rel``), lowest first. A start that
    stopped elsewhere (iteration limit, infeasibility declared, Ctrl-C) is no local minimum."""
    out: list[dict[str, Any]] = []
    converged = (m for m in minima if m["verified"] and m["status"] in ("optimal", "acceptable"))
    for m in sorted(converged, key=lambda m: m["effort"]):
        if not out or abs(m["effort"] - out[-1]["effort"]) > rel * out[-1]["effort"]:
            out.append(m)
    return out


MAX_WORKERS = 64
"""The most processes ``solve_task`` runs its starts on."""

_RANK = {"optimal": 0, "acceptable": 1, "feasible": 2, "not_verified": 3, "solver_failed": 4}


def _better(rec: dict[str, Any], sol: Any, best: tuple) -> bool:
    """Is this start's answer better than ``best``'s: a better status, then a lower effort."""
    return (_RANK[rec["status"]], sol.effort) < (_RANK[best[1]["status"]], best[0].effort)


def build_transcription(
    task: Task,
    params: ArmParameters,
    method: str,
    grid: ControlGrid,
    mesh: int,
    objective: Objective,
    continuation: str,
    threads: int = 2,
) -> Any:
    """The transcription ``solve_task`` solves the task with (see its docstring); ``threads``: of
    the shooting transcriptions' maps (1 in a worker process of :mod:`.parallel_starts`)."""
    if method != "collocation":
        from .shooting import ShootingTranscription

        return ShootingTranscription(
            task,
            params,
            objective=objective,
            grid=grid,
            mesh=mesh,
            multiple=(method == "multiple-shooting"),
            threads=threads,
        )
    if continuation == "reduced-space":
        from .reduced_space import ReducedSpaceCollocation

        return ReducedSpaceCollocation(task, params, objective=objective, grid=grid, mesh=mesh)
    from .mesh_continuation import MeshContinuation

    return MeshContinuation(task, params, objective=objective, grid=grid, mesh=mesh)


def failed_record(name: str, message: str, wall_time: float | None = None) -> dict[str, Any]:
    """The record of a start that gave no point (status ``solver_failed``), with why."""
    rec = {
        "start": name,
        "status": "solver_failed",
        "ipopt_status": "error",
        "effort": None,
        "verified": False,
        "message": message[:300],
    }
    return rec if wall_time is None else rec | {"wall_time": wall_time}


def solve_start(
    transcription: Any,
    model: Any,
    name: str,
    start_field: np.ndarray,
    *,
    smoothing: tuple[float, ...],
    max_iter: int,
    print_level: int,
    objective_scale: float | None,
    deferred_eig: bool,
    progress=None,
    ipopt_options: dict[str, Any] | None = None,
    hessian_refresh: int = 1,
    hessian_secant_tol: float | None = None,
    checkpoints: StartCheckpoints | None = None,
) -> tuple[Any, dict[str, Any], Trajectory | None, dict[str, Any] | None]:
    """One start of :func:`solve_task`: IPOPT from ``start_field``, then the plain simulation
    that judges its answer. Returns (solution, record, trajectory, check); a start whose solve
    raised has only its record (status ``solver_failed``, with the message).

    ``checkpoints``: the start resumes from its latest kept iterate, if there is one; each
    iterate (shooting) and the finished start are kept there (:mod:`.checkpoint`)."""
    task = transcription.task
    t0 = time.perf_counter()
    resumed, writer, warm = None, None, {}
    if checkpoints is not None:
        kept = checkpoints.latest_iterate(name)
        if kept is not None:
            start_field, resumed = kept.field, kept.iteration
            if kept.lam_g is not None and kept.lam_x is not None and 0 <= kept.stage < len(smoothing):
                # single shooting: warm, in the iterate's own stage, at its barrier parameter
                from .checkpoint import barrier_estimate

                smoothing = smoothing[kept.stage :]
                u = np.asarray(kept.field, dtype=float).T.ravel(order="F")
                mu = barrier_estimate(u, kept.lam_x)
                warm = {"lam_g0": kept.lam_g, "lam_x0": kept.lam_x, "warm_mu_init": mu}
        if getattr(transcription, "method", None) in ("single-shooting", "multiple-shooting"):
            writer = checkpoints.iterate_writer(name, transcription.t_grid)
            if kept is not None:  # the iterations and stages counted on from where the kept iterate was
                writer = partial(_counted_on, writer, kept.iteration, kept.stage if warm else 0)
    try:
        sol = transcription.solve(
            start_field,
            smoothing=smoothing,
            **warm,
            max_iter=max_iter,
            progress=progress,
            print_level=print_level,
            objective_scale=objective_scale,
            **({"reduced_hessian": False} if deferred_eig else {}),
            **({"ipopt_options": ipopt_options} if ipopt_options else {}),
            **({"hessian_refresh": hessian_refresh} if hessian_refresh != 1 else {}),
            **({"hessian_secant_tol": hessian_secant_tol} if hessian_secant_tol is not None else {}),
            **({"checkpoint": writer} if writer is not None else {}),
        )
    except RuntimeError as exc:
        rec = failed_record(name, str(exc), time.perf_counter() - t0)
        return None, rec | ({"resumed_from_iteration": resumed} if resumed is not None else {}), None, None
    t_verify = time.perf_counter()
    check, traj = verify_field(
        task,
        model,
        transcription.t_grid,
        sol.activation,
        step=transcription.h,
        mesh_times=sol.mesh_times,
        mesh_states=sol.mesh_states,
    )
    t_verify = time.perf_counter() - t_verify
    verified = bool(check.get("satisfied"))
    rec = {
        "start": name,
        "status": status_of(sol.ipopt_status, verified and bool(check.get("reproduced", True))),
        "ipopt_status": sol.ipopt_status,
        "effort": sol.effort,
        "iterations": sol.iterations,
        "verified": verified,
        "reproduced": check.get("reproduced"),
        "hold_min_straightness": check.get("hold_min_straightness"),
        "kkt_error": sol.kkt_error,
        "wall_time": time.perf_counter() - t0,
        "verify_time": t_verify,
        "hessians": sum(int(st.get("hessians") or 0) for st in sol.stages),
        "hessian_time": sum(float(st.get("hessian_time") or 0.0) for st in sol.stages),
        "exact_hessians": sum(int(st.get("exact_hessians") or st.get("hessians") or 0) for st in sol.stages),
        "ipopt_log": [st["log"] for st in sol.stages if "log" in st],
    }
    reduced = [st["reduced_space"] for st in sol.stages if "reduced_space" in st]
    if reduced:  # the reduced-space route: what its SQP did before IPOPT (status, iterations, time)
        rec["reduced_space"] = reduced[-1]
    if any("secant_errors" in st for st in sol.stages):  # a refreshed Hessian: how good its updates were
        rec["early_refreshes"] = sum(int(st.get("early_refreshes") or 0) for st in sol.stages)
        rec["secant_errors"] = [e for st in sol.stages for e in st.get("secant_errors", ())]
    if resumed is not None:
        rec["resumed_from_iteration"] = resumed
        rec["resumed_warm_mu"] = warm.get("warm_mu_init")  # None: resumed from the controls alone
    if checkpoints is not None and sol.ipopt_status not in UNFINISHED:
        checkpoints.save_done(name, (sol, rec, traj, check))
    return sol, rec, traj, check


def _counted_on(
    write, iteration0: int, stage0: int, a: np.ndarray, iteration: int, effort: float, state: dict | None = None
) -> None:
    """A resumed start's checkpoint writer: its iterations and stage index counted on from the kept iterate's."""
    state = dict(state or {})
    state["stage"] = int(state.get("stage", 0)) + stage0
    write(a, iteration0 + iteration, effort, state)


UNFINISHED = (
    "User_Requested_Stop",
    "Maximum_Iterations_Exceeded",
    "Maximum_CpuTime_Exceeded",
    "Maximum_WallTime_Exceeded",
)
"""IPOPT ends of a start that did not finish: with a checkpoint, it resumes from its latest iterate
(e.g. run again with a larger ``max_iter``) instead of being taken as it ended."""


CERTIFIED_OPTIONS = ("tol", "constr_viol_tol")
"""IPOPT options the certification fixes (tol 1e-6, constraint violation 1e-8): not to be changed."""


def checked_ipopt_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Further IPOPT options for :func:`solve_task`, each tried by IPOPT on a tiny NLP
    (:func:`.stages.check_ipopt_options`); the certification's own tolerances are refused."""
    fixed = sorted(set(options or {}) & set(CERTIFIED_OPTIONS))
    if fixed:
        raise ParameterError(
            f"IPOPT option {', '.join(fixed)} is not allowed: the certification asks for tol 1e-6 and "
            "constraint violation 1e-8"
        )
    return check_ipopt_options(options)


def _checked_starts(fields: Mapping[str, np.ndarray], t_grid: np.ndarray, n: int) -> dict[str, np.ndarray]:
    """The given start fields, each checked against the task's grid (K x n, values in [0, 1])."""
    out: dict[str, np.ndarray] = {}
    K = len(t_grid) - 1
    for name, a in fields.items():
        if name in START_KINDS or not isinstance(name, str) or not name:
            raise ParameterError(f"start_fields name {name!r} is not allowed: use a new name, not {START_KINDS}")
        a = np.asarray(a, dtype=float)
        if a.shape != (K, n):
            raise ParameterError(
                f"start field {name!r} has shape {a.shape}: use ({K}, {n}), this task's {K} control intervals "
                f"(switch times {np.round(t_grid, 6).tolist()} s) by {n} segments"
            )
        if not np.all(np.isfinite(a)) or a.min() < 0 or a.max() > 1:
            raise ParameterError(f"start field {name!r} holds values outside [0, 1]: activations must lie in [0, 1]")
        out[name] = a
    return out


def _say(message: str) -> None:
    """One line of progress on stderr, between the bars."""
    from tqdm import tqdm

    tqdm.write(message, file=sys.stderr)


def _least_wave(task: Task, model: Any, t_grid: np.ndarray, h: float, progress: bool) -> dict[str, Any]:
    """:func:`.verification.wave_reference`, with a bar of its plain simulations when ``progress``."""
    if not progress:
        return wave_reference(task, model, t_grid, h)
    from tqdm import tqdm

    with tqdm(desc="free-form: least wave", unit="simulation", leave=False) as bar:

        def tick(ac_a: float, margin: float) -> None:
            bar.update()
            bar.set_postfix_str(f"ac_a {ac_a:.6g} {'does' if margin >= 0 else 'misses'} the task")

        return wave_reference(task, model, t_grid, h, progress=tick)


def solve_task(
    task: Task,
    params: ArmParameters,
    *,
    method: str = "collocation",
    grid: ControlGrid | None = None,
    mesh: int = 4,
    objective: Objective | None = None,
    starts: tuple[str, ...] = START_KINDS,
    smoothing: tuple[float, ...] = (0.05, 0.0),
    max_iter: int = 300,
    check_mesh: bool = True,
    progress: bool = False,
    print_level: int = 0,
    continuation: str = "mesh",
    workers: int = 1,
    start_fields: Mapping[str, np.ndarray] | None = None,
    ipopt_options: Mapping[str, Any] | None = None,
    hessian_refresh: int = 1,
    hessian_secant_tol: float | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> TaskResult:
    """Least-effort field for ``task`` by ``method``; see the module docstring for what is checked.

    ``continuation`` (collocation): how the final mesh is reached. ``'mesh'``: over coarser meshes
    (:class:`.mesh_continuation.MeshContinuation`); ``'reduced-space'``: an SQP in the controls alone
    with the states marched on the final mesh, then IPOPT on the full NLP from that point
    (:class:`.reduced_space.ReducedSpaceCollocation`; the exact model only: ``smoothing`` is not used).
    ``workers``: the starts run on this many processes at once (:mod:`.parallel_starts`; 1: one
    after the other in this process). A script that uses more than 1 must call this under
    ``if __name__ == "__main__":`` (the workers are spawned and import it).
    ``start_fields``: more starts, by name (K x n fields on the task's control grid, e.g. a
    coarser arm's optimum carried over by :func:`.task.resample_segments`), run after ``starts``;
    the certification still asks for the three standard starts.
    ``ipopt_options``: further IPOPT options (without the 'ipopt.' prefix) for every start and the
    mesh check, e.g. ``{"mu_strategy": "adaptive"}``; each is tried on a tiny NLP first
    (:func:`.stages.check_ipopt_options`). The certification's tolerances stay tol 1e-6 and
    constraint violation 1e-8: ``tol`` and ``constr_viol_tol`` are refused here.
    ``hessian_refresh`` (single shooting): the exact Hessian at every ``hessian_refresh``-th iterate,
    SR1 updates in between (:class:`.hessian_refresh.RefreshedHessian`); 1: exact at every iterate.
    ``hessian_secant_tol`` (with ``hessian_refresh`` > 1): refresh early, as soon as the SR1-updated
    matrix's relative secant error exceeds it. The certificate's reduced Hessian is always exact.
    ``checkpoint``: a directory that keeps every start as it runs and once it has finished
    (:mod:`.checkpoint`); called again with the same directory, the solve takes its finished
    starts from there and resumes the others from their latest iterates (shooting).
    """
    if method not in METHODS:
        raise ParameterError(f"method = {method!r} is not allowed: use one of {', '.join(METHODS)}")
    if continuation not in CONTINUATIONS:
        raise ParameterError(f"continuation = {continuation!r} is not allowed: use one of {', '.join(CONTINUATIONS)}")
    bad = [s for s in starts if s not in START_KINDS]
    if bad or not (starts or start_fields):
        raise ParameterError(
            f"starts = {','.join(starts)!r} is not allowed: use a comma list of {', '.join(START_KINDS)}"
        )
    grid = grid or ControlGrid()
    given = _checked_starts(start_fields or {}, grid.times(task), params.geometry.n_segments)
    extra = checked_ipopt_options(ipopt_options)
    check_refresh(
        hessian_refresh,
        hessian_secant_tol,
        method == "single-shooting",
        f"method 'single-shooting' only (method = {method!r})",
    )
    if not (isinstance(workers, int) and 1 <= workers <= MAX_WORKERS):
        raise ParameterError(f"workers = {workers!r} is out of range: use an integer >= 1 and <= {MAX_WORKERS}")
    objective = objective or Objective()
    t_start = time.perf_counter()
    if continuation == "reduced-space" and method == "collocation":
        smoothing = (0.0,)
    kept = None
    if checkpoint is not None:
        from .checkpoint import StartCheckpoints

        problem = {
            "task": asdict(task),
            "arm": asdict(params),
            "method": method,
            "continuation": continuation,
            "t_grid": grid.times(task),
            "mesh": mesh,
            "objective": asdict(objective),
            "smoothing": list(smoothing),
        }
        kept = StartCheckpoints(checkpoint, problem, given)
    transcription = build_transcription(task, params, method, grid, mesh, objective, continuation)
    model = transcription.model(smoothing[-1])
    t_grid, h = transcription.t_grid, transcription.h
    t_wave = time.perf_counter()
    wave = _least_wave(task, model, t_grid, h, progress)
    timing: dict[str, Any] = {"wave_reference": time.perf_counter() - t_wave, "wave_simulations": wave.get("runs")}
    # shooting: the reduced Hessian (one more Hessian, the costly part of a shooting iteration) of the kept start only
    deferred_eig = method != "collocation"
    fields = {
        "wave": wave["field"]
        if wave.get("field") is not None
        else wave_field_on(WaveParameters(ac_a=0.5, ac_t=task.target_time), t_grid, model.n_segments),
        "pulse": pulse_field(t_grid, model.n_segments, task),
        "zero": np.zeros((len(t_grid) - 1, model.n_segments)),
    } | given
    starts = (*starts, *given)
    # one objective scale for every start: the zero start's own effort is 0 (stages.objective_scale_of)
    scale = wave["effort"] if wave.get("effort") else None
    bar = None
    if progress:
        from tqdm import tqdm

        sqp_first = method == "collocation" and continuation == "reduced-space"
        # the reduced-space route ticks its SQP's iterations first, then IPOPT's, on the same bar
        bar = tqdm(desc="free-form SQP, then IPOPT" if sqp_first else "free-form IPOPT", unit="it", leave=False)

    def tick(k: int, f: float, start: str = "") -> None:
        if bar is not None:
            bar.update()
            # IPOPT's objective: the effort over the scale every start shares (the least wave's)
            bar.set_postfix_str(f"{start + ': ' if start else ''}effort/{'wave' if scale else 'start'} {f:.4g}")

    records: list[dict[str, Any]] = []
    best: tuple[Any, dict[str, Any], Trajectory, dict[str, Any]] | None = None
    interrupted = False
    solve_kw: dict[str, Any] = {
        "smoothing": smoothing,
        "max_iter": max_iter,
        "print_level": print_level,
        "objective_scale": scale,
        "deferred_eig": deferred_eig,
        **({"ipopt_options": extra} if extra else {}),
        **({"hessian_refresh": hessian_refresh} if hessian_refresh != 1 else {}),
        **({"hessian_secant_tol": hessian_secant_tol} if hessian_secant_tol is not None else {}),
        **({"checkpoints": kept} if kept is not None else {}),
    }
    done: dict[str, tuple] = {}  # start -> (solution or None, record, trajectory, check), as each finishes
    for name in starts if kept is not None else ():
        finished = kept.finished(name)
        if finished is not None:
            done[name] = finished
            if progress:
                _say(f"free-form: start {name} taken from its checkpoint ({kept.done_path(name)})")
    to_run = [name for name in starts if name not in done]
    watch = watch_interrupts()
    watch.__enter__()
    try:
        if workers > 1 and len(to_run) > 1:
            from .parallel_starts import StartSpec, run_starts_in_processes

            spec = StartSpec(task, params, method, grid, mesh, objective, continuation, solve_kw)
            run_starts_in_processes(spec, {name: fields[name] for name in to_run}, workers, tick, done)
        else:
            for name in to_run:
                if interrupt_requested():
                    break
                done[name] = solve_start(
                    transcription, model, name, fields[name], progress=partial(tick, start=name), **solve_kw
                )
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        try:
            watch.__exit__(None, None, None)
        except KeyboardInterrupt:
            interrupted = True
    interrupted = interrupted or len(done) < len(starts)
    for name in (s for s in starts if s in done):  # in the order asked for, however they finished
        sol_, rec_, traj_, check_ = done[name]
        records.append(rec_)
        if sol_ is not None and (best is None or _better(rec_, sol_, best)):
            best = (sol_, rec_, traj_, check_)
    interrupted = interrupted or interrupt_requested()
    if interrupted and best is None:
        resume = "" if kept is None else f" (the starts' latest iterates are in {kept.directory}: run again with it)"
        raise KeyboardInterrupt(f"free-form: interrupted before any start finished; nothing verified to keep{resume}")
    if best is None:
        raise FreeFormFailure("every start failed: " + "; ".join(r.get("message", "") for r in records))
    sol, rec, traj, check = best
    if deferred_eig and not interrupted and sol.ipopt_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        t_eig = time.perf_counter()
        if progress:
            _say(f"free-form: the reduced Hessian at the kept start ({rec['start']}): one more Hessian")
        sol.reduced_hessian_min_eig = transcription.reduced_hessian_min_eig(
            smoothing[-1], sol.w, sol.lam_g, sol.lam_x, sol.objective_scale
        )
        timing["reduced_hessian"] = time.perf_counter() - t_eig
    mesh_change = None
    doubled: dict[str, Any] | None = None
    if check_mesh and not interrupted and rec["status"] in ("optimal", "acceptable"):
        # warm-started from the optimum (each transcription's ``doubled``); its own bar (the starts' is closed)
        if progress:
            from tqdm import tqdm

            bar = tqdm(desc=f"free-form: mesh check (M = {2 * mesh})", unit="it", leave=False)
        try:
            opt_kw = {
                k: solve_kw[k] for k in ("ipopt_options", "hessian_refresh", "hessian_secant_tol") if k in solve_kw
            }
            fine = transcription.doubled(sol, smoothing=(smoothing[-1],), max_iter=max_iter, progress=tick, **opt_kw)
        finally:
            if bar is not None:
                bar.close()
        mesh_change = abs(fine.effort - sol.effort) / max(sol.effort, 1e-300)
        timing["mesh_check"] = fine.wall_time
        doubled = {
            "mesh": 2 * mesh,
            "ipopt_status": fine.ipopt_status,
            "effort": fine.effort,
            "iterations": fine.iterations,
            "wall_time": fine.wall_time,
            "hessians": sum(int(st.get("hessians") or 0) for st in fine.stages),
            "hessian_time": sum(float(st.get("hessian_time") or 0.0) for st in fine.stages),
        }
        if fine.ipopt_status != "Solve_Succeeded":
            mesh_change = math.nan
    wave_effort = wave.get("effort")
    cert = {
        "ipopt_solve_succeeded": sol.ipopt_status == "Solve_Succeeded",
        "tol": 1e-6,
        "constr_viol_tol": 1e-8,
        "constraint_violation": sol.constraint_violation,
        "task_satisfied_in_plain_simulation": bool(check.get("satisfied")),
        "reproduced_by_plain_simulation": check.get("reproduced"),
        "physically_possible_in_plain_simulation": check.get("physically_possible"),
        "impossible_state": check.get("impossible_state"),
        "folded_time": check.get("folded_time"),
        "straightness_difference": check.get("straightness_difference"),
        "straightness_agreement": S_AGREEMENT,
        "state_difference_in_L": check.get("state_difference"),
        "state_agreement_in_L": STATE_AGREEMENT,
        "mesh_change": mesh_change,
        "mesh_agreement": MESH_AGREEMENT,
        "mesh_doubled": doubled,
        "mesh_converged": None if mesh_change is None else bool(mesh_change < MESH_AGREEMENT),
        "reduced_hessian_min_eig": sol.reduced_hessian_min_eig,
        "at_or_below_wave": None if wave_effort is None else bool(sol.effort <= wave_effort),
        "wave_physically_possible": wave.get("physically_possible"),
        "starts": len([r for r in records if r.get("start") in START_KINDS]),
        "interrupted": interrupted,
    }
    certified = is_certified(cert)
    cert["certified"] = certified
    minima = [{"start": r["start"], "effort": r["effort"], "status": r["status"]} for r in distinct_minima(records)]
    status = rec["status"]
    if status == "optimal" and not certified:
        status = "not_certified"  # 'optimal' only when every certification check passed
    msg = (
        f"{method}: IPOPT {sol.ipopt_status} after {sol.iterations} iterations; effort {sol.effort:.6g} s "
        f"(least wave {'n/a' if wave_effort is None else f'{wave_effort:.6g}'} s); plain simulation at rtol "
        f"{VERIFY_RTOL:g}: {task.describe()} {'holds' if check.get('satisfied') else 'FAILS'}"
    )
    if check.get("satisfied") and check.get("reproduced") is False:
        msg += (
            f", but it does not reproduce the NLP's states (S differs by {check['straightness_difference']:.2g}, "
            f"states by {check['state_difference']:.2g} L; a finer --mesh resolves the arm better)"
        )
    if check.get("impossible_state"):
        msg += (
            f"; the motion is not physically possible: {check['impossible_state']} (folded for "
            f"{1e3 * check['folded_time']:.1f} ms in all; a blunter tip or more segments avoid it)"
        )
    if wave.get("physically_possible") is False:
        msg += f"; the least wave compared with is not physically possible either: {wave['impossible_state']}"
    if params.muscle.shear_viscosity > 0:
        alpha = params.muscle.shear_viscosity
        msg += f"; the arm is the damped variant (shear viscosity {alpha:g} N s/m^2), not Y05's model"
    if interrupted:
        msg += "; interrupted (Ctrl-C): the best verified start so far is kept, later starts and checks were skipped"
        if kept is not None:
            msg += f" (run again with checkpoint {kept.directory} to resume the others)"
    if status == "not_certified":
        msg += "; optimal for its NLP, but not every certification check passed (see certification)"
    if status == "acceptable":
        msg += "; stopped at IPOPT's acceptable level (tol 1e-4, constraint violation 1e-6), not optimal"
    if status == "feasible":
        msg += "; not converged: a verified feasible field whose effort bounds the optimum from above"
    return TaskResult(
        status=status,
        ipopt_status=sol.ipopt_status,
        method=method,
        task=asdict(task),
        t_grid=t_grid,
        activation=sol.activation,
        effort=sol.effort,
        wave_effort=wave_effort,
        wave_ac_a=wave.get("ac_a"),
        hold_min_straightness=check.get("hold_min_straightness"),
        kkt_error=sol.kkt_error,
        constraint_violation=sol.constraint_violation,
        mesh_change=mesh_change,
        iterations=sum(int(r.get("iterations") or 0) for r in records),
        wall_time=time.perf_counter() - t_start,
        starts=records,
        minima=minima,
        verification=check,
        certification=cert,
        size=sol.size,
        smoothing_stages=sol.stages,
        reduced_hessian_min_eig=sol.reduced_hessian_min_eig,
        message=msg,
        arm={**arm_variant(params), "force_velocity_smoothing": float(smoothing[-1])},
        shape=field_shape(t_grid, sol.activation, target_time=task.target_time),
        timing=timing,
        trajectory=traj,
    )
