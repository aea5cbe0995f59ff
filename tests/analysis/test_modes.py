"""Linearised modes (octo_casadi.analysis.modes) against the NumPy oracle, and what damps them."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.analysis import state_arrays
from octo_casadi.analysis.modes import lightly_damped_modes, linearised_matrix
from octo_casadi.baseline import NumpyArm
from tests.problems import small_params

LEVEL = 0.625


@cache
def extended_run(shear_viscosity: float = 0.0) -> oc.Trajectory:
    params = small_params(6, muscle=oc.MuscleParameters(shear_viscosity=shear_viscosity))
    return oc.simulate(params, oc.TravellingWave(ac_t=0.4), oc.SolverOptions(duration=0.7))


def test_linearised_matrix_matches_finite_differences_of_the_oracle() -> None:
    traj = extended_run()
    A = linearised_matrix(traj, LEVEL)
    arm = NumpyArm(small_params(6))
    q = state_arrays(traj)[0][-1]
    nq = len(q)
    a = np.full(arm.n_segments, LEVEL)

    def rhs(x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[nq:], arm.acceleration(x[:nq], x[nq:], a)])

    x0 = np.concatenate([q, np.zeros(nq)])
    fd = np.empty_like(A)
    for k in range(2 * nq):
        h = 1e-7 if k < nq else 1e-5
        e = np.zeros(2 * nq)
        e[k] = h
        fd[:, k] = (rhs(x0 + e) - rhs(x0 - e)) / (2 * h)
    assert np.linalg.norm(A - fd) < 1e-5 * np.linalg.norm(A)


def test_modes_are_fast_lightly_damped_and_sorted() -> None:
    modes = lightly_damped_modes(extended_run(), LEVEL, count=4)
    assert len(modes) == 4
    assert all(m.frequency_Hz > 100.0 / (2 * np.pi) for m in modes)
    ratios = [m.damping_ratio for m in modes]
    assert ratios == sorted(ratios) and 0.0 < ratios[0] < 0.1
    # the least damped ones are lateral: pairs moving across the arm, near the tip
    assert modes[0].largest_coordinates[0].startswith("y_")
    # each is an eigenvalue lambda of the linearised matrix: f = Im(lambda) / 2 pi, zeta = -Re(lambda) / |lambda|
    lam = np.linalg.eigvals(np.asarray(linearised_matrix(extended_run(), LEVEL)))
    for m in modes:
        omega = 2 * np.pi * m.frequency_Hz
        wanted = omega * (-m.damping_ratio / np.sqrt(1 - m.damping_ratio**2) + 1j)
        assert np.min(np.abs(lam - wanted)) < 1e-6 * abs(wanted)


def test_shear_viscosity_damps_the_least_damped_modes() -> None:
    plain = lightly_damped_modes(extended_run(), LEVEL, count=3)
    sheared = lightly_damped_modes(extended_run(9.0), LEVEL, count=3)
    for a, b in zip(plain, sheared, strict=True):
        assert b.damping_ratio > a.damping_ratio


@pytest.mark.parametrize("level", [-0.1, 1.1])
def test_activation_level_outside_0_1_is_refused(level) -> None:
    with pytest.raises(oc.ParameterError, match="activation"):
        linearised_matrix(extended_run(), level)
