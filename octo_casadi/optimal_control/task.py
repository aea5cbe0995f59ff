"""The free-form control problem stated apart from the method that solves it.

A :class:`Task` says what must hold (reach and hold, reach at rest, reach a target point), an
:class:`Objective` what is minimised (the effort), a :class:`ControlGrid` where the piecewise-
constant activations may switch. A transcription (``collocation``, ``multiple-shooting``,
``single-shooting``) turns the three into a nonlinear program; whichever it is, the answer is
judged the same way (:func:`verify_field`, :func:`status_of`): on a plain simulation of the
returned field, over the whole task window and beyond it.

The status rules (:func:`status_of`), the same for every method:

* ``optimal``: IPOPT ``Solve_Succeeded`` and the plain-simulation verification passed;
* ``acceptable``: IPOPT stopped at its acceptable level (the tolerances it met are named in the
  result) and the verification passed; never called optimal;
* ``feasible``: IPOPT did not converge (iteration limit, restoration failure, Ctrl-C), but a kept
  iterate passed the verification: an upper bound on the least effort, nothing more;
* ``not_verified``: IPOPT converged (Solve_Succeeded or acceptable level), but the field failed
  the plain-simulation check (e.g. a mesh too coarse for the arm's dynamics);
* ``solver_failed``: IPOPT did not converge and nothing that passes the verification was found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..parameters import ParameterError

__all__ = [
    "ControlGrid",
    "Objective",
    "Task",
    "field_effort",
    "load_field",
    "resample_segments",
    "save_field",
    "status_of",
    "task_measures",
]

TaskKind = Literal["hold", "rest", "point"]
TASK_KINDS = ("hold", "rest", "point")


def _positive(name: str, value: Any, high: float = math.inf, allow_zero: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value >= 0 if allow_zero else value > 0) and value <= high
    if not ok:
        low = "[0" if allow_zero else "(0"
        raise ParameterError(f"{name} = {value!r} is out of range: use a number in {low}, {high:g}]")
    return float(value)


@dataclass(frozen=True)
class Task:
    """What the arm must do (all times in s, lengths in m).

    kind
        ``'hold'``: straightness S >= threshold at every mesh point of [T*, T* + hold];
        ``'rest'``: S(T*) >= threshold and the kinetic energy at T* <= ``kinetic_bound`` [J];
        ``'point'``: the tip (midpoint of the last mass pair) within ``tolerance`` of
        ``target`` at every mesh point of [T*, T* + hold].
    report_extra
        The verification simulation runs on to T* + hold + report_extra, so that the result
        says what happens after the window (our choice: 0.2 s, longer than the arm's slowest
        visible settling on the 4-20 segment arms).
    """

    kind: TaskKind = "hold"
    target_time: float = 0.6
    hold: float = 0.2
    threshold: float = 0.95
    kinetic_bound: float = 1.0e-5
    target: tuple[float, float] | None = None
    tolerance: float = 0.01
    report_extra: float = 0.2

    def __post_init__(self) -> None:
        if self.kind not in TASK_KINDS:
            raise ParameterError(f"task = {self.kind!r} is not allowed: use one of {', '.join(TASK_KINDS)}")
        _positive("target_time", self.target_time, 60.0)
        _positive("hold", self.hold, 60.0, allow_zero=True)
        _positive("report_extra", self.report_extra, 60.0, allow_zero=True)
        if not (isinstance(self.threshold, (int, float)) and 0.0 < self.threshold < 1.0):
            raise ParameterError(f"threshold = {self.threshold!r} is out of range: use a number in (0, 1)")
        _positive("kinetic_bound", self.kinetic_bound, 1.0)
        _positive("tolerance", self.tolerance, 1.0)
        if self.kind == "point":
            if self.target is None or len(self.target) != 2 or not all(math.isfinite(float(c)) for c in self.target):
                raise ParameterError(
                    f"target = {self.target!r}: the point task needs a finite target (x, y) [m] "
                    "(--target-x, --target-y)"
                )
        elif self.target is not None:  # it would be ignored without a word
            raise ParameterError(f"target = {self.target!r} is for task = 'point', not {self.kind!r}: leave it None")

    @property
    def window(self) -> tuple[float, float]:
        """[T*, T* + hold] [s]: where the task must hold."""
        return self.target_time, self.target_time + self.hold

    @property
    def horizon(self) -> float:
        """End of the controlled time [s]: T* + hold."""
        return self.target_time + self.hold

    def describe(self) -> str:
        T, H = self.window
        if self.kind == "hold":
            return f"S >= {self.threshold:g} on [{T:g}, {H:g}] s"
        if self.kind == "rest":
            return f"S >= {self.threshold:g} at {T:g} s with kinetic energy <= {self.kinetic_bound:g} J"
        x, y = self.target  # type: ignore[misc]
        return f"tip within {self.tolerance:g} m of ({x:g}, {y:g}) m on [{T:g}, {H:g}] s"


@dataclass(frozen=True)
class Objective:
    """The effort, integral over [0, T* + hold] of sum_i w_i a_i^p dt [s], p = 2 ('squared') or 1 ('linear').

    ``weights`` (n,) default to 1 for every segment (our choice: every segment's activation
    counts alike; a weight proportional to the segment's muscle cross-section would measure
    metabolic cost more closely and is one argument away).
    """

    kind: Literal["squared", "linear"] = "squared"
    weights: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("squared", "linear"):
            raise ParameterError(f"objective = {self.kind!r} is not allowed: use 'squared' or 'linear'")
        if self.weights is not None and any(not (w >= 0 and math.isfinite(w)) for w in self.weights):
            raise ParameterError(f"objective weights = {self.weights!r}: use finite numbers >= 0")

    def weight_vector(self, n: int) -> np.ndarray:
        if self.weights is None:
            return np.ones(n)
        if len(self.weights) != n:
            raise ParameterError(f"objective weights have {len(self.weights)} entries: use one per segment ({n})")
        return np.asarray(self.weights, dtype=float)


@dataclass(frozen=True)
class ControlGrid:
    """Switch times of the piecewise-constant activations: K equal intervals of dt = T*/K on
    [0, T*], continued with m = ceil(hold / dt) more of the same length, so that the controls
    cover the window [T*, T* + hold] (they end at T* + m dt >= T* + hold). One length for every
    interval keeps every mesh point on the plain simulator's uniform output grid."""

    intervals: int = 4

    def __post_init__(self) -> None:
        if isinstance(self.intervals, bool) or not isinstance(self.intervals, int) or not 1 <= self.intervals <= 1000:
            raise ParameterError(f"intervals = {self.intervals!r} is out of range: use an integer in [1, 1000]")

    def times(self, task: Task) -> np.ndarray:
        """The K + m + 1 switch times t_grid [s], from 0 to T* + m dt."""
        dt = task.target_time / self.intervals
        m = int(math.ceil(task.hold / dt - 1e-9)) if task.hold > 0 else 0
        return dt * np.arange(self.intervals + m + 1)


