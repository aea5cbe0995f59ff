"""Shared problem factories and helpers for the test suite.

Expensive simulations are cached with ``functools.cache`` so that every test module
that needs, e.g., the standard reach integrates it only once per session. Cached
trajectories are shared objects: tests must not mutate them.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import casadi as ca
import numpy as np

import octo_casadi as oc

ARM_LENGTH = 0.240
"""Length of the paper's arm [m] (Y05 'Arm properties')."""


def small_params(n: int = 6, **overrides: Any) -> oc.ArmParameters:
    """The paper's arm with ``n`` segments; keyword overrides replace whole sub-dataclasses.

    Besides the ArmParameters fields (geometry, environment, muscle, drag, constraint,
    initial_shape), the shortcuts ``gravity``, ``curl_angle``, ``tip_width``,
    ``muscle_model`` and ``passive_damping`` set single fields.
    """
    geometry = overrides.pop("geometry", oc.GeometryParameters())
    geometry = geometry.replace(n_segments=n)
    if "tip_width" in overrides:
        geometry = geometry.replace(tip_width=overrides.pop("tip_width"))
    environment = overrides.pop("environment", oc.EnvironmentParameters())
    if "gravity" in overrides:
        environment = environment.replace(gravity=overrides.pop("gravity"))
    shape = overrides.pop("initial_shape", oc.InitialShapeParameters())
    if "curl_angle" in overrides:
        shape = shape.replace(curl_angle=overrides.pop("curl_angle"))
    muscle = overrides.pop("muscle", oc.MuscleParameters())
    if "muscle_model" in overrides:
        muscle = muscle.replace(model=overrides.pop("muscle_model"))
    if "passive_damping" in overrides:
        muscle = muscle.replace(nonlinear=muscle.nonlinear.replace(passive_damping=overrides.pop("passive_damping")))
    return oc.ArmParameters(geometry=geometry, environment=environment, muscle=muscle, initial_shape=shape, **overrides)


def straight_relaxed(n: int = 6, *, cylinder: bool = False, **overrides: Any) -> oc.ArmParameters:
    """A straight, relaxed arm without gravity; ``cylinder`` removes the taper (tip width = base width)."""
    if cylinder:
        overrides["tip_width"] = oc.GeometryParameters().base_width
    return small_params(n, gravity=0.0, curl_angle=0.0, **overrides)


@cache
def standard_reach(solver: str = "idas", rtol: float = 1e-6, atol: float = 1e-8, muscle_model: str = "nonlinear"):
    """The paper's standard reach (20 segments, 1.5 s, ac_a 0.625, ac_t 1 s), cached."""
    params = oc.ArmParameters(muscle=oc.MuscleParameters(model=muscle_model))
    return oc.simulate(params, oc.TravellingWave(), oc.SolverOptions(solver=solver, rtol=rtol, atol=atol))


@cache
def small_reach(solver: str = "idas", rtol: float = 1e-6, atol: float = 1e-8, n: int = 8):
    """A reach of a small arm (n segments, 1 s, outputs every 20 ms), cached."""
    opts = oc.SolverOptions(solver=solver, rtol=rtol, atol=atol, duration=1.0, output_step=0.02)
    return oc.simulate(small_params(n), oc.TravellingWave(), opts)


@cache
def quick_reach(ac_t: float = 0.3, duration: float = 0.5) -> oc.Trajectory:
    """A 6-segment reach whose fast wave (ac_t [s]) straightens the arm within its short run
    (duration [s]): the saved run of the command, figure and viewer tests."""
    return oc.simulate(
        oc.ArmParameters(geometry=oc.GeometryParameters(n_segments=6)),
        oc.TravellingWave(ac_t=ac_t),
        oc.SolverOptions(duration=duration),
    )


def mirror_y(points: np.ndarray) -> np.ndarray:
    """Reflect positions or velocities (..., 2) about the x axis (y -> -y)."""
    out = np.array(points, dtype=float, copy=True)
    out[..., 1] *= -1.0
    return out


def state_matrix(traj: oc.Trajectory) -> np.ndarray:
    """States x = (q, v) of a trajectory at every output time, shape (T, 8n) (model layout)."""
    pts = traj.points[:, 2:]  # drop the clamped base pair
    vel = np.empty_like(traj.points)
    vel[:, 0::2] = traj.ventral_velocity
    vel[:, 1::2] = traj.dorsal_velocity
    T = len(traj.t)
    return np.concatenate([pts.reshape(T, -1), vel[:, 2:].reshape(T, -1)], axis=1)


def energies(model: oc.ArmModel, traj: oc.Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kinetic, gravitational and elastic energy [J] at every output time of a trajectory."""
    X = state_matrix(traj)
    nq = model.n_q
    out = model.function("energy").map(len(traj.t))(X[:, :nq].T, X[:, nq:].T)
    return tuple(np.asarray(o).ravel() for o in out)  # type: ignore[return-value]


def as_array(value: Any) -> np.ndarray:
    """A CasADi DM/SX-constant/float as a flat NumPy array."""
    return np.asarray(ca.DM(value)).ravel()


def max_dist(a: np.ndarray, b: np.ndarray) -> float:
    """Largest Euclidean distance between corresponding points of (..., 2) arrays [m]."""
    return float(np.max(np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)))


def random_state(model: oc.ArmModel, rng: np.random.Generator, dq: float = 1e-3, dv: float = 0.1):
    """A random (not necessarily consistent) state near the model's initial posture."""
    q = model.q0 + dq * rng.standard_normal(model.n_q)
    v = dv * rng.standard_normal(model.n_q)
    return q, v


F_A_AT_RELAXED = (1.0 - (0.2 / 0.6) ** 2) ** 2
"""F_a(0.8) of the quartic bump with zeros at 0.4 and 1.6 l0, (8/9)^2 [-]."""


@cache
def ci_reach() -> oc.Trajectory:
    """A CI-sized standard reach: 8 segments, ac_t 0.5 s, 0.8 s simulated."""
    return oc.simulate(small_params(8), oc.TravellingWave(ac_t=0.5), oc.SolverOptions(duration=0.8))
