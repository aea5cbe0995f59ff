"""Checkpoints of a free-form solve's starts: a killed or interrupted solve resumes where it was.

A start of the 8-segment problem runs for hours (docs/optimal_control.md, "Speed"); a process
that is killed (a closed session, the out-of-memory killer, a reboot) loses what Ctrl-C would
keep. ``solve_task(checkpoint=DIR)`` keeps in ``DIR``:

- ``problem.json``: what the solve is (the task, the arm, the method, the grids, the objective,
  the smoothing stages); a directory of another problem is refused;
- ``<start>.iterate.npz``, while the start runs (single and multiple shooting): IPOPT's latest
  iterate as a field file (:func:`~.task.save_field`, so ``--start-field`` reads it too), with its
  iteration and effort, rewritten atomically after every iteration;
- ``<start>.done.pickle``, once the start has finished: its solution, record, verifying
  trajectory and check, as :func:`~.free_form_task.solve_start` returned them.

Run again with the same ``DIR``, a finished start is taken from its file, not solved again, and
an unfinished one starts from its latest iterate (IPOPT from that point's controls: the
multipliers and the barrier parameter start afresh). The record of a resumed start says so
(``resumed_from_iteration``); it still counts as its own start (the wave, the pulse, zero) for
the certification: the path it took began there. The pickles are this package's own files,
read back only from a directory the user named; they are not an exchange format.
"""

from __future__ import annotations

import hashlib
import json
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write, json_clean
from ..parameters import ParameterError
from .task import load_field, save_field

__all__ = ["StartCheckpoints"]


class StartCheckpoints:
    """The checkpoint directory of one free-form solve (``problem``: what identifies the solve)."""

    def __init__(self, directory: str | Path, problem: dict[str, Any]) -> None:
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise ParameterError(f"checkpoint = {str(directory)!r} is a file: give a directory")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ParameterError(f"checkpoint = {str(directory)!r} cannot be made: {exc.strerror}") from None
        body = json.dumps(json_clean(problem), indent=1, sort_keys=True)
        self.fingerprint = hashlib.sha256(body.encode()).hexdigest()[:16]
        path = self.directory / "problem.json"
        if path.exists():
            try:
                kept = json.loads(path.read_text()).get("fingerprint")
            except (OSError, ValueError):
                kept = None
            if kept != self.fingerprint:
                raise ParameterError(
                    f"checkpoint = {str(directory)!r} holds another problem's starts ({path} differs): "
                    "give a new directory, or remove that one to start afresh"
                )
        else:
            text = json.dumps({"fingerprint": self.fingerprint, "problem": json.loads(body)}, indent=1)
            atomic_write(path, lambda tmp: Path(tmp).write_text(text))

    def iterate_path(self, start: str) -> Path:
        return self.directory / f"{start}.iterate.npz"

    def done_path(self, start: str) -> Path:
        return self.directory / f"{start}.done.pickle"

    def iterate_writer(self, start: str, t_grid: np.ndarray) -> Callable[[np.ndarray, int, float], None]:
        """(field K x n, iteration, effort [s]) -> writes ``<start>.iterate.npz`` atomically."""
        path = self.iterate_path(start)

        def write(a: np.ndarray, iteration: int, effort: float) -> None:
            # IPOPT relaxes the bounds by 1e-8: an iterate may lie that far outside [0, 1]
            field = np.clip(np.asarray(a, dtype=float), 0.0, 1.0)
            meta = {"start": start, "iteration": int(iteration), "effort": float(effort), "problem": self.fingerprint}
            save_field(path, t_grid, field, metadata=meta)

        return write

    def latest_iterate(self, start: str) -> tuple[np.ndarray, int] | None:
        """(field, iteration) of ``start``'s latest kept iterate, or None."""
        path = self.iterate_path(start)
        if not path.is_file():
            return None
        _, a = load_field(path)
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["metadata"])) if "metadata" in data.files else {}
        return a, int(meta.get("iteration", 0))

    def save_done(self, start: str, outcome: tuple) -> None:
        body = pickle.dumps(outcome)
        atomic_write(self.done_path(start), lambda tmp: Path(tmp).write_bytes(body))

    def finished(self, start: str) -> tuple | None:
        """What ``start`` returned when it finished, or None (also for an unreadable file)."""
        path = self.done_path(start)
        if not path.is_file():
            return None
        try:
            return pickle.loads(path.read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
            return None