def field_effort(t_grid: np.ndarray, a: np.ndarray, objective: Objective | None = None) -> float:
    """The effort [s] of a piecewise-constant field a (K x n) on switch times t_grid (K + 1)."""
    objective = objective or Objective()
    a = np.asarray(a, dtype=float)
    w = objective.weight_vector(a.shape[1])
    values = a**2 if objective.kind == "squared" else a
    return float(np.diff(np.asarray(t_grid, dtype=float)) @ (values @ w))


def status_of(ipopt_status: str, verified: bool) -> str:
    """The status rule shared by every transcription (module docstring).

    ``verified``: whether the returned field passed the plain-simulation check of its task.
    """
    if not verified:
        return "not_verified" if ipopt_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") else "solver_failed"
    if ipopt_status == "Solve_Succeeded":
        return "optimal"
    if ipopt_status == "Solved_To_Acceptable_Level":
        return "acceptable"
    return "feasible"


def task_measures(task: Task, model, t: np.ndarray, x: np.ndarray, *, slack: float = 0.0) -> dict[str, Any]:
    """How well states x (len(t), 8n) at times t [s] do the task; ``slack`` loosens each bound.

    Returns the window's smallest straightness (``hold_min_straightness``), the straightness
    at T* and at the last time, the kinetic energy at T*, the largest tip distance from the
    target in the window (point task), and ``satisfied``.
    """
    from .measure import straightness_function

    S_fn = straightness_function(model)
    t = np.asarray(t, dtype=float)
    S = np.asarray(S_fn.map(len(t))(x.T)).ravel()
    t0, t1 = task.window
    tol_t = 1e-9 * max(1.0, t1)
    inside = (t >= t0 - tol_t) & (t <= t1 + tol_t)
    at_T = int(np.argmin(np.abs(t - t0)))
    n_q = model.n_q
    kinetic = 0.5 * float(np.sum(model.mass * x[at_T, n_q:] ** 2))
    px, py = model.points(x[:, :n_q])
    tip = np.stack([0.5 * (px[:, -2] + px[:, -1]), 0.5 * (py[:, -2] + py[:, -1])], axis=1)
    out: dict[str, Any] = {
        "hold_min_straightness": float(S[inside].min()),
        "straightness_at_target": float(S[at_T]),
        "straightness_at_end": float(S[-1]),
        "end_time": float(t[-1]),
        "kinetic_energy_at_target": kinetic,
        "tip_at_target": tip[at_T].tolist(),
    }
    if task.kind == "hold":
        ok = out["hold_min_straightness"] >= task.threshold - slack
    elif task.kind == "rest":
        ok = out["straightness_at_target"] >= task.threshold - slack and kinetic <= task.kinetic_bound * (1 + slack)
    else:
        dist = np.linalg.norm(tip[inside] - np.asarray(task.target), axis=1)
        out["tip_max_distance"] = float(dist.max())
        ok = out["tip_max_distance"] <= task.tolerance + slack
    out["satisfied"] = bool(ok)
    return out


