"""Checkpoints of a free-form solve's starts: a killed or interrupted solve resumes where it was.

A start of the 8-segment problem runs for hours (docs/optimal_control.md, "Speed"); a process
that is killed (a closed session, the out-of-memory killer, a reboot) loses what Ctrl-C would
keep. ``solve_task(checkpoint=DIR)`` keeps in ``DIR``:

- ``problem.json``: what the solve is (the task, the arm, the method, the grids, the objective,
  the smoothing stages); a directory of another problem is refused;
- ``<start>.iterate.npz``, while the start runs (single and multiple shooting; not collocation): IPOPT's latest
  iterate as a field file (``t_grid`` and ``a``, so ``--start-field`` reads it too), with its
  iteration, effort and stage and (single shooting) its multipliers, rewritten atomically after
  every iteration;
- ``<start>.done.pickle``, once the start has finished (a given start's name carries a digest
  of its field: ``file-<digest>``): its solution, record, verifying
  trajectory and check, as :func:`~.free_form_task.solve_start` returned them.

Run again with the same ``DIR``, a finished start is taken from its file, not solved again, and
an unfinished one starts from its latest iterate: with single shooting warm, from that iterate's
controls and multipliers in its own smoothing stage, at the barrier parameter its bound multipliers
give (:func:`barrier_estimate`); with multiple shooting from the controls alone. Collocation keeps
its finished starts only.
The record of a resumed start says so
(``resumed_from_iteration``); it still counts as its own start (the wave, the pulse, zero) for
the certification: the path it took began there. The pickles are this package's own files,
read back only from a directory the user named; they are not an exchange format.
"""

from __future__ import annotations

import hashlib
import json
import pickle
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write, json_clean
from ..parameters import ParameterError
from .task import load_field

__all__ = ["KeptIterate", "StartCheckpoints", "barrier_estimate", "checkpoint_report"]


@dataclass(frozen=True)
class KeptIterate:
    """A start's latest kept iterate: its field (K x n), IPOPT's iteration number, its stage's index
    in the smoothing stages, and (single shooting) its multipliers for the scaled objective."""

    field: np.ndarray
    iteration: int
    stage: int = 0
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None


def barrier_estimate(u: np.ndarray, lam_x: np.ndarray, lower: float = 0.0, upper: float = 1.0) -> float:
    """IPOPT's barrier parameter mu at an iterate, estimated from its bound multipliers.

    On the barrier problem's central path every bound's complementarity product (multiplier times
    distance to the bound) is mu. CasADi gives one multiplier per variable, the upper bound's minus
    the lower's, which for a variable far from both bounds is their near-cancelling difference; so
    the estimate is the median product of the variables within 0.1 of a bound, clipped to
    [1e-9, 0.1] (IPOPT's own start is 0.1); 0.01 if no variable is that close.
    """
    u, lam_x = np.asarray(u, dtype=float).ravel(), np.asarray(lam_x, dtype=float).ravel()
    near_lower = (u - lower < 0.1) & (lam_x < 0)
    near_upper = (upper - u < 0.1) & (lam_x > 0)
    products = np.concatenate(
        [-lam_x[near_lower] * (u[near_lower] - lower), lam_x[near_upper] * (upper - u[near_upper])]
    )
    products = products[products > 0]
    if products.size == 0:
        return 1e-2
    return float(np.clip(np.median(products), 1e-9, 0.1))


