"""Linearised vibration modes of the arm at a state of a run (what sets the integrator's step size).

The ODE with the pressures eliminated (:func:`octo_casadi.build_ode`), linearised in the state
x = (q, v) at the last output time of a trajectory with every segment at one constant
activation, gives x' ~ A dx. Its complex eigenvalues lambda are the oscillatory modes:
frequency Im(lambda) / 2 pi and damping ratio -Re(lambda) / |lambda|. Lightly damped fast
modes ring wherever the motion excites them, and an accurate integrator has to follow them
(``docs/performance.md``, "Where the steps go").
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..formulation import build_ode
from ..model.activation import PiecewiseConstantActivation
from ..model.arm import ArmModel
from ..trajectory import Trajectory
from .dynamics import arm_model, state_arrays

__all__ = ["Mode", "lightly_damped_modes", "linearised_matrix"]


@dataclass(frozen=True)
class Mode:
    """One oscillatory mode of the linearised arm."""

    frequency_Hz: float
    damping_ratio: float
    largest_coordinates: tuple[str, ...]
    """The free coordinates (``ArmLayout.q_names``) with the largest position amplitude, largest first."""


def linearised_matrix(
    trajectory: Trajectory, level: float, index: int = -1, model: ArmModel | None = None
) -> np.ndarray:
    """A = d(x')/dx (8n x 8n) of the eliminated ODE at output frame ``index``, velocities set to zero
    and every segment at activation ``level``. ``model``: the run's :class:`ArmModel`; by default
    rebuilt from the trajectory's metadata."""
    model = model or arm_model(trajectory)
    n = model.n_segments
    ode = build_ode(model, PiecewiseConstantActivation([0.0], [np.full(n, level)])).dae
    jac = ca.Function("linearised_ode", [ode["x"], ode["u"]], [ca.jacobian(ode["ode"], ode["x"])])
    q = state_arrays(trajectory)[0][index]
    return np.asarray(jac(np.concatenate([q, np.zeros_like(q)]), np.full(n, level)))


def lightly_damped_modes(
    trajectory: Trajectory, level: float, *, min_frequency: float = 100.0, count: int = 6, index: int = -1
) -> list[Mode]:
    """The ``count`` least damped modes faster than ``min_frequency`` [rad/s], least damped first.

    Linearised at output frame ``index`` (default the last) with velocities zero and every segment
    at activation ``level`` [-] (see :func:`linearised_matrix`).
    """
    model = arm_model(trajectory)
    A = linearised_matrix(trajectory, level, index, model)
    values, vectors = np.linalg.eig(A)
    names = model.layout.q_names()
    n_q = len(names)
    modes = []
    for k in np.argsort(np.abs(values.real) / np.maximum(np.abs(values), 1e-300)):
        lam = values[k]
        if lam.imag <= min_frequency:
            continue
        shape = np.abs(vectors[:n_q, k])
        modes.append(
            Mode(
                frequency_Hz=float(lam.imag / (2 * np.pi)),
                damping_ratio=float(-lam.real / abs(lam)),
                largest_coordinates=tuple(names[i] for i in np.argsort(-shape)[:4]),
            )
        )
        if len(modes) == count:
            break
    return modes
