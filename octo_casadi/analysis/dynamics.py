"""Quantities that need the model: drag forces and their work, energies, external and shear-viscosity
work, muscle lengths.

The model is rebuilt from the trajectory's metadata (``metadata['params']``, the parameters it
was simulated with) by :func:`arm_model`, and its CasADi functions (``ArmModel.function``:
'drag', 'energy', 'muscles') are evaluated at every output time. Time integrals are trapezoid
sums over the output times: O(dt^2) accurate, so they need an output step that resolves the
motion (the default 10 ms does: halving it changes the standard reach's drag work by 0.02%).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.arm import ArmModel, build_arm_model
from ..parameters import ArmParameters, parameters_from_dict
from ..trajectory import Trajectory
from .errors import AnalysisError

__all__ = [
    "MUSCLE_GROUPS",
    "DragWork",
    "ExternalWork",
    "MuscleLengths",
    "ShearWork",
    "arm_model",
    "drag_work",
    "external_work",
    "mechanical_energy",
    "model_for",
    "muscle_lengths",
    "shear_work",
    "state_arrays",
]


def arm_model(trajectory: Trajectory) -> ArmModel:
    """The symbolic model a trajectory was simulated with, rebuilt from its metadata."""
    params = trajectory.metadata.get("params")
    if not isinstance(params, dict):
        raise AnalysisError(
            "the trajectory's metadata has no 'params': drag, energy and muscle measures need the parameters "
            "it was simulated with (pass model= to give them)"
        )
    return build_arm_model(parameters_from_dict(ArmParameters, params, "params"))


def model_for(trajectory: Trajectory, model: ArmModel | None) -> ArmModel:
    """``model`` if given (checked to match the trajectory's segments), else the model its metadata describes."""
    model = model if model is not None else arm_model(trajectory)
    if model.n_segments != trajectory.n_segments:
        raise AnalysisError(
            f"the model has {model.n_segments} segments but the trajectory {trajectory.n_segments}: "
            "use the model the trajectory was simulated with"
        )
    return model


def state_arrays(trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Free positions q and velocities v at every output time, each (T, 4n), in the model's order."""
    T = len(trajectory.t)
    q = trajectory.points[:, 2:].reshape(T, -1)
    vel = np.empty_like(trajectory.points)
    vel[:, 0::2] = trajectory.ventral_velocity
    vel[:, 1::2] = trajectory.dorsal_velocity
    return q, vel[:, 2:].reshape(T, -1)


def _cumulative(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cumulative trapezoid integral of y (T, ...) over the output times t from t[0]; zeros for one frame."""
    from scipy.integrate import cumulative_trapezoid  # scipy's import is slow: only where used

    return cumulative_trapezoid(y, t, axis=0, initial=0.0) if len(t) > 1 else np.zeros(np.shape(y))


def _evaluate(model: ArmModel, name: str, *args: np.ndarray) -> list[np.ndarray]:
    """Evaluate a model function at every output time: inputs (T, k), outputs (T, m)."""
    T = args[0].shape[0]
    out = model.function(name).map(T)(*[a.T for a in args])
    out = out if isinstance(out, (list, tuple)) else [out]
    return [np.asarray(o).T for o in out]


@dataclass(frozen=True)
class DragWork:
    """Drag forces split into their perpendicular and tangential parts (Y05 Eqs. 6-7) over a run.

    Work and power are signed: drag only dissipates, so they are <= 0 (negative = energy taken
    from the arm); ``dissipated_*`` are their magnitudes. Forces are those on the free masses
    (the clamped base pair's share does no work and is left out).

    Attributes
    ----------
    t : output times (T,) [s].
    force_perpendicular, force_tangential : drag on the free coordinates (T, 4n) [N].
    power_perpendicular, power_tangential : sum of F . v over the masses (T,) [W].
    work_perpendicular, work_tangential : cumulative work from t[0] (T,) [J] (trapezoid over t).
    """

    t: np.ndarray
    force_perpendicular: np.ndarray
    force_tangential: np.ndarray
    power_perpendicular: np.ndarray
    power_tangential: np.ndarray
    work_perpendicular: np.ndarray
    work_tangential: np.ndarray

    @property
    def total_perpendicular(self) -> float:
        """Work of the perpendicular drag over the whole run [J] (negative)."""
        return float(self.work_perpendicular[-1])

    @property
    def total_tangential(self) -> float:
        """Work of the tangential drag over the whole run [J] (negative)."""
        return float(self.work_tangential[-1])

    @property
    def dissipated_perpendicular(self) -> float:
        """Energy the perpendicular drag dissipates over the run [J] (>= 0)."""
        return -self.total_perpendicular

    @property
    def dissipated_tangential(self) -> float:
        """Energy the tangential drag dissipates over the run [J] (>= 0)."""
        return -self.total_tangential

    def force_integral(self, part: str) -> float:
        """Time integral of the summed drag force magnitudes, sum over masses of |F_k|, over the run [N s].

        ``part``: 'perpendicular' or 'tangential' (Y05: 'the total tangential and perpendicular drag
        forces integrated over the entire simulated reaching movement ... have almost the same magnitude').
        """
        if part not in ("perpendicular", "tangential"):
            raise AnalysisError(f"part = {part!r} is not allowed: use 'perpendicular' or 'tangential'")
        f = self.force_perpendicular if part == "perpendicular" else self.force_tangential
        mag = np.linalg.norm(f.reshape(len(self.t), -1, 2), axis=2).sum(axis=1)
        from scipy.integrate import trapezoid

        return float(trapezoid(mag, self.t)) if len(self.t) > 1 else 0.0


def drag_work(trajectory: Trajectory, model: ArmModel | None = None) -> DragWork:
    """Perpendicular and tangential drag at every output time and the work each does, ``W = int F . v dt``.

    ``model``: the :class:`ArmModel` of the run; by default rebuilt from the trajectory's metadata.
    The forces are the model's own ('drag' function of (q, v)), so they include the drag sharing
    and coefficient model the run used.
    """
    model = model_for(trajectory, model)
    q, v = state_arrays(trajectory)
    per, tan = _evaluate(model, "drag", q, v)
    p_per, p_tan = np.sum(per * v, axis=1), np.sum(tan * v, axis=1)
    t = trajectory.t
    return DragWork(t, per, tan, p_per, p_tan, _cumulative(p_per, t), _cumulative(p_tan, t))


def mechanical_energy(trajectory: Trajectory, model: ArmModel | None = None) -> dict[str, np.ndarray]:
    """Kinetic, gravitational (weight minus buoyancy) and elastic energy and their sum, each (T,) [J].

    The elastic energy is that of the muscles' passive elements (model 'energy' function). With the
    muscles passive and undamped, its change equals the drag work plus the work of an external
    perturbation (:func:`external_work`; the area constraints do no work).
    """
    model = model_for(trajectory, model)
    q, v = state_arrays(trajectory)
    kin, grav, el = (o.ravel() for o in _evaluate(model, "energy", q, v))
    return {"kinetic": kin, "gravity": grav, "elastic": el, "total": kin + grav + el}


@dataclass(frozen=True)
class ExternalWork:
    """The external perturbation's force (``params.perturbation``) over a run, its work and impulse.

    Attributes
    ----------
    t : output times (T,) [s].
    force : f_ext on the free coordinates (T, 4n) [N] (model 'external' function of (t, q, v)).
    power : sum of f_ext . v over the masses (T,) [W].
    work : cumulative work from t[0] (T,) [J] (trapezoid over t).
    impulse : cumulative impulse, the time integral of the summed force (T, 2) [N s] (x, y; trapezoid).
    """

    t: np.ndarray
    force: np.ndarray
    power: np.ndarray
    work: np.ndarray
    impulse: np.ndarray

    @property
    def total(self) -> float:
        """Work of the perturbation over the whole run [J] (a current's can have either sign)."""
        return float(self.work[-1])


def external_work(trajectory: Trajectory, model: ArmModel | None = None) -> ExternalWork:
    """The external perturbation's force at every output time, the work it does, ``W = int f_ext . v dt``,
    and its impulse ``int sum_k f_ext,k dt``.

    Trapezoid sums over the output times: the output step must resolve the perturbation's window
    (its ramps in particular), or the sums miss part of it. ``model``: as for :func:`drag_work`.
    """
    model = model_for(trajectory, model)
    q, v = state_arrays(trajectory)
    t = np.asarray(trajectory.t, dtype=float)
    f = _evaluate(model, "external", t[:, None], q, v)[0]
    power = np.sum(f * v, axis=1)
    total = np.stack([f[:, 0::2].sum(axis=1), f[:, 1::2].sum(axis=1)], axis=1)
    return ExternalWork(t, f, power, _cumulative(power, t), _cumulative(total, t))


@dataclass(frozen=True)
class ShearWork:
    """The shear viscosity's force (``params.muscle.shear_viscosity``, zero by default) over a run and its work.

    Attributes
    ----------
    t : output times (T,) [s].
    force : f_shear on the free coordinates (T, 4n) [N] (model 'shear' function of (q, v)).
    power : sum of f_shear . v over the masses (T,) [W], <= 0: the element only dissipates.
    work : cumulative work from t[0] (T,) [J] (trapezoid over t).
    """

    t: np.ndarray
    force: np.ndarray
    power: np.ndarray
    work: np.ndarray

    @property
    def dissipated(self) -> float:
        """Energy the shear viscosity dissipates over the run [J] (>= 0)."""
        return -float(self.work[-1])


def shear_work(trajectory: Trajectory, model: ArmModel | None = None) -> ShearWork:
    """The shear viscosity's force at every output time and its work ``W = int f_shear . v dt``.

    With the muscles passive and undamped and no drag, the mechanical energy changes by exactly this
    work (``tests/test_muscles.py``). ``model``: as for :func:`drag_work`.
    """
    model = model_for(trajectory, model)
    q, v = state_arrays(trajectory)
    t = np.asarray(trajectory.t, dtype=float)
    f = _evaluate(model, "shear", q, v)[0]
    power = np.sum(f * v, axis=1)
    return ShearWork(t, f, power, _cumulative(power, t))


MUSCLE_GROUPS = ("longitudinal_dorsal", "longitudinal_ventral", "longitudinal", "transverse", "all")
"""Muscle groups of :meth:`MuscleLengths.ranges`."""


@dataclass(frozen=True)
class MuscleLengths:
    """Muscle lengths over a run as fractions of l0, the length of peak active force (Y05 Eq. 10).

    ``l0 = relaxed length / muscle.relaxed_length_ratio`` (0.8: a relaxed muscle is at 0.8 l0); the
    relaxed length is the longitudinal muscles' rest length (geometry.longitudinal_length) or the
    transverse muscles' (the relaxed width, geometry.width).

    Attributes
    ----------
    t : output times (T,) [s].
    ratio : l / l0 of every muscle (T, 3n+1), ordered as :meth:`ArmLayout.muscle_names`.
    names : the muscles' names.
    groups : column slices of each group in :data:`MUSCLE_GROUPS`.
    """

    t: np.ndarray
    ratio: np.ndarray
    names: tuple[str, ...]
    groups: dict[str, slice]

    def group(self, name: str) -> np.ndarray:
        """l / l0 of one group's muscles (T, k)."""
        if name not in self.groups:
            raise AnalysisError(f"muscle group {name!r} is unknown: use one of {', '.join(self.groups)}")
        return self.ratio[:, self.groups[name]]

    def ranges(self, low: float = 5.0, high: float = 95.0, until: float | None = None) -> dict[str, dict[str, float]]:
        """Per group, the min, the ``low`` and ``high`` percentiles and the max of l / l0 over all its
        muscles and output times (keys 'min', 'p5', 'p95', 'max' for the default percentiles); only the
        output times up to ``until`` [s] if given (e.g. the bend's disappearance: the reach itself)."""
        if not 0.0 <= low < high <= 100.0:
            raise AnalysisError(f"percentiles ({low!r}, {high!r}) are out of range: use 0 <= low < high <= 100")
        rows = slice(None) if until is None else self.t <= until
        out = {}
        for name in self.groups:
            x = self.group(name)[rows]
            if x.size == 0:
                raise AnalysisError(f"until = {until!r} is before the first output time {self.t[0]:g} s")
            out[name] = {
                "min": float(x.min()),
                f"p{low:g}": float(np.percentile(x, low)),
                f"p{high:g}": float(np.percentile(x, high)),
                "max": float(x.max()),
            }
        return out


def muscle_lengths(trajectory: Trajectory, model: ArmModel | None = None) -> MuscleLengths:
    """Length of every muscle at every output time as a fraction of its l0 (see :class:`MuscleLengths`)."""
    model = model_for(trajectory, model)
    q, v = state_arrays(trajectory)
    length = _evaluate(model, "muscles", q, v, np.asarray(trajectory.activation, dtype=float))[0]
    lay = model.layout
    l0 = model.muscle_relaxed_length / model.params.muscle.relaxed_length_ratio
    groups = {
        "longitudinal_dorsal": lay.dorsal,
        "longitudinal_ventral": lay.ventral,
        "longitudinal": lay.longitudinal,
        "transverse": lay.transverse,
        "all": slice(0, lay.n_muscles),
    }
    return MuscleLengths(trajectory.t, length / l0, tuple(lay.muscle_names()), groups)
