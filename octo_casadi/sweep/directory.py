"""A sweep's output directory: its lock, the manifest of its base configuration, the finished
runs on disk (and those of older directories, renamed to today's keys), and the summary table."""

from __future__ import annotations

import csv
import io
import json
import os
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from ..config import ConfigError
from ..parameters import with_added_later
from ..trajectory import atomic_write
from .keys import comparable, identity
from .spec import SUMMARY_FIELDS


def finished(directory: Path, key: str, resolved: Any, need_trajectory: bool) -> dict[str, Any] | None:
    """The summary row of the run ``key`` if it is complete on disk and was computed with the
    configuration ``resolved`` (as :func:`comparable` gives it), else None (it is to be computed).

    A record that is not a JSON object with a row, that belongs to another configuration, or whose
    trajectory is missing or not of the size recorded (truncated) is not taken as finished."""
    runs = directory / "runs"
    try:
        record = json.loads((runs / f"{key}.json").read_text())
    except (OSError, ValueError):  # missing, unreadable, or not JSON
        return None
    if not isinstance(record, dict) or not isinstance(record.get("row"), dict):
        return None
    if "config" in record and comparable(identity(record["config"])) != resolved:
        return None
    if need_trajectory and not _trajectory_complete(runs / f"{key}.npz", record.get("npz_bytes")):
        return None
    return record["row"]


def _trajectory_complete(path: Path, size: Any) -> bool:
    """True if ``path`` is there and of the recorded size (or, for records without one, an intact zip)."""
    try:
        if isinstance(size, int) and not isinstance(size, bool):
            return path.stat().st_size == size
        with zipfile.ZipFile(path):  # a truncated archive has lost its central directory
            return True
    except (OSError, zipfile.BadZipFile):
        return False


MANIFEST_KEYS = "resolved configuration without the backend"
"""What the run keys of a sweep directory hash (recorded in sweep.json as "keys"); directories
without the entry were written when keys hashed the overrides only, and those with
:data:`KEYS_WITH_BACKEND` when they hashed the backend too."""

KEYS_WITH_BACKEND = "resolved configuration"
"""The "keys" of sweep directories written when run keys and the base hashed the backend as well."""


def claim_directory(directory: Path, base: dict[str, Any]) -> str | None:
    """Record the base configuration the runs in ``directory`` belong to; refuse another one.

    Called with the directory's lock held. Returns how an older directory's run keys were made,
    "overrides" (they hashed the overrides only) or the base's backend (they hashed it too), so
    that its runs are renamed to today's keys as the points are met; None for today's keys.
    """
    manifest = directory / "sweep.json"
    base = identity(base)
    wanted = json.loads(json.dumps({"base": base, "keys": MANIFEST_KEYS}, sort_keys=True, default=str))
    if manifest.is_file():
        try:
            held = json.loads(manifest.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{manifest} is not a sweep manifest ({exc}); use another output directory") from None
        if not isinstance(held, dict) or not isinstance(held.get("base"), dict):
            raise ConfigError(
                f"{manifest} is not a sweep manifest (a JSON object with a 'base' table; found "
                f"{type(held.get('base') if isinstance(held, dict) else held).__name__}); its runs are kept: "
                "use another output directory ([output] dir or --out)"
            )
        held_base = with_added_later(identity(held["base"]))
        if held_base != wanted["base"]:
            changed = sorted(_differences(held_base, wanted["base"]))
            raise ConfigError(
                f"{directory} holds the runs of a sweep with another base configuration (differs in "
                f"{', '.join(changed[:6])}{', ...' if len(changed) > 6 else ''}); its results are kept: "
                "give this sweep another output directory ([output] dir or --out)"
            )
        if held.get("keys") == MANIFEST_KEYS:
            return None
        if held.get("keys") == KEYS_WITH_BACKEND:
            return str(held["base"].get("solver", {}).get("backend", "vm"))
        return "overrides"
    if (directory / "runs").is_dir() and any((directory / "runs").glob("[!.]*.json")):
        raise ConfigError(
            f"{directory} holds sweep runs without a record of their base configuration ({manifest.name}); "
            "its results are kept: give this sweep another output directory ([output] dir or --out)"
        )
    (directory / "runs").mkdir(parents=True, exist_ok=True)
    body = json.dumps(wanted, indent=1, sort_keys=True)
    atomic_write(manifest, lambda tmp: Path(tmp).write_text(body))
    return None


def adopt_legacy_run(runs: Path, old: str, new: str) -> None:
    """Rename the run ``old`` (a key of the overrides only) to ``new`` (its whole configuration's
    key): trajectory first, record last, so an interruption leaves something the next call finishes."""
    if (runs / f"{new}.json").exists() or not (runs / f"{old}.json").exists():
        return
    try:
        record = json.loads((runs / f"{old}.json").read_text())
    except (OSError, ValueError):
        return
    if not isinstance(record, dict) or not isinstance(record.get("row"), dict):
        return
    if (runs / f"{old}.npz").exists():
        os.replace(runs / f"{old}.npz", runs / f"{new}.npz")
    record["row"]["key"] = new
    body = json.dumps(record, default=float)
    atomic_write(runs / f"{new}.json", lambda tmp: Path(tmp).write_text(body))
    (runs / f"{old}.json").unlink()


@contextmanager
def directory_lock(directory: Path) -> Iterator[None]:
    """Hold ``directory``'s exclusive sweep lock for the block; refuse at once if another sweep holds it."""
    directory.mkdir(parents=True, exist_ok=True)
    lock = FileLock(directory / LOCK_NAME)
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise ConfigError(
            f"{directory} is in use by another sweep (it holds {directory / LOCK_NAME}): wait for it to "
            "finish, or give this sweep another output directory ([output] dir or --out)"
        ) from None
    try:
        yield
    finally:
        lock.release()


LOCK_NAME = ".sweep.lock"
"""The lock file a running sweep holds in its output directory (an OS lock: released when the
process ends, however it ends)."""


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted names at which two nested dicts differ."""
    if not (isinstance(a, dict) and isinstance(b, dict)):
        return [prefix or "(everything)"] if a != b else []
    out: list[str] = []
    for k in sorted(set(a) | set(b)):
        out += _differences(a.get(k), b.get(k), f"{prefix}.{k}" if prefix else k)
    return out


def write_summary(directory: Path, rows: list[dict[str, Any]], names: list[str]) -> Path:
    columns = ["key", *names, *SUMMARY_FIELDS, "message"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})

    def write(tmp: str) -> None:
        Path(tmp).write_text(buf.getvalue())

    return atomic_write(directory / "summary.csv", write)
