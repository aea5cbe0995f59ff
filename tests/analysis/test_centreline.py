"""Curvature of the centre line (octo_casadi.analysis.centreline) on curves of known curvature."""

from __future__ import annotations

import numpy as np
import pytest

from octo_casadi.analysis import (
    arc_length,
    curvature,
    curvature_arc_length,
)


def circle_points(radius: float, n: int, span: float = 1.5 * np.pi, *, clockwise: bool = False, phase: float = 0.3):
    """n+1 points on a circle of ``radius``, equally spaced over ``span`` radians, shifted off the origin."""
    a = phase + np.linspace(0.0, span, n + 1) * (-1.0 if clockwise else 1.0)
    return np.stack([0.07 + radius * np.cos(a), -0.02 + radius * np.sin(a)], axis=-1)


@pytest.mark.parametrize("radius", [0.01, 0.05, 0.3])
@pytest.mark.parametrize("n", [12, 40])
def test_curvature_of_a_circle_is_one_over_its_radius(radius: float, n: int) -> None:
    span = 1.5 * np.pi
    dtheta = span / n
    pts = circle_points(radius, n, span)
    exact = (dtheta / 2) / np.sin(dtheta / 2)  # the documented second-order factor, 1 + dtheta^2 / 24
    for where, count in (("nodes", n - 1), ("segments", n)):
        k = curvature(pts, where)
        inner = k if where == "nodes" else k[1:-1]  # the end segments carry half a turn only
        assert k.shape == (count,)
        np.testing.assert_allclose(inner * radius, exact, rtol=1e-12)
        assert abs(inner[0] * radius - 1.0) < dtheta**2 / 20
    # clockwise: the same magnitude, the other sign
    np.testing.assert_allclose(curvature(circle_points(radius, n, span, clockwise=True)) * radius, -exact, rtol=1e-12)


def test_curvature_integrates_to_the_total_turning() -> None:
    rng = np.random.default_rng(3)
    pts = np.cumsum(
        rng.uniform(0.005, 0.02, (30, 1))
        * np.stack([np.cos(np.cumsum(rng.normal(0, 0.3, 30))), np.sin(np.cumsum(rng.normal(0, 0.3, 30)))], -1),
        axis=0,
    )
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    d = np.diff(pts, axis=0)
    total = np.sum(np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0]))))
    k_nodes, k_segs = curvature(pts, "nodes"), curvature(pts, "segments")
    assert np.sum(k_nodes * 0.5 * (seg[:-1] + seg[1:])) == pytest.approx(total, rel=1e-12)
    assert np.sum(k_segs * seg) == pytest.approx(total, rel=1e-12)
    s = arc_length(pts)
    assert s[0] == 0.0 and s[-1] == pytest.approx(seg.sum())
    np.testing.assert_allclose(curvature_arc_length(pts, "segments"), 0.5 * (s[1:] + s[:-1]))
