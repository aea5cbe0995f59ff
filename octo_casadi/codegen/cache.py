"""The on-disk cache of compiled libraries (see the package docstring): where it is, each library's
record (size and sha256), the build lock, leftovers of killed builds, and loading a library."""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

STALE_AFTER = 3600.0
"""Seconds after which a leftover ``tmp*`` build folder of an older octo_casadi is removed."""


class CompilerError(RuntimeError):
    """No C compiler, the compiler failed on the generated code, or the cache is unusable."""


@dataclass(frozen=True)
class CompiledFunction:
    """A compiled CasADi function and where it came from."""

    function: ca.Function
    library: Path
    compile_time: float
    """Seconds spent generating and compiling (0 if the library was found in the cache)."""
    cached: bool


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$OCTO_CASADI_CACHE``, else ``~/.cache/octo_casadi``."""
    root = os.environ.get("OCTO_CASADI_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "octo_casadi"


def cache_error(directory: Path, what: str, err: OSError) -> CompilerError:
    return CompilerError(
        f"the compiled-model cache {directory} {what} ({err.strerror or err}): set OCTO_CASADI_CACHE to a "
        "writable directory, or use SolverOptions(backend='vm')"
    )


def ensure_directory(directory: Path) -> None:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        if not os.access(directory, os.W_OK):
            raise PermissionError(13, "not writable")
    except OSError as err:
        raise cache_error(directory, "cannot be used", err) from err


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class Entry:
    """One function's place in the cache (see the module docstring)."""

    library: Path

    @property
    def stem(self) -> str:
        return self.library.stem

    @property
    def record(self) -> Path:
        return self.library.with_suffix(".json")

    @property
    def lock(self) -> Path:
        return self.library.with_suffix(".lock")

    @property
    def log(self) -> Path:
        return self.library.with_suffix(".log")

    def verified(self) -> bool:
        """True if the library is there and matches its recorded size and sha256."""
        try:
            held = json.loads(self.record.read_text())
            size = self.library.stat().st_size
            return isinstance(held, dict) and size == held.get("size") and sha256(self.library) == held.get("sha256")
        except (OSError, ValueError):
            return False


@contextlib.contextmanager
def locked(entry: Entry, *, wait: bool) -> Iterator[bool]:
    """Hold the entry's lock; yields False (without waiting) if another process holds it and not ``wait``."""
    try:
        fd = os.open(entry.lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise cache_error(entry.library.parent, "cannot be used", err) from err
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not wait:
                yield False
                return
            print(
                f"octo_casadi: waiting for another process compiling {entry.stem} (lock {entry.lock})",
                file=sys.stderr,
                flush=True,
            )
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield True
    finally:
        os.close(fd)  # releases the lock


def remove_leftovers(entry: Entry) -> None:
    """Build folders of killed builds: this library's (we hold its lock), any other library's whose
    lock is free (nobody is building it), and an older octo_casadi's ``tmp*`` ones after an hour."""
    directory = entry.library.parent
    for path in directory.glob(".build-*"):
        stem = path.name[len(".build-") :].rsplit("-", 1)[0]
        if stem == entry.stem:
            shutil.rmtree(path, ignore_errors=True)
            continue
        with contextlib.suppress(CompilerError), locked(Entry(directory / f"{stem}.so"), wait=False) as free:
            if free:
                shutil.rmtree(path, ignore_errors=True)
    now = time.time()
    for path in directory.glob(".job-*"):  # a background build's order, left by a killed builder
        with contextlib.suppress(OSError):
            if now - path.stat().st_mtime > STALE_AFTER:
                path.unlink()
    for path in directory.glob("tmp*"):
        with contextlib.suppress(OSError):
            if path.is_dir() and now - path.stat().st_mtime > STALE_AFTER:
                shutil.rmtree(path, ignore_errors=True)


def load(fn: ca.Function, entry: Entry) -> ca.Function:
    try:
        return ca.external(fn.name(), str(entry.library))
    except RuntimeError as err:
        raise CompilerError(
            f"the compiled library {entry.library} matches its record but does not load ({err}); delete it, "
            "or set OCTO_CASADI_CACHE to another directory"
        ) from err