# ------------------------------------------------------------------------ field files
FIELD_KEYS = ("t_grid", "a")


def save_field(path, t_grid: np.ndarray, a: np.ndarray, metadata: dict[str, Any] | None = None):
    """Write a piecewise-constant field: t_grid (K + 1 switch times, s) and a (K x n), atomically."""
    import json

    from ..trajectory import atomic_write

    t_grid, a = _checked_field(np.asarray(t_grid, dtype=float), np.asarray(a, dtype=float), str(path))

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, t_grid=t_grid, a=a, metadata=np.array(json.dumps(metadata or {})))

    return atomic_write(path, write)


def _checked_field(t_grid: np.ndarray, a: np.ndarray, where: str) -> tuple[np.ndarray, np.ndarray]:
    if t_grid.ndim != 1 or t_grid.size < 2 or not np.all(np.isfinite(t_grid)) or np.any(np.diff(t_grid) <= 0):
        raise ParameterError(f"{where}: t_grid must hold K + 1 >= 2 increasing finite switch times [s]")
    if t_grid[0] != 0.0:
        raise ParameterError(f"{where}: t_grid starts at {t_grid[0]!r}: the field must start at t = 0")
    if a.ndim != 2 or a.shape[0] != t_grid.size - 1:
        raise ParameterError(
            f"{where}: a has shape {a.shape}: use (K, n) = ({t_grid.size - 1}, n_segments) for "
            f"{t_grid.size} switch times"
        )
    if not np.all(np.isfinite(a)) or a.min() < 0 or a.max() > 1:
        raise ParameterError(f"{where}: a holds values outside [0, 1]: activations must lie in [0, 1]")
    return t_grid, a


def resample_segments(a: np.ndarray, n: int) -> np.ndarray:
    """A field (K x m) carried over to n segments (K x n): each row linearly interpolated in the
    segments' relative positions along the arm, (i + 1/2) / m -> (j + 1/2) / n, held at the ends.

    Our choice, for a start only (e.g. a coarser arm's optimum as the start of a finer one's
    solve): the activation a segment needs is about that of the arm's part it covers."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] < 1:
        raise ParameterError(f"a has shape {a.shape}: a field is K x n_segments")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(f"n = {n!r} is out of range: use a whole number of segments >= 1")
    old, new = (np.arange(a.shape[1]) + 0.5) / a.shape[1], (np.arange(n) + 0.5) / n
    return np.vstack([np.interp(new, old, row) for row in a])


def load_field(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a field file written by :func:`save_field` (or any .npz with t_grid and a): (t_grid, a)."""
    import zipfile
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"activation file {str(path)!r} does not exist")
    try:
        with np.load(p, allow_pickle=False) as data:
            missing = [k for k in FIELD_KEYS if k not in data.files]
            if missing:
                raise ParameterError(
                    f"activation file {str(path)!r} lacks {', '.join(missing)}: it needs t_grid "
                    "(K + 1 switch times, s) "
                    "and a (K x n activations)"
                )
            t_grid, a = np.asarray(data["t_grid"], dtype=float), np.asarray(data["a"], dtype=float)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(f"activation file {str(path)!r} is not a readable .npz field file ({exc})") from None
    return _checked_field(t_grid, a, f"activation file {str(path)!r}")


@dataclass
class StartRecord:
    """One start of a multi-start solve: its name, outcome and effort."""

    name: str
    status: str
    ipopt_status: str
    effort: float | None
    iterations: int
    wall_time: float
    extra: dict[str, Any] = field(default_factory=dict)
