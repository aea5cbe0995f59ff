"""The starts of a free-form solve on a pool of processes (``solve_task(..., workers=N)``).

Each start (IPOPT from the wave, the pulse or zero, then the plain simulation that judges its
answer) is independent of the others, and one start keeps about one core busy. On N processes
they run N at a time. Each worker builds the transcription itself from the problem's
description (:class:`StartSpec`: the task, the arm, the method, the grids, the objective and
the solve's settings), so nothing symbolic crosses a process boundary, only parameters and, back,
numbers: the solution, its record, the verifying trajectory and the check. A worker's shooting
transcription maps its Hessian's gradients on one thread (the processes share the cores; see
:attr:`~.shooting.ShootingTranscription.threads`).

The workers are :class:`~octo_casadi.sweep.pool.WorkerPool`'s: spawned, ignoring Ctrl-C, and killed
when the driver leaves the pool on Ctrl-C (or SIGTERM), so an interrupt stops at once; the starts
that had finished are kept, the ones still running are lost. Each worker sends IPOPT's iterations
back through a queue, so the driver's progress bar moves with every start.
"""

from __future__ import annotations

import queue as queue_module
from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

import numpy as np

from ..integration.interrupt import check_interrupt
from ..parameters import ArmParameters
from .task import ControlGrid, Objective, Task

__all__ = ["StartSpec", "run_starts_in_processes"]

POLL = 0.2
"""Seconds between the driver's looks at the workers (progress, finished starts, Ctrl-C)."""


@dataclass(frozen=True)
class StartSpec:
    """What a worker needs to build the transcription and solve one start (all picklable)."""

    task: Task
    params: ArmParameters
    method: str
    grid: ControlGrid
    mesh: int
    objective: Objective
    continuation: str
    solve_kw: dict[str, Any]
    """:func:`~.free_form_task.solve_start`'s keywords (smoothing, max_iter, objective_scale, ...)."""


_worker: dict[str, Any] = {}
"""In a worker process: its progress queue and the transcription it built (reused by its next start)."""


def _init_worker(progress: Any) -> None:
    _worker["queue"] = progress


def _solve_in_worker(spec: StartSpec, name: str, start_field: np.ndarray) -> tuple:
    from .free_form_task import build_transcription, solve_start

    if "transcription" not in _worker:  # a pool serves one solve_task call: one problem
        _worker["transcription"] = build_transcription(
            spec.task, spec.params, spec.method, spec.grid, spec.mesh, spec.objective, spec.continuation, threads=1
        )
    tr = _worker["transcription"]
    model = tr.model(spec.solve_kw["smoothing"][-1])
    progress = _worker.get("queue")

    def tick(k: int, f: float) -> None:
        if progress is not None:
            progress.put((name, k, f))

    return solve_start(tr, model, name, start_field, progress=tick, **spec.solve_kw)


def run_starts_in_processes(
    spec: StartSpec,
    fields: dict[str, np.ndarray],
    workers: int,
    tick,
    done: dict[str, tuple],
) -> None:
    """Solve each start of ``fields`` (name -> K x n start field) on min(workers, starts) processes.

    Each finished start's (solution, record, trajectory, check) goes into ``done`` as it arrives,
    so an interrupt keeps them; ``tick(k, f, start)`` is called for every IPOPT iteration of any start.
    A start whose worker died is recorded as ``solver_failed`` with the reason.
    """
    from ..sweep.pool import WorkerPool

    progress = get_context("spawn").Queue()

    def drain() -> None:
        while True:
            try:
                name, k, f = progress.get_nowait()
            except queue_module.Empty:
                return
            tick(k, f, name)

    try:
        with WorkerPool(min(workers, len(fields)), initializer=_init_worker, initargs=(progress,)) as pool:
            flying = {pool.submit(_solve_in_worker, spec, name, field): name for name, field in fields.items()}
            while flying:
                ready, _ = wait(flying, timeout=POLL, return_when=FIRST_COMPLETED)
                drain()
                for fut in ready:
                    name = flying.pop(fut)
                    try:
                        done[name] = fut.result()
                    except Exception as exc:  # the worker died (or raised): this start failed, the others go on
                        done[name] = (None, failed_start(name, exc), None, None)
                check_interrupt()
            drain()
    finally:
        progress.close()
        progress.join_thread()


def failed_start(name: str, exc: BaseException) -> dict[str, Any]:
    """The record of a start whose worker raised or died (``exc``), saying why."""
    why = f"its worker process raised {type(exc).__name__}: {exc}"
    if isinstance(exc, BrokenProcessPool):
        why = (
            "its worker process died (killed, e.g. by the out-of-memory killer, crashed in native code, or failed to "
            'start: a script that calls solve_task with workers > 1 must do so under `if __name__ == "__main__":`); '
            "try workers=1"
        )
    from .free_form_task import failed_record

    return failed_record(name, why)
