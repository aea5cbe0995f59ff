"""Calibration of the nonlinear passive curve by Y05's T_passive procedure, run in reverse.

Y05 (section 'Linear muscle model') chose the linear model's passive stiffness T_passive = 2,000
N/m^2 by running both muscle models without activation and changing T_passive "until the shape
changes of the arm in the linear case matched those of the nonlinear case". The nonlinear curves are
unpublished, so we run the procedure the other way: with no activation, from the initial posture,
find the passive curve's scale (``muscle.nonlinear.passive_scale``, and optionally one shape
parameter) whose shape changes match those of the linear arm with T_passive = 2,000 N/m^2.

Shape distance (our choice): the root mean square, over the output times and the n + 1 centre-line
nodes, of the distance between corresponding nodes of the two runs, in units of the arm length L:

    D = sqrt( mean_t mean_i |c_i(t) - c_i^ref(t)|^2 ) / L.

The base is clamped, so positions are shape. The fit minimises D over log(scale) (the residual
vector is (c - c^ref) / L). The scale is found by a scan of log(scale) over its bounds and Brent's
method in the best bracket; with a shape field, :func:`scipy.optimize.least_squares` then fits both
from there. Two measures of how sharply D picks the scale are reported: the least-squares standard error,
SE(scale) = scale sqrt(sigma^2 / J^T J) with J = dr/dlog(scale) at the fit and sigma^2 = |r|^2 / (m - k) over
the m residuals and k fitted parameters, and the interval of scales whose D stays within ``tolerance``
(relative) of the best. The SE would be a standard error for independent random residuals of one variance;
these are a deterministic, correlated misfit, so it is the scale change that raises D by a factor
sqrt(1 + 1/(m - k)) in the linearised fit, shrinking as 1/sqrt(m) on a finer output grid: not an uncertainty
of the scale (docs/model.md, 'What the standard error is').
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares, minimize_scalar

from .model.activation import TravellingWave
from .parameters import ArmParameters, ParameterError, SolverOptions
from .simulate import simulate
from .trajectory import Trajectory

__all__ = ["PassiveCalibration", "calibrate_passive", "passive_run", "shape_distance", "with_passive"]


def shape_distance(trajectory: Trajectory, reference: Trajectory) -> float:
    """RMS distance between the two runs' centre-line nodes over all output times [L] (see the module)."""
    return float(np.sqrt(np.mean(_residual(trajectory, reference) ** 2)))


def _residual(trajectory: Trajectory, reference: Trajectory) -> np.ndarray:
    if trajectory.centreline.shape != reference.centreline.shape:
        raise ValueError(
            f"shape distance needs runs on the same arm and output grid: {trajectory.centreline.shape} against "
            f"{reference.centreline.shape} (times, nodes, 2)"
        )
    c = reference.centreline[0]
    length = float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=-1)))  # the initial centre line's length
    d = np.linalg.norm(trajectory.centreline - reference.centreline, axis=-1)
    return (d / length).ravel()


def with_passive(params: ArmParameters, scale: float, shape: tuple[str, float] | None = None) -> ArmParameters:
    """``params`` with the nonlinear muscles, ``passive_scale = scale`` and optionally one more field set."""
    changes: dict[str, Any] = {"passive_scale": float(scale)}
    if shape is not None:
        changes[shape[0]] = float(shape[1])
    nl = params.muscle.nonlinear.replace(**changes)
    return params.replace(muscle=params.muscle.replace(model="nonlinear", nonlinear=nl))


def passive_run(params: ArmParameters, options: SolverOptions) -> Trajectory:
    """The unactivated arm (ac_a = 0) from its initial posture; raises RuntimeError if the run fails."""
    traj = simulate(params, TravellingWave(ac_a=0.0), options)
    if traj.status != "success":
        raise RuntimeError(f"passive run failed ({traj.message}); try a shorter horizon or tighter tolerances")
    return traj


