"""File utilities: atomic writes, output checks made before any work, JSON-safe values, versions.

Every file octo_casadi writes goes through :func:`atomic_write` (a reader never sees half a
file); commands check their output paths first with :func:`check_output_file` and
:func:`check_output_directory`, so that a run never ends unable to save its result.
"""

from __future__ import annotations

import errno
import functools
import math
import os
import tempfile
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "atomic_write",
    "check_output_directory",
    "check_output_file",
    "json_clean",
    "package_version",
    "software_versions",
]


@functools.cache  # a metadata lookup scans the installed distributions: once per process, not per run
def package_version() -> str:
    """The installed octo_casadi version ('unknown' when run from a source tree without installing)."""
    try:
        return importlib_metadata.version("octo_casadi")
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


def software_versions() -> dict[str, str]:
    """Versions recorded in every trajectory's metadata."""
    import casadi

    return {"octo_casadi": package_version(), "casadi": casadi.__version__, "numpy": np.__version__}


def _target(path: str | os.PathLike) -> Path:
    """The file a write to ``path`` lands in (a symbolic link's target), or an OSError naming ``path``."""
    text = os.fspath(path)
    if text.endswith(("/", os.sep)) or os.path.isdir(text):
        raise IsADirectoryError(errno.EISDIR, "is a directory, not a file name", text)
    target = Path(os.path.realpath(text))
    if target.exists() and not target.is_file():
        raise OSError(errno.EINVAL, "is not a regular file (a device or a pipe); give a file path", text)
    return target


def json_clean(value: Any) -> Any:
    """``value`` with NumPy scalars and arrays as plain numbers and lists, non-finite floats as
    None (JSON has no NaN) and mapping keys as strings, ready for ``json.dumps``."""
    if isinstance(value, dict):
        return {str(k): json_clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_clean(value.tolist())
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    if isinstance(value, float | np.floating):
        v = float(value)
        return None if not math.isfinite(v) else v
    return value


def atomic_write(path: str | os.PathLike, write) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it into place.

    A reader never sees a half-written file, and an existing file is replaced only once
    the new one is complete. A symbolic link is followed (its target is replaced, the link
    kept); a directory, device or pipe is refused. Errors name ``path``, not the temporary file.
    """
    target = _target(path)
    try:
        blocker = next((d for d in (target.parent, *target.parent.parents) if d.exists() and not d.is_dir()), None)
        if blocker is not None:  # mkdir would say "File exists", which hides what is wrong
            raise NotADirectoryError(errno.ENOTDIR, f"{blocker} is not a directory", os.fspath(path))
        target.parent.mkdir(parents=True, exist_ok=True)
        prefix, suffix = _temporary_affixes(target.name)
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=target.parent)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), os.fspath(path)) from exc
    os.close(fd)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual permissions
        write(tmp)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return Path(path)


def _temporary_affixes(name: str) -> tuple[str, str]:
    """Prefix and suffix of :func:`atomic_write`'s temporary file for a file called ``name``
    (``mkstemp`` puts 8 random characters between them)."""
    return f".{name}.", ".tmp" + Path(name).suffix


def _temporary_length(name: str) -> int:
    prefix, suffix = _temporary_affixes(name)
    return len(prefix) + 8 + len(suffix)


def _probe_directory(directory: Path, name_length: int = 0) -> None:
    """OSError unless a file with a name of ``name_length`` characters (at least a short probe's)
    can be created in ``directory`` or, if it does not exist yet, in its nearest existing ancestor
    (the probe file is removed at once; nothing is created)."""
    existing = directory
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, f"{existing} is not a directory", os.fspath(directory))
    prefix = ".octo_arm_check."
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix="x" * max(0, name_length - len(prefix) - 8), dir=existing)
    os.close(fd)
    os.unlink(tmp)


def check_output_file(path: str | os.PathLike, option: str, also: tuple[str | os.PathLike, ...] = ()) -> None:
    """Refuse, before any work is done, a file path that :func:`atomic_write` could not write.

    Every name that writing it creates is tested: the file, its temporary file and those of
    ``also`` (further files written beside it, such as the partial result of an interrupted run),
    against the file system's limit on the length of a name. Raises
    :class:`~octo_casadi.parameters.ParameterError` naming ``option`` and the path.
    """
    from .parameters import ParameterError

    try:
        target = _target(path)
        names = [target.name, *(Path(p).name for p in also)]
        longest = max(_temporary_length(n) for n in names)  # a temporary name is the longer
        _probe_directory(target.parent, longest)
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise ParameterError(
                f"{option} = {os.fspath(path)!r} cannot be written: the names written for it (its temporary "
                f"file{' and partial result' if also else ''}) take up to {longest} characters, more than this "
                "file system allows: use a shorter file name"
            ) from None
        raise ParameterError(f"{option} = {os.fspath(path)!r} cannot be written: {exc.strerror or exc}") from exc


def check_output_directory(path: str | os.PathLike, option: str) -> None:
    """Refuse, before any work is done, a directory that cannot be created or written in."""
    from .parameters import ParameterError

    directory = Path(path)
    try:
        if directory.exists() and not directory.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "is not a directory", os.fspath(path))
        _probe_directory(directory)
    except OSError as exc:
        raise ParameterError(f"{option} = {os.fspath(path)!r} cannot be written: {exc.strerror or exc}") from exc
