"""The result of a simulation: arrays over time, status, statistics and metadata.

A :class:`Trajectory` saves to and loads from one ``.npz`` file whose arrays are named
``t``, ``ventral``, ``dorsal``, ``ventral_velocity``, ``dorsal_velocity``, ``pressure``,
``activation``, and a ``metadata`` entry holding a JSON string with every parameter and
solver setting needed to rerun it, the status and the solver statistics.
"""

from __future__ import annotations

import errno
import json
import math
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "FORMAT_VERSION",
    "Trajectory",
    "TrajectoryFileError",
    "atomic_write",
    "check_output_directory",
    "check_output_file",
    "json_clean",
]

FORMAT_VERSION = 1
"""Version of the .npz layout; bumped whenever a reader of an older version would misread it."""

ARRAYS = ("t", "ventral", "dorsal", "ventral_velocity", "dorsal_velocity", "pressure", "activation")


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


class TrajectoryFileError(ValueError):
    """A trajectory file is missing, truncated, foreign or of a newer format."""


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


def _check_headers(path: Path, data: np.lib.npyio.NpzFile, names: tuple[str, ...]) -> None:
    """Refuse, before reading any array, one whose header is absurd: a shape larger than the bytes
    stored (reading it would try to allocate them), or values that are not real numbers (text,
    objects; the metadata entry alone is text)."""
    for name in names:
        info = data.zip.getinfo(f"{name}.npy")
        with data.zip.open(info) as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                raise TrajectoryFileError(f"{str(path)!r} holds {name} in .npy format {version}, which is foreign")
        if name == "metadata" and dtype.kind != "U":
            raise TrajectoryFileError(
                f"{str(path)!r} is not a readable trajectory file (truncated or foreign): its metadata is "
                f"of dtype {dtype}, not the JSON text octo_casadi writes"
            )
        if name != "metadata" and (dtype.kind not in "fiu" or dtype.hasobject):
            raise TrajectoryFileError(
                f"{str(path)!r} holds {name} as {dtype} values, not real numbers: the file is corrupt"
            )
        claimed = math.prod(shape) * dtype.itemsize
        if claimed > info.file_size:
            raise TrajectoryFileError(
                f"{str(path)!r} holds {name} with a header claiming shape {shape} ({claimed:,} bytes) in "
                f"{info.file_size:,} bytes: the file is corrupt"
            )


