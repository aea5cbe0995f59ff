"""run_sweep: the points not yet finished, run in this process, on the local pool or on a Dask
cluster, with a progress bar, resumable after Ctrl-C."""

from __future__ import annotations

import dataclasses
import os
import sys
from typing import Any

from tqdm import tqdm

from ..config import ConfigError
from ..parameters import ParameterError
from .directory import adopt_legacy_run, claim_directory, directory_lock, finished, write_summary
from .keys import comparable, config_to_dict, identity, key_of, legacy_key, run_key
from .pool import CRASHED, run_on_pool
from .spec import SweepPoint, SweepResult, SweepSpec, apply_overrides, overrides_applied
from .worker import run_point

SCHEDULER_TIMEOUT = "20s"
"""How long to wait for a Dask scheduler to answer before giving up (our choice)."""


def _dask_client(client: Any):
    try:
        from dask.distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the optional extra
        raise ConfigError(
            "a Dask scheduler was requested but dask.distributed is not installed: pip install 'octo_casadi[dask]'"
        ) from exc
    if isinstance(client, Client):
        return client, False
    try:
        return Client(client, timeout=SCHEDULER_TIMEOUT), True
    except (ValueError, TypeError, OSError) as exc:  # a malformed address, or no scheduler answering there
        raise ConfigError(
            f"scheduler = {client!r} cannot be reached: {exc}; use a running Dask scheduler's address "
            "such as 'tcp://host:8786', or a dask.distributed.Client"
        ) from None


def run_sweep(
    spec: SweepSpec,
    *,
    workers: int | None = None,
    client: Any = None,
    progress: bool = True,
) -> SweepResult:
    """Run every point not already finished in ``spec.output_dir``; return the summary.

    Parameters
    ----------
    workers : processes of the local pool (default: all cores); 1 runs in this process.
    client : a ``dask.distributed.Client`` or a scheduler address: run on that cluster instead.
    progress : show a progress bar.

    Ctrl-C stops the sweep: finished points stay on disk and in the summary, and the
    next call with the same spec resumes.
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ParameterError(f"workers = {workers!r} is out of range: use an integer >= 1, or None for all cores")
    directory = spec.output_dir
    with directory_lock(directory):
        return _run_claimed(spec, workers, client, progress)


def _unique_points(spec: SweepSpec) -> dict[str, tuple[SweepPoint, Any]]:
    """The spec's points by key, each with its resolved configuration (as stored), duplicates dropped
    (points equal once resolved, e.g. ``1`` and ``1.0``, are one point), in the spec's order."""
    out: dict[str, tuple[SweepPoint, Any]] = {}
    base = config_to_dict(spec.base)
    for p in spec.points:
        cfg = overrides_applied(base, p.as_dict())
        out.setdefault(run_key(cfg), (p, comparable(identity(config_to_dict(cfg)))))
    return out


def _run_claimed(spec: SweepSpec, workers: int | None, client: Any, progress: bool) -> SweepResult:
    """:func:`run_sweep` once the output directory's lock is held."""
    directory = spec.output_dir
    base = config_to_dict(spec.base)
    legacy = claim_directory(directory, base)
    points = _unique_points(spec)
    if legacy is not None:
        for key, (p, _) in points.items():
            if legacy == "overrides":
                old = legacy_key(p)
            else:  # keys that hashed the backend too
                cfg = apply_overrides(spec.base, p.as_dict())
                old = key_of(config_to_dict(dataclasses.replace(cfg, solver=cfg.solver.replace(backend=legacy))))
            adopt_legacy_run(directory / "runs", old, key)
    names = sorted({name for p in spec.points for name, _ in p.overrides})
    done: dict[str, dict[str, Any]] = {}
    todo: list[str] = []
    for key, (_, resolved) in points.items():
        row = finished(directory, key, resolved, spec.save_trajectories)
        if row is None:
            todo.append(key)
        else:
            done[key] = row
    result = SweepResult(rows=[])
    bar = tqdm(total=len(points), initial=len(done), desc="sweep", unit="run", disable=not progress)

    def finish(row: dict[str, Any]) -> None:
        done[row["key"]] = row
        result.computed.append(row["key"])
        bar.update(1)

    def crash(key: str, reason: str) -> None:
        if (row := finished(directory, key, points[key][1], spec.save_trajectories)) is not None:
            finish(row)  # it was written before its worker died
            return
        p = points[key][0]
        crashed[key] = {"key": key, **p.as_dict(), "status": CRASHED, "message": reason}
        tqdm.write(f"sweep: point {p.as_dict()} lost: {reason}", file=sys.stderr)
        bar.update(1)

    crashed: dict[str, dict[str, Any]] = {}

    args = [(base, points[k][0].as_dict(), str(directory), spec.save_trajectories, spec.backend) for k in todo]
    try:
        if client is not None:
            dask_client, owned = _dask_client(client)
            try:
                from dask.distributed import as_completed

                futures = [dask_client.submit(run_point, *a, pure=False) for a in args]
                try:
                    for fut in as_completed(futures):
                        finish(fut.result())
                except KeyboardInterrupt:
                    dask_client.cancel(futures)
                    raise
            finally:
                if owned:
                    dask_client.close()
        elif (workers or os.cpu_count() or 1) == 1 or len(args) <= 1:
            for a in args:
                finish(run_point(*a))
        else:
            n = min(workers or os.cpu_count() or 1, len(args))
            run_on_pool(n, dict(zip(todo, args, strict=True)), finish, crash)
    except KeyboardInterrupt:
        result.interrupted = True
    finally:
        bar.close()
        for key in todo:  # points a worker finished after the interrupt, or the client did not hear of
            if key not in done and (row := finished(directory, key, points[key][1], spec.save_trajectories)):
                done[key] = row
                result.computed.append(key)
        result.rows = [done[k] if k in done else crashed[k] for k in points if k in done or k in crashed]
        result.summary_path = write_summary(directory, result.rows, names)
    return result