class StartCheckpoints:
    """The checkpoint directory of one free-form solve (``problem``: what identifies the solve).

    ``given``: the given starts' fields by name (``solve_task(start_fields=...)``); each is kept
    under its name and a digest of its field, so that another field given under the same name
    (another ``--start-field`` file) is a new start, not the old one resumed."""

    def __init__(
        self, directory: str | Path, problem: dict[str, Any], given: Mapping[str, np.ndarray] | None = None
    ) -> None:
        self._tags = {
            name: hashlib.sha256(np.ascontiguousarray(a, dtype=float).tobytes()).hexdigest()[:10]
            for name, a in (given or {}).items()
        }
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

    def _stem(self, start: str) -> str:
        return f"{start}-{self._tags[start]}" if start in self._tags else start

    def iterate_path(self, start: str) -> Path:
        return self.directory / f"{self._stem(start)}.iterate.npz"

    def done_path(self, start: str) -> Path:
        return self.directory / f"{self._stem(start)}.done.pickle"

    def iterate_writer(self, start: str, t_grid: np.ndarray) -> Callable[[np.ndarray, int, float, dict], None]:
        """(field K x n, iteration, effort [s], state) -> writes ``<start>.iterate.npz`` atomically;
        ``state``: the iterate's stage index and, if known, its multipliers ``lam_g`` and ``lam_x``."""
        path = self.iterate_path(start)
        t_grid = np.asarray(t_grid, dtype=float)

        def write(a: np.ndarray, iteration: int, effort: float, state: dict | None = None) -> None:
            state = state or {}
            # IPOPT relaxes the bounds by 1e-8: an iterate may lie that far outside [0, 1]
            field = np.clip(np.asarray(a, dtype=float), 0.0, 1.0)
            meta = {
                "start": start,
                "iteration": int(iteration),
                "effort": float(effort),
                "stage": int(state.get("stage", 0)),
                "problem": self.fingerprint,
            }
            duals = {k: np.asarray(state[k], dtype=float) for k in ("lam_g", "lam_x") if state.get(k) is not None}

            def save(tmp: str) -> None:
                with open(tmp, "wb") as fh:
                    np.savez(fh, t_grid=t_grid, a=field, metadata=np.array(json.dumps(meta)), **duals)

            atomic_write(path, save)

        return write

    def latest_iterate(self, start: str) -> KeptIterate | None:
        """``start``'s latest kept iterate, or None."""
        path = self.iterate_path(start)
        if not path.is_file():
            return None
        _, a = load_field(path)
        meta = iterate_metadata(path)
        with np.load(path, allow_pickle=False) as data:
            duals = {k: np.asarray(data[k]) for k in ("lam_g", "lam_x") if k in data.files}
        return KeptIterate(
            a, int(meta.get("iteration", 0)), int(meta.get("stage", 0)), duals.get("lam_g"), duals.get("lam_x")
        )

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


def iterate_metadata(path: Path) -> dict[str, Any]:
    """The metadata of an iterate file (start, iteration, effort, stage, problem); {} if it has none."""
    with np.load(path, allow_pickle=False) as data:
        return json.loads(str(data["metadata"])) if "metadata" in data.files else {}


def checkpoint_report(directory: str | Path) -> list[dict[str, Any]]:
    """Where each start kept in ``directory`` stands, one row per start: ``start``, ``state``
    ('finished' or 'unfinished'), IPOPT's ``iteration`` (unfinished: of the latest kept iterate),
    its ``effort`` [s], and ``written`` (the file's time, UTC); finished rows add ``status`` and
    ``ipopt_status``. Empty if nothing is kept there."""
    import datetime

    directory = Path(directory)
    rows: dict[str, dict[str, Any]] = {}
    for path in sorted(directory.glob("*.iterate.npz")):
        start = path.name.removesuffix(".iterate.npz")
        meta = iterate_metadata(path)
        rows[start] = {
            "start": start,
            "state": "unfinished",
            "iteration": meta.get("iteration"),
            "effort": meta.get("effort"),
            "written": path.stat().st_mtime,
        }
    for path in sorted(directory.glob("*.done.pickle")):
        start = path.name.removesuffix(".done.pickle")
        try:
            rec = pickle.loads(path.read_bytes())[1]
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError, IndexError, TypeError):
            continue
        rows[start] = {
            "start": start,
            "state": "finished",
            "status": rec.get("status"),
            "ipopt_status": rec.get("ipopt_status"),
            "iteration": rec.get("iterations"),
            "effort": rec.get("effort"),
            "written": path.stat().st_mtime,
        }
    for row in rows.values():
        row["written"] = datetime.datetime.fromtimestamp(row["written"], datetime.UTC).strftime("%Y-%m-%d %H:%M:%S")
    return list(rows.values())
