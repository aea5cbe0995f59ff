"""Loading an export: :class:`ExportedSimulator` runs the exported functions on the one integration engine."""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..codegen import cache_dir
from ..files import atomic_write
from ..formulation import project_state
from ..integration.engine import GridIntegrator
from ..integration.ordering import check_order, reorder_function
from ..model.activation import Activation, PiecewiseConstantActivation, activation_from_metadata
from ..parameters import ArmParameters, ParameterError, SolverOptions, parameters_from_dict, with_added_later
from ..trajectory import Trajectory
from .card import read_card
from .ccode import DEFAULT_C_FLAGS, compile_c_source
from .functions import C_LIBRARIES, sha256_file

__all__ = ["ExportedSimulator", "load_exported"]


class ExportedSimulator:
    """A simulator rebuilt from an export directory: no model building, only the exported functions.

    Parameters
    ----------
    directory : what :func:`export_model` wrote (needs the card and the 'casadi' or 'c' files).
    backend : 'casadi' (the ``.casadi`` functions, CasADi's virtual machine), 'c' (the
        generated C: the ``c/<name>.so`` the card lists if any, else compiled from the listed
        ``c/<name>.c`` into the cache), or 'auto' (a listed library, else the ``.casadi`` files,
        else the C). Only files the card lists, with the sha256 it records, are loaded; native
        code is loaded or compiled from a checked copy in the cache (docs/export.md).
    solver : 'idas' (the DAE) or 'cvodes' (the ODE); default: the exported one.
    flags : compiler flags when the C has to be compiled.

    :meth:`run` returns the same :class:`octo_casadi.Trajectory` as :func:`octo_casadi.simulate`
    for the exported model; its metadata lets :func:`octo_casadi.rerun` rebuild it from scratch.
    """

    def __init__(
        self,
        directory: str | os.PathLike,
        *,
        backend: str = "auto",
        solver: str | None = None,
        flags: Sequence[str] = DEFAULT_C_FLAGS,
    ) -> None:
        self.directory = Path(directory)
        self.card = card = read_card(self.directory)
        self.prefix = card["prefix"]
        self.solver = solver or card["integrator"]["solver"]
        if self.solver not in ("idas", "cvodes"):
            raise ParameterError(f"solver = {self.solver!r} is not allowed: use 'idas' or 'cvodes'")
        self.kind = "dae" if self.solver == "idas" else "ode"
        self.flags = tuple(flags)
        self.compile_time = 0.0
        self._verified: set[str] = set()
        self.libraries: dict[str, Path] = {}
        """The compiled libraries loaded (with the 'c' backend), by C file key: copies in the cache."""
        if backend == "auto":
            backend = self._auto_backend()
        if backend not in ("casadi", "c"):
            raise ParameterError(f"backend = {backend!r} is not allowed: use 'casadi', 'c' or 'auto'")
        self.backend = backend
        self.layout = card["layout"]
        num = card["numeric"]
        self.q0 = np.asarray(num["q0"])
        self.x0 = np.asarray(num["x0"])
        self.base_points = np.asarray(num["base_points"])
        self.mass = np.asarray(num["mass"])
        self.target_area = np.asarray(num["target_area"])
        sim = card["simulation"]
        self.grid = np.asarray(sim["grid"])
        self.output_index = np.asarray(sim["output_index"], dtype=int)
        self.output_times = self.grid[self.output_index]
        self.controls = np.asarray(sim["controls"], dtype=float).reshape(self.layout["n_u"], len(self.grid) - 1)
        self.p_default = np.asarray(card["activation"]["p_values"], dtype=float)
        start = time.perf_counter()
        self.dynamics = self.function(self.kind)
        self.pressure = self.function("pressure")
        self.activation = self.function("activation")
        n_x = 2 * self.layout["n_q"]
        try:  # exports from before the card recorded it: the model's order
            self.state_order = check_order(sim.get("state_order", range(n_x)), n_x)
        except ValueError as exc:
            raise ParameterError(f"model card: simulation.state_order: {exc}") from exc
        params, options = self._stored_settings()
        # the SUNDIALS options are made here from the card's solver options and perturbation, by the
        # rule Simulator uses (the card's simulation.integrator_options only record them)
        self.engine = GridIntegrator(
            reorder_function(self.dynamics, self.state_order),
            self.pressure,
            self.activation,
            self.grid,
            self.output_index,
            options.replace(solver=self.solver),
            params.perturbation,
            self.state_order,
            base_points=self.base_points,
        )
        self.integrator = self.engine.integrator
        self.integrator_options = self.engine.integrator_options
        self.build_time = time.perf_counter() - start

    def _stored_settings(self) -> tuple[ArmParameters, SolverOptions]:
        """The exported arm and solver options, as the card records them (older cards: see ADDED_LATER)."""
        stored = self.card["octo_casadi"]
        merged = with_added_later({**stored["params"], "solver": stored["solver"]})
        solver = merged.pop("solver")
        params = parameters_from_dict(ArmParameters, merged, "params")
        return params, parameters_from_dict(SolverOptions, solver, "solver")

    @classmethod
    def load(cls, directory: str | os.PathLike, **kwargs: Any) -> ExportedSimulator:
        return cls(directory, **kwargs)

    # ------------------------------------------------------------------ functions
    def _name(self, key: str) -> str:
        return self.card["functions"][key]["name"]

    def _listed(self, path: Path) -> bool:
        """Whether ``path`` is a file of this export as the card describes it (checked by sha256).

        Raises ValueError for a listed file whose content changed (edited, or from another export).
        """
        return self._checked_bytes(path) is not None

    def _checked_bytes(self, path: Path) -> bytes | None:
        """The content of ``path`` if the card lists it and its sha256 matches; None if it is absent
        or not listed. Raises ValueError for a listed file whose content differs."""
        if not path.is_file():
            return None
        rel = path.relative_to(self.directory).as_posix()
        digest = self.card["files"].get(rel)
        if digest is None:
            return None
        data = path.read_bytes()
        if rel not in self._verified:
            if hashlib.sha256(data).hexdigest() != digest:
                raise ValueError(
                    f"{path} is not the file the model card describes (sha256 differs): it was modified or "
                    "belongs to another export; export again"
                )
            self._verified.add(rel)
        return data

    def _checked_copy(self, path: Path) -> Path | None:
        """A copy, in the cache, of the listed and hash-checked file ``path`` (None if not listed):
        native code is loaded or compiled from the bytes that were checked, never from the directory,
        which may change after the check."""
        data = self._checked_bytes(path)
        if data is None:
            return None
        digest = hashlib.sha256(data).hexdigest()
        copy = cache_dir() / "export" / "checked" / digest[:20] / path.name
        if not (copy.is_file() and sha256_file(copy) == digest):
            atomic_write(copy, lambda tmp: Path(tmp).write_bytes(data))
        return copy

    def _shipped_library(self, c_key: str) -> Path | None:
        """The compiled library the card lists for C file ``c_key`` (``export_model(compile_c=True)``),
        as a checked copy in the cache; None if the card lists none. A library the card does not list
        (one compiled beside the source afterwards, or anything else found there) is never loaded."""
        return self._checked_copy(self.directory / "c" / f"{self.prefix}_{c_key}.so")

    def _auto_backend(self) -> str:
        if self._shipped_library(self.kind) is not None:
            return "c"
        casadi_file = self.directory / self.card["functions"][self.kind]["file"]
        if self._listed(casadi_file):
            return "casadi"
        source = self.directory / "c" / f"{self.prefix}_{self.kind}.c"
        if not self._listed(source):
            raise FileNotFoundError(
                f"{casadi_file} and {source} are both missing or not part of this export: export again with "
                "the 'casadi' or 'c' format"
            )
        return "c"

    def function(self, key: str) -> ca.Function:
        """An exported function by short key ('dae', 'pressure', ...), from the backend's files.

        With the 'c' backend the right-hand sides come from the C; the helper functions come
        from their ``.casadi`` file when there is one (no compile), else from the C too.
        """
        if key not in self.card["functions"]:
            raise ParameterError(
                f"exported function {key!r} is unknown: use one of {', '.join(sorted(self.card['functions']))}"
            )
        casadi_file = self.directory / self.card["functions"][key]["file"]
        if self.backend == "casadi" or (key not in ("dae", "ode") and self._listed(casadi_file)):
            if not self._listed(casadi_file):
                raise FileNotFoundError(
                    f"{casadi_file} is missing or not part of this export (the model card does not list it): "
                    "export with the 'casadi' format, or use backend='c'"
                )
            return ca.Function.load(str(casadi_file))
        c_key = next(k for k, members in C_LIBRARIES.items() if key in members)
        return ca.external(self._name(key), str(self._library(c_key)))

    def _library(self, c_key: str) -> Path:
        """The library of C file ``c_key``: the listed one, else compiled from a checked copy of the
        listed source into the cache (once per source, compiler and flags)."""
        lib = self._shipped_library(c_key)
        if lib is None:
            source = self.directory / "c" / f"{self.prefix}_{c_key}.c"
            copy = self._checked_copy(source)
            if copy is None:
                raise FileNotFoundError(
                    f"{source} is missing or not part of this export (the model card does not list it): export "
                    "with the 'c' format, or use backend='casadi'"
                )
            lib, seconds, _ = compile_c_source(copy, flags=self.flags)
            self.compile_time += seconds
        self.libraries[c_key] = lib
        return lib

    # ------------------------------------------------------------------ simulation
    def initial_state(self, q: np.ndarray | None = None, v: np.ndarray | None = None) -> np.ndarray:
        """x0 = (q, v): the exported posture at rest by default; given q, v are projected onto the constraints."""
        if q is None and v is None:
            return self.x0.copy()
        nq = self.layout["n_q"]
        q = self.q0 if q is None else q
        v = np.zeros(nq) if v is None else v
        constraint = self.function("constraint")

        def residual(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            _, c, G = constraint(q)
            return c.full().ravel(), G.full()

        q, v = project_state(residual, self.mass, self.target_area, q, v)  # checks shapes and values
        return np.concatenate([q, v])

    def run(
        self,
        activation: Activation | None = None,
        x0: np.ndarray | None = None,
        *,
        p: Sequence[float] | None = None,
        u: np.ndarray | None = None,
        raise_on_failure: bool = False,
    ) -> Trajectory:
        """Integrate over the exported output grid.

        activation : a command of the exported kind (its parameters and controls are used);
        p : the activation parameters instead (e.g. (ac_a, ac_t)); u : controls, one column
        per grid interval; default: the exported command's. x0 : the initial state.
        """
        meta_activation = json.loads(json.dumps(self.card["activation"]["metadata"]))
        if activation is not None:
            if activation.structure() != activation_from_metadata(meta_activation).structure():
                raise ValueError(
                    "ExportedSimulator.run: this activation differs from the exported one in more than its "
                    "parameters (ac_a, ac_t) or control values; export the model again for it"
                )
            p = activation.parameter_values()
            u = activation.control_values(self.grid[:-1], self.layout["n_segments"])
            meta_activation = activation.metadata()
        theta = self.p_default if p is None else np.asarray(p, dtype=float).ravel()
        if theta.shape != self.p_default.shape:
            raise ValueError(f"p has {theta.size} entries: use {self.p_default.size} ({self.layout['p_names']})")
        if p is not None and activation is None and meta_activation.get("kind") == "travelling_wave":
            meta_activation["wave"].update(dict(zip(self.layout["p_names"], theta.tolist(), strict=True)))
            activation_from_metadata(meta_activation)  # the wave's own checks: ParameterError naming ac_a or ac_t
        controls = self.controls if u is None else self._check_controls(u)
        if u is not None and activation is None and meta_activation.get("kind") == "piecewise_constant":
            # record the controls actually used, one piece per grid interval, so that rerun() repeats this run
            meta_activation = PiecewiseConstantActivation(self.grid[:-1], controls.T).metadata()
        custom_start = x0 is not None
        x0 = self.x0 if x0 is None else np.asarray(x0, dtype=float)
        if x0.shape != self.x0.shape:
            raise ValueError(f"initial state x0 has shape {x0.shape}: use {self.x0.shape} (q, v)")
        stats: dict[str, Any] = {"build_time": self.build_time, "backend": f"export:{self.backend}"}
        if self.compile_time:
            stats["compile_time"] = self.compile_time
        self.engine.extra_stats = stats
        metadata = {
            "params": self.card["octo_casadi"]["params"],
            "activation": meta_activation,
            "solver": dict(self.card["octo_casadi"]["solver"], solver=self.solver),
            "target_area": self.target_area.tolist(),
            "export": {
                "directory": str(self.directory),
                "backend": self.backend,
                "card_versions": self.card["versions"],
            },
        }
        return self.engine.run(
            x0, theta, controls, metadata, custom_start=custom_start, raise_on_failure=raise_on_failure
        )

    def _check_controls(self, u) -> np.ndarray:
        controls = np.asarray(u, dtype=float)
        if controls.shape != self.controls.shape:
            raise ParameterError(
                f"u has shape {controls.shape}: use {self.controls.shape} (one activation per segment and column per "
                "integration interval)"
            )
        if controls.size and not (np.all(np.isfinite(controls)) and controls.min() >= 0.0 and controls.max() <= 1.0):
            raise ParameterError(
                f"u has values in [{controls.min():g}, {controls.max():g}], out of range: activations lie in [0, 1]"
            )
        return controls


def load_exported(
    directory: str | os.PathLike,
    *,
    backend: str = "auto",
    solver: str | None = None,
    flags: Sequence[str] = DEFAULT_C_FLAGS,
) -> ExportedSimulator:
    """Rebuild a simulator from an export directory (see :class:`ExportedSimulator`)."""
    return ExportedSimulator(directory, backend=backend, solver=solver, flags=flags)
