"""The result of a simulation: arrays over time, status, statistics and metadata.

A :class:`Trajectory` saves to and loads from one ``.npz`` file whose arrays are named
``t``, ``ventral``, ``dorsal``, ``ventral_velocity``, ``dorsal_velocity``, ``pressure``,
``activation``, and a ``metadata`` entry holding a JSON string with every parameter and
solver setting needed to rerun it, the status and the solver statistics.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .files import (  # noqa: F401 - package_version, software_versions: their old home
    atomic_write,
    check_output_directory,
    check_output_file,
    json_clean,
    package_version,
    software_versions,
)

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


class TrajectoryFileError(ValueError):
    """A trajectory file is missing, truncated, foreign or of a newer format."""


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


IMPOSSIBLE_STATE = "impossible state: "
"""How a run's warning (or, for non-finite numbers, its failure message) names the first physically
impossible state the simulator found at its output times (:mod:`octo_casadi.integration.diagnostics`)."""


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
    def impossible_state(self) -> str | None:
        """The first physically impossible state the run met at its output times (a folded compartment, a
        collapsed muscle, non-finite numbers), with time and place; None if none."""
        for text in (*self.warnings, self.message):
            if text.startswith(IMPOSSIBLE_STATE):
                return text.removeprefix(IMPOSSIBLE_STATE).split(". Try:")[0]
        return None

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

    def plot(self, kind: str = "snapshots", **options: Any):
        """A matplotlib Figure of this run: ``kind`` one of ``octo_casadi.plotting.PLOT_KINDS`` ('snapshots',
        'bend-path', 'velocity', 'activation', 'muscle-lengths'); ``options`` go to ``plotting.plot_kind``."""
        from .plotting import plot_kind

        return plot_kind(self, kind, **options)

    def to_csv(self, path: str | os.PathLike, layout: str = "wide") -> Path:
        """Write the trajectory as a CSV table (tip, bend point, every mass), atomically: ``layout``
        'wide' (one row per time) or 'long' (tidy, one row per time and point); see :mod:`octo_casadi.tabular`."""
        from .tabular import write_csv

        return write_csv(self, path, layout)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by :meth:`save`; raise :class:`TrajectoryFileError` if it is not one."""
        path = Path(path)
        if not path.is_file():
            why = "is not a file" if path.exists() else "does not exist"
            raise TrajectoryFileError(f"trajectory file {str(path)!r} {why}")
        if not zipfile.is_zipfile(path) and path.suffix.lower() == ".csv":  # simulate --out RUN.csv wrote it
            raise TrajectoryFileError(
                f"{str(path)!r} is not an octo_casadi trajectory: a CSV table is an export for other tools and "
                "cannot be read back; save the run as .npz (octo-arm simulate --out RUN.npz)"
            )
        if not zipfile.is_zipfile(path):  # NumPy's own message would suggest allow_pickle, an unsafe remedy
            raise TrajectoryFileError(
                f"{str(path)!r} is not an octo_casadi trajectory: not a readable trajectory file (truncated or "
                "foreign, not an .npz archive); give a file written by octo-arm simulate --out or Trajectory.save"
            )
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

    def summary(self) -> str:
        """A few lines for the command line: the model and command, the status, the time simulated,
        the cost (wall time, backend, solver steps), the area drift and when the arm was straight."""
        from .analysis import extension_time, straightness

        params, solver, stats = self.metadata.get("params", {}), self.metadata.get("solver", {}), self.stats
        muscle, command = params.get("muscle", {}), self.metadata.get("activation", {})
        if command.get("kind") == "travelling_wave":
            w = command["wave"]
            drive = f"ac_a {w['ac_a']:g}, ac_t {w['ac_t']:g} s, {w['profile']} front"
        elif command.get("kind") == "piecewise_constant":
            drive = f"piecewise-constant activation ({len(command['times'])} pieces)"
        else:
            drive = f"{command.get('kind', 'unrecorded')} activation"
        shear = muscle.get("shear_viscosity", 0.0)
        lines = [
            f"{muscle.get('model', '?')} muscles, {self.n_segments} segments, {solver.get('solver', '?').upper()}, "
            f"{drive}" + (f", shear viscosity {shear:g} N s/m^2 (not the paper's model)" if shear > 0 else ""),
            f"  status            {self.status}",
            f"  simulated         {self.t[-1]:.3f} s of {solver.get('duration', self.t[-1]):g} s",
        ]
        step = solver.get("output_step")
        frame = self.t[1] - self.t[0] if len(self.t) > 1 else step
        if step is not None and abs(frame - step) > 1e-9 * step:
            lines.append(
                f"  output step       {frame:.6g} s ({step:g} s does not divide the duration; "
                "frames are equally spaced)"
            )
        wall, build = stats.get("wall_time", float("nan")), stats.get("build_time", 0.0)
        backend = stats.get("backend", solver.get("backend", "?"))
        if backend == "compiled":
            compile_time = stats.get("compile_time", 0.0)
            how = "from cache" if stats.get("compiled_cached") else f"compiled in {compile_time:.1f} s"
            backend = f"compiled C, {how}"
        lines.append(f"  wall time         {wall:.3f} s (model build {build:.3f} s; {backend})")
        if "steps" in stats:
            lines.append(
                f"  steps             {stats['steps']} ({stats['rhs_evaluations']} rhs, "
                f"{stats['jacobian_evaluations']} Jacobian evaluations)"
            )
        ext = extension_time(self)
        lines.append(f"  max area drift    {self.area_drift():.2e} (relative)")
        lines.append(
            f"  straight at       {'never' if ext is None else f'{ext:.3f} s'} (straightness >= 0.95; "
            f"final {straightness(self)[-1]:.3f})"
        )
        return "\n".join(lines)
