"""Which index is which: points, coordinates, muscles and compartments of the arm.

The ordering follows Y05 Appendix A: the position vector lists the mass pairs from base
to tip, each as (x_ventral, y_ventral, x_dorsal, y_dorsal). Point ``2 i`` is the ventral
mass of pair ``i``, point ``2 i + 1`` the dorsal one. Pair 0 (the base) is clamped, so
the state holds the coordinates of pairs 1..n only.

Muscles are ordered: the n dorsal longitudinal muscles (segment 0..n-1), the n ventral
longitudinal muscles, then the n+1 transverse muscles (pair 0..n): 3n+1 = 3 N_pairs - 2
muscles in all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ArmLayout", "COORDINATES_PER_PAIR"]

COORDINATES_PER_PAIR = 4
SIDES = ("ventral", "dorsal")


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class ArmLayout:
    """Index bookkeeping for an arm of ``n_segments`` compartments."""

    n_segments: int

    @property
    def n_pairs(self) -> int:
        return self.n_segments + 1

    @property
    def n_points(self) -> int:
        return 2 * self.n_pairs

    @property
    def n_q(self) -> int:
        """Number of free position coordinates (base pair clamped)."""
        return COORDINATES_PER_PAIR * self.n_segments

    @property
    def n_muscles(self) -> int:
        return 3 * self.n_segments + 1

    def point(self, pair: int, side: str) -> int:
        """Point index of the ``side`` ('ventral' or 'dorsal') mass of ``pair``."""
        if side not in SIDES:
            raise ValueError(f"side = {side!r} is not allowed: use 'ventral' or 'dorsal'")
        if not 0 <= pair < self.n_pairs:
            raise ValueError(f"pair = {pair} is out of range: use 0..{self.n_pairs - 1}")
        return 2 * pair + SIDES.index(side)

    def q_index(self, pair: int, side: str, coordinate: str) -> int:
        """Index into the free position vector q of a coordinate ('x' or 'y') of a mass.

        Raises for the clamped base pair, which is not part of q.
        """
        if pair == 0:
            raise ValueError("pair 0 is the clamped base: its coordinates are not states")
        if coordinate not in ("x", "y"):
            raise ValueError(f"coordinate = {coordinate!r} is not allowed: use 'x' or 'y'")
        return 2 * (self.point(pair, side) - 2) + ("x", "y").index(coordinate)

    def q_names(self) -> list[str]:
        """Names of the free position coordinates, e.g. 'x_dorsal_20'."""
        return [f"{c}_{side}_{pair}" for pair in range(1, self.n_pairs) for side in SIDES for c in ("x", "y")]

    @property
    def compartment_corners(self) -> np.ndarray:
        """Points of each compartment, counter-clockwise in the reference arm, shape (n, 4).

        Order (ventral j, ventral j+1, dorsal j+1, dorsal j), as in the shoelace sum of Y05
        Appendix A.
        """
        j = np.arange(self.n_segments)
        return _ro(np.stack([2 * j, 2 * j + 2, 2 * j + 3, 2 * j + 1], axis=1))

    @property
    def muscle_endpoints(self) -> np.ndarray:
        """Point indices (a, b) at the two ends of each muscle, shape (3n+1, 2)."""
        j = np.arange(self.n_segments)
        i = np.arange(self.n_pairs)
        dorsal = np.stack([2 * j + 1, 2 * j + 3], axis=1)
        ventral = np.stack([2 * j, 2 * j + 2], axis=1)
        transverse = np.stack([2 * i, 2 * i + 1], axis=1)
        return _ro(np.vstack([dorsal, ventral, transverse]))

    @property
    def diagonal_endpoints(self) -> np.ndarray:
        """Point indices (a, b) of the two diagonals of each compartment, shape (2n, 2).

        Rows 0..n-1: ventral j to dorsal j+1; rows n..2n-1: ventral j+1 to dorsal j (the
        shear viscosity's elements, ``MuscleParameters.shear_viscosity``).
        """
        j = np.arange(self.n_segments)
        rising = np.stack([2 * j, 2 * j + 3], axis=1)
        falling = np.stack([2 * j + 2, 2 * j + 1], axis=1)
        return _ro(np.vstack([rising, falling]))

    @property
    def longitudinal(self) -> slice:
        """Muscles that run along the arm (dorsal then ventral)."""
        return slice(0, 2 * self.n_segments)

    @property
    def dorsal(self) -> slice:
        return slice(0, self.n_segments)

    @property
    def ventral(self) -> slice:
        return slice(self.n_segments, 2 * self.n_segments)

    @property
    def transverse(self) -> slice:
        return slice(2 * self.n_segments, self.n_muscles)

    def muscle_names(self) -> list[str]:
        n = self.n_segments
        return (
            [f"longitudinal_dorsal_{j}" for j in range(n)]
            + [f"longitudinal_ventral_{j}" for j in range(n)]
            + [f"transverse_{i}" for i in range(n + 1)]
        )

    @property
    def activation_map(self) -> np.ndarray:
        """Matrix from segment activations (n,) to muscle activations (3n+1,).

        All muscles of a segment are equally activated (Y05 'Choosing the activation
        function'). A transverse muscle between two segments takes the mean of their
        activations (our choice: it is half in each); the base and tip ones take their
        only segment's.
        """
        n = self.n_segments
        m = np.zeros((self.n_muscles, n))
        m[np.arange(n), np.arange(n)] = 1.0
        m[n + np.arange(n), np.arange(n)] = 1.0
        t0 = 2 * n
        m[t0, 0] = 1.0
        m[t0 + n, n - 1] = 1.0
        for i in range(1, n):
            m[t0 + i, i - 1] = 0.5
            m[t0 + i, i] = 0.5
        return _ro(m)
