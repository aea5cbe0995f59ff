"""Collocation on a fine mesh reached by continuation over coarser meshes.

A fine mesh is never started cold: the coarsest mesh of :func:`refinement_path` is solved from a
simulated start, and each finer one from the previous optimum (:mod:`.warm_start`).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..model.arm import ArmModel
from ..parameters import ArmParameters
from .collocation import CollocationSolution, CollocationTranscription
from .task import ControlGrid, Objective, Task
from .warm_start import WARM_IPOPT_OPTIONS

__all__ = ["MeshContinuation", "refinement_path"]


def refinement_path(mesh: int, coarsest: int = 3) -> tuple[int, ...]:
    """The meshes of a continuation ending at ``mesh``: halved while even and not below ``coarsest``
    (12 -> (3, 6, 12), 8 -> (4, 8), 3 -> (3,))."""
    path = [mesh]
    while path[-1] % 2 == 0 and path[-1] // 2 >= coarsest:
        path.append(path[-1] // 2)
    return tuple(reversed(path))


class MeshContinuation:
    """Collocation on a fine mesh reached by continuation over meshes (:func:`refinement_path`).

    The coarsest mesh is solved from a simulated start field with the smoothing continuation;
    each finer mesh starts from the previous optimum's primal-dual point interpolated onto it
    (:meth:`CollocationTranscription.warm_start_from`) and is solved with the exact model only.
    A fine mesh is never started cold: measured on the 4-segment arm, a cold start at 8 mesh
    intervals per control interval ends in IPOPT's restoration (docs/optimal_control.md).
    Same interface as :class:`CollocationTranscription` for :func:`.free_form_task.solve_task`.
    """

    method = "collocation"

    def __init__(
        self,
        task: Task,
        params: ArmParameters,
        *,
        objective: Objective | None = None,
        grid: ControlGrid | None = None,
        mesh: int = 12,
        degree: int = 3,
        coarsest: int = 3,
        constraints: str = "mixed",
    ) -> None:
        self.task, self.params, self.objective, self.grid, self.degree = task, params, objective, grid, degree
        self.constraints = constraints
        self.meshes = refinement_path(mesh, coarsest)
        first = CollocationTranscription(
            task, params, objective=objective, grid=grid, mesh=self.meshes[0], degree=degree, constraints=constraints
        )
        self.levels = [first] + [
            CollocationTranscription(
                task,
                params,
                objective=objective,
                grid=grid,
                mesh=m,
                degree=degree,
                models=first.built_models,
                constraints=constraints,
            )
            for m in self.meshes[1:]
        ]
        self.final = self.levels[-1]
        self.mesh, self.t_grid, self.h = self.final.mesh, self.final.t_grid, self.final.h

    def model(self, smoothing: float) -> ArmModel:
        return self.final.model(smoothing)

    def solve(
        self, start_field: np.ndarray, *, smoothing: tuple[float, ...] = (0.05, 0.0), reduced_hessian: bool = True, **kw
    ) -> CollocationSolution:
        """The continuation; the result is the finest mesh's, with every level's stages (key ``mesh``)."""
        start = time.perf_counter()
        stages: list[dict[str, Any]] = []
        iterations = 0
        sol: CollocationSolution | None = None
        prev: CollocationTranscription | None = None
        for level in self.levels:
            last = level is self.final
            if sol is None:
                sol = level.solve(start_field, smoothing=smoothing, reduced_hessian=reduced_hessian and last, **kw)
            else:
                assert prev is not None
                warm = level.warm_start_from(prev, sol)
                sol = level.solve(
                    None,
                    smoothing=(smoothing[-1],),
                    warm=warm,
                    reduced_hessian=reduced_hessian and last,
                    ipopt_options=WARM_IPOPT_OPTIONS,
                    **kw,
                )
            stages += [{**st, "mesh": level.mesh} for st in sol.stages]
            iterations += sol.iterations
            prev = level
        assert sol is not None
        sol.stages, sol.iterations, sol.wall_time = stages, iterations, time.perf_counter() - start
        return sol

    def doubled(self, sol: CollocationSolution, **kw) -> CollocationSolution:
        """The same problem on twice the final mesh, warm-started from ``sol`` (the mesh check)."""
        finer = CollocationTranscription(
            self.task,
            self.params,
            objective=self.objective,
            grid=self.grid,
            mesh=2 * self.mesh,
            degree=self.degree,
            models=self.final.built_models,
            constraints=self.constraints,
        )
        warm = finer.warm_start_from(self.final, sol)
        kw.setdefault("smoothing", (0.0,))
        return finer.solve(None, warm=warm, reduced_hessian=False, ipopt_options=WARM_IPOPT_OPTIONS, **kw)