@dataclass(frozen=True)
class PassiveCalibration:
    """Result of :func:`calibrate_passive`."""

    scale: float
    """Fitted ``passive_scale`` [-]."""
    distance: float
    """Shape distance D at the fit [L] (the residual)."""
    distance_at_default: float | None
    """D at ``passive_scale = 1`` (today's curve) [L], for comparison (None if that run failed)."""
    standard_error: float
    """Least-squares standard error of the scale [-]: the curvature of D at the fit, not an uncertainty (the
    residuals are a correlated misfit, not independent noise; see the module)."""
    interval: tuple[float, float]
    """Scales whose D is within ``tolerance`` of the best (relative) [-]."""
    tolerance: float
    shape: tuple[str, float] | None = None
    """The shape field and its fitted value, when fitted too."""
    shape_standard_error: float | None = None
    correlation: float | None = None
    """Correlation of log(scale) and the shape parameter in the fit (near +/-1: the data cannot separate them)."""
    evaluations: int = 0
    failed_candidates: int = 0
    """Runs that failed: fit candidates (counted as a distance of 10 L) and profile or default runs (left out)."""
    profile: list[tuple[float, float]] = field(default_factory=list)
    """(scale, D) pairs evaluated for the interval."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "scale": self.scale,
            "distance": self.distance,
            "distance_at_default": self.distance_at_default,
            "standard_error": self.standard_error,
            "interval": list(self.interval),
            "tolerance": self.tolerance,
            "shape": list(self.shape) if self.shape else None,
            "shape_standard_error": self.shape_standard_error,
            "correlation": self.correlation,
            "evaluations": self.evaluations,
            "failed_candidates": self.failed_candidates,
            "profile": [list(p) for p in self.profile],
        }


def calibrate_passive(
    reference: Trajectory,
    params: ArmParameters,
    options: SolverOptions,
    *,
    bounds: tuple[float, float] = (1e-3, 1e2),
    shape: tuple[str, float, float, float] | None = None,
    tolerance: float = 0.1,
) -> PassiveCalibration:
    """Fit ``passive_scale`` (and optionally one shape field) so that the unactivated nonlinear arm's
    shape changes match ``reference`` (the module docstring gives the measure).

    Parameters
    ----------
    reference : the run to match (Y05's procedure: the linear arm, T_passive = 2,000 N/m^2, ac_a = 0),
        on the same arm size and output grid as ``options`` gives.
    params : the arm whose nonlinear passive curve is fitted (its curve choice is kept).
    options : solver options of every candidate run (duration and output step as the reference's).
    bounds : the scale's search range [-], scanned in log(scale); a candidate whose run fails counts as
        a distance of 10 L (``failed_candidates`` says how many did).
    shape : (field, initial, low, high) to fit one more ``NonlinearMuscleParameters`` field too
        (e.g. ('passive_exponent', 3, 2, 6)); None fits the scale only.
    tolerance : relative rise of D that bounds the reported interval [-].
    """
    lo, hi = bounds
    if not 0 < lo < hi:
        raise ParameterError(f"calibrate_passive: bounds = {bounds} is not allowed: use 0 < bounds[0] < bounds[1]")
    count = {"n": 0, "failed": 0}

    def residual(x: np.ndarray) -> np.ndarray:
        count["n"] += 1
        extra = (shape[0], float(x[1])) if shape is not None else None
        try:
            return _residual(passive_run(with_passive(params, math.exp(x[0]), extra), options), reference)
        except RuntimeError:  # a candidate the integrator cannot follow is a poor match, not the end of the fit
            count["failed"] += 1
            return np.full(reference.centreline.shape[0] * reference.centreline.shape[1], 10.0)

    # the scale first, alone: a coarse scan of log(scale), then Brent's method in the best bracket (robust to
    # the integration error's noise in D, which misleads a finite-difference gradient)
    grid = np.linspace(math.log(lo), math.log(hi), 9)
    scan = [float(np.sqrt(np.mean(residual(np.array([u, shape[1]] if shape else [u])) ** 2))) for u in grid]
    k = int(np.argmin(scan))
    bracket = (grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)])
    brent = minimize_scalar(
        lambda u: float(np.mean(residual(np.array([u, shape[1]] if shape else [u])) ** 2)),
        bounds=bracket,
        method="bounded",
        options={"xatol": 0.005},
    )
    x0 = [float(brent.x)] + ([shape[1]] if shape else [])
    lb = [math.log(lo)] + ([shape[2]] if shape else [])
    ub = [math.log(hi)] + ([shape[3]] if shape else [])
    if shape:
        fit = least_squares(residual, x0, bounds=(lb, ub), diff_step=0.02, xtol=1e-3, ftol=1e-6)
        x, fun, jac = fit.x, fit.fun, fit.jac
    else:
        x = np.array(x0)
        fun = residual(x)
        h = 0.02  # central difference in log(scale), well above the integration noise
        jac = ((residual(x + h) - residual(x - h)) / (2 * h))[:, None]
    m, k = fun.size, len(x0)
    sigma2 = float(fun @ fun) / max(m - k, 1)
    cov = sigma2 * np.linalg.pinv(jac.T @ jac)
    scale = math.exp(float(x[0]))
    best = float(np.sqrt(np.mean(fun**2)))
    fitted_shape = (shape[0], float(x[1])) if shape else None

    # the profile of D around the fit: the interval where it stays within tolerance of the best
    def distance(s: float) -> float | None:
        """D at scale s, or None if that run fails (counted; the fit's other results are kept)."""
        count["n"] += 1
        try:
            return shape_distance(passive_run(with_passive(params, s, fitted_shape), options), reference)
        except RuntimeError:
            count["failed"] += 1
            return None

    profile: list[tuple[float, float]] = []
    for factor in np.exp(np.linspace(-0.8, 0.8, 7)):
        s = scale * float(factor)
        if lo <= s <= hi and (d := distance(s)) is not None:
            profile.append((s, d))
    profile.sort()
    # no profile run succeeded: no interval to report
    interval = _interval(profile, scale, (1.0 + tolerance) * best) if profile else (math.nan, math.nan)
    default = distance(1.0)
    corr = None
    shape_se = None
    if shape:
        shape_se = float(math.sqrt(max(cov[1, 1], 0.0)))
        corr = float(cov[0, 1] / math.sqrt(max(cov[0, 0] * cov[1, 1], 1e-300)))
    return PassiveCalibration(
        scale=scale,
        distance=best,
        distance_at_default=default,
        standard_error=scale * math.sqrt(max(cov[0, 0], 0.0)),
        interval=interval,
        tolerance=tolerance,
        shape=fitted_shape,
        shape_standard_error=shape_se,
        correlation=corr,
        evaluations=count["n"],
        failed_candidates=count["failed"],
        profile=profile,
    )


def _interval(profile: list[tuple[float, float]], centre: float, target: float) -> tuple[float, float]:
    """Where D crosses ``target`` on either side of ``centre``, by linear interpolation in log(scale); the end
    of the profile where it does not cross."""
    s = np.log([p[0] for p in profile])
    d = np.array([p[1] for p in profile])
    c = math.log(centre)
    ends = []
    for side in (-1, 1):
        order = np.argsort(side * (s - c))
        xs, ds = s[order], d[order]
        keep = side * (xs - c) >= 0
        xs, ds = np.concatenate([[c], xs[keep]]), np.concatenate([[min(d.min(), target)], ds[keep]])
        above = np.flatnonzero(ds > target)
        if above.size == 0:
            ends.append(math.exp(xs[-1]))
            continue
        k = int(above[0])
        x1, x2, d1, d2 = xs[k - 1], xs[k], ds[k - 1], ds[k]
        ends.append(math.exp(x1 + (target - d1) / (d2 - d1) * (x2 - x1)))
    return (ends[0], ends[1])