@dataclass(frozen=True)
class Trajectory:
    """Arm motion sampled at output times.

    Attributes
    ----------
    t : (T,) output times [s].
    ventral, dorsal : (T, n+1, 2) positions of the ventral and dorsal masses [m], base first.
    ventral_velocity, dorsal_velocity : (T, n+1, 2) their velocities [m/s].
    pressure : (T, n) compartment pressures, the Lagrange multipliers of the area constraints [N/m]
        (planar model: the physical pressure times the depth).
    activation : (T, n) segment activations [-].
    metadata : parameters, activation command, solver options, status, message and statistics.
    """

    t: np.ndarray
    ventral: np.ndarray
    dorsal: np.ndarray
    ventral_velocity: np.ndarray
    dorsal_velocity: np.ndarray
    pressure: np.ndarray
    activation: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_points(cls, t, points, velocities, pressure, activation, metadata) -> Trajectory:
        """Build from interleaved point arrays (T, 2n+2, 2) (ventral, dorsal, ... as in the model layout)."""
        return cls(
            t=t,
            ventral=points[:, 0::2],
            dorsal=points[:, 1::2],
            ventral_velocity=velocities[:, 0::2],
            dorsal_velocity=velocities[:, 1::2],
            pressure=pressure,
            activation=activation,
            metadata=metadata,
        )

    @property
    def status(self) -> str:
        """'success', or 'failed' for a partial trajectory that stops where the solver failed."""
        return self.metadata.get("status", "success")

    @property
    def success(self) -> bool:
        return self.status == "success"

    @property
    def message(self) -> str:
        return self.metadata.get("message", "")

    @property
    def warnings(self) -> list[str]:
        """Problems a run met without stopping, e.g. a compartment that crossed itself (with time and place)."""
        return list(self.metadata.get("warnings", []))

    @property
    def stats(self) -> dict[str, Any]:
        """Solver statistics: steps, right-hand-side and Jacobian evaluations, wall time [s]."""
        return self.metadata.get("stats", {})

    @property
    def n_segments(self) -> int:
        return self.ventral.shape[1] - 1

    @property
    def points(self) -> np.ndarray:
        """All point positions (T, 2n+2, 2), interleaved ventral/dorsal as in the model layout."""
        pts = np.empty((len(self.t), 2 * self.ventral.shape[1], 2))
        pts[:, 0::2] = self.ventral
        pts[:, 1::2] = self.dorsal
        return pts

    @property
    def centreline(self) -> np.ndarray:
        """Midpoints of the mass pairs (T, n+1, 2) [m]."""
        return 0.5 * (self.ventral + self.dorsal)

    def areas(self) -> np.ndarray:
        """Compartment areas at every output time (T, n) [m^2] (shoelace, Y05 App. A)."""
        from .model.constraints import compartment_areas
        from .model.layout import ArmLayout

        pts = self.points
        return compartment_areas(pts[..., 0], pts[..., 1], ArmLayout(self.n_segments).compartment_corners)

    def area_drift(self) -> float:
        """Largest relative deviation of any compartment area from its value at t = 0 [-]."""
        s = self.areas()
        return float(np.max(np.abs(s / s[0] - 1.0))) if len(s) else 0.0

    def save(self, path: str | os.PathLike) -> Path:
        """Write the trajectory to one .npz file, atomically."""
        meta = dict(self.metadata)
        meta["format_version"] = FORMAT_VERSION
        meta["format"] = "octo_casadi.trajectory"
        arrays = {name: np.asarray(getattr(self, name)) for name in ARRAYS}

        def write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, metadata=np.array(json.dumps(meta)), **arrays)

        return atomic_write(path, write)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by :meth:`save`; raise :class:`TrajectoryFileError` if it is not one."""
        path = Path(path)
        if not path.is_file():
            why = "is not a file" if path.exists() else "does not exist"
            raise TrajectoryFileError(f"trajectory file {str(path)!r} {why}")
        try:
            data = np.load(path, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise TrajectoryFileError(f"{str(path)!r} is not an octo_casadi trajectory: not an .npz archive")
            with data:
                if "metadata" not in data.files:
                    raise TrajectoryFileError(
                        f"{str(path)!r} is not an octo_casadi trajectory: it has no metadata entry"
                    )
                _check_headers(path, data, ("metadata", *(a for a in ARRAYS if a in data.files)))
                meta = json.loads(str(data["metadata"]))
                missing = [a for a in ARRAYS if a not in data.files]
                arrays = {a: np.array(data[a]) for a in ARRAYS if a in data.files}
        except TrajectoryFileError:
            raise
        except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, json.JSONDecodeError) as exc:
            raise TrajectoryFileError(
                f"{str(path)!r} is not a readable trajectory file (truncated or foreign): {exc}"
            ) from None
        if not isinstance(meta, dict):
            raise TrajectoryFileError(
                f"{str(path)!r} is not an octo_casadi trajectory: its metadata is not a JSON object"
            )
        if meta.get("format") != "octo_casadi.trajectory":
            raise TrajectoryFileError(f"{str(path)!r} is not an octo_casadi trajectory (format {meta.get('format')!r})")
        version = meta.get("format_version")
        if isinstance(version, bool) or not isinstance(version, int) or version < 1:
            raise TrajectoryFileError(
                f"{str(path)!r} has format_version {version!r}, which is not a version number (an integer >= 1): "
                "the file is corrupt or was not written by octo_casadi"
            )
        if version > FORMAT_VERSION:
            raise TrajectoryFileError(
                f"{str(path)!r} has format_version {version!r}; this octo_casadi reads versions up to "
                f"{FORMAT_VERSION}: upgrade octo_casadi"
            )
        if missing:
            raise TrajectoryFileError(f"{str(path)!r} lacks the arrays {', '.join(missing)}")
        ventral = arrays["ventral"]  # (T, n + 1, 2) sets the sizes the others must have
        T, n1 = ventral.shape[:2] if ventral.ndim == 3 else (len(arrays["t"]) if arrays["t"].ndim else -1, 0)
        shapes = {a: (T, n1, 2) for a in ARRAYS} | {"t": (T,), "pressure": (T, n1 - 1), "activation": (T, n1 - 1)}
        bad = [f"{a} {arrays[a].shape}" for a in ARRAYS if arrays[a].shape != shapes[a]]
        if bad:
            raise TrajectoryFileError(
                f"{str(path)!r} has arrays of inconsistent shapes ({', '.join(bad)}): "
                "use t (T,), ventral, dorsal and their velocities (T, n+1, 2), pressure and activation (T, n)"
            )
        if T < 1:
            raise TrajectoryFileError(f"{str(path)!r} holds no frames (T = 0): there is nothing to analyse")
        for a in ("t", "ventral", "dorsal"):
            if not np.all(np.isfinite(arrays[a])):
                bad_at = int(np.flatnonzero(~np.isfinite(arrays[a]).reshape(T, -1).all(axis=1))[0])
                raise TrajectoryFileError(
                    f"{str(path)!r} has non-finite values in {a} (first at frame {bad_at}): positions and times "
                    "of a trajectory are finite numbers; the file is corrupt"
                )
        if np.any(np.diff(arrays["t"]) <= 0):
            raise TrajectoryFileError(f"{str(path)!r} has times t that do not increase: the file is corrupt")
        return cls(metadata=meta, **arrays)
