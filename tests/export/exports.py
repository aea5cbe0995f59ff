"""The CI-sized arm the export tests share, and their helpers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import codegen

N = 6
ARM = oc.ArmParameters().replace(geometry=oc.GeometryParameters(n_segments=N))
LENGTH = ARM.geometry.length
TIGHT = oc.SolverOptions(rtol=1e-10, atol=1e-12)
"""The standard reach (1.5 s) at tight tolerances: two evaluation orders then differ at the 1e-9 L level."""
COMPILER = codegen.find_compiler()
needs_compiler = pytest.mark.skipif(COMPILER is None, reason="needs a C compiler")


def max_distance(a: oc.Trajectory, b: oc.Trajectory) -> float:
    assert a.points.shape == b.points.shape
    return float(np.max(np.linalg.norm(a.points - b.points, axis=-1)))


def random_inputs(fn: ca.Function, rng: np.random.Generator, q0: np.ndarray) -> dict[str, np.ndarray]:
    """Random but physical arguments: postures near q0, arm-like speeds, p within the allowed ranges."""
    args = {}
    for i, name in enumerate(fn.name_in()):
        shape = fn.size_in(i)
        if name == "t":
            val = rng.uniform(0.0, 1.5, shape)
        elif name == "q":
            val = (q0 + 2e-3 * rng.standard_normal(q0.size)).reshape(shape)
        elif name == "x":
            val = np.concatenate([q0 + 2e-3 * rng.standard_normal(q0.size), 0.3 * rng.standard_normal(q0.size)])
        elif name == "p":
            val = np.array([rng.uniform(0.2, 1.0), rng.uniform(0.5, 1.5)])[: shape[0]].reshape(shape)
        elif name in ("a", "u"):
            val = rng.uniform(0.0, 1.0, shape)
        else:  # v [m/s], z [N/m]
            val = 0.3 * rng.standard_normal(shape)
        args[name] = val
    return args


def assert_close(actual, expected, rel: float, what: str) -> None:
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = max(np.max(np.abs(expected)), 1e-300) if expected.size else 1.0
    np.testing.assert_allclose(actual, expected, rtol=rel, atol=rel * scale, err_msg=what)
