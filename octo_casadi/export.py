"""Export the symbolic model: serialized CasADi functions, generated C and a model card.

:func:`export_model` writes, for one parameter set and one kind of activation command, a
directory others can use without octo_casadi (see docs/export.md)::

    model_card.json                     layout, units, parameters with sources, versions, hashes
    casadi/<prefix>_<function>.casadi   each function, for casadi.Function.load (Python, C++, MATLAB)
    casadi/<prefix>_integrator.casadi   the configured integrator octo_casadi.simulate uses
    c/<prefix>_dae.c, .h                the DAE right-hand side and its Jacobian (plain C, libm only)
    c/<prefix>_ode.c, .h                the eliminated-pressure ODE and its Jacobian
    c/<prefix>_functions.c, .h          every other function
    c/Makefile                          gcc -O2 -shared -fPIC, or -c for static objects

The functions (their inputs, outputs and units are listed in :data:`FUNCTION_DOCS` and in
the card):

* ``dae`` and ``ode``: the index-1 DAE (pressures as algebraic states z, for IDAS) and the
  ODE with the pressures eliminated (for CVODES), both in CasADi's integrator signature
  (t, x, z, p, u) -> (ode, alg, quad, zero), as :func:`octo_casadi.codegen.dynamics_function`;
* ``pressure``, ``acceleration``, ``activation``: (t, x, p, u) or (t, p, u) functions of the
  formulation, for the exported command;
* ``constraint`` (s(q), s(q) - s_c and G = ds/dq), ``points``, ``forces``, ``drag``,
  ``muscles``, ``energy``: functions of (q, v, a) of the arm alone, for any activation;
* ``external``: the external perturbation f_ext(t, q, v) of ``params.perturbation`` (zero
  without one), which ``dae`` and ``ode`` add to the applied force.

:func:`load_exported` rebuilds a simulator from such a directory (from the ``.casadi``
files or from the C, compiled on demand and cached) whose trajectories match
:func:`octo_casadi.simulate`. :func:`export_from_cli` is what ``octo-arm export`` calls.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .codegen import CompilerError, cache_dir, dynamics_function, find_compiler
from .files import atomic_write, package_version
from .formulation import build_dae, build_ode
from .integration.engine import GridIntegrator
from .integration.options import integrator_options
from .integration.ordering import check_order, reorder_function
from .model.activation import Activation, PiecewiseConstantActivation, TravellingWave, activation_from_metadata
from .model.arm import build_arm_model
from .parameters import (
    ArmParameters,
    ParameterError,
    SolverOptions,
    describe_parameters,
    parameters_from_dict,
    with_added_later,
)
from .simulate import Simulator
from .trajectory import Trajectory

__all__ = [
    "CARD_NAME",
    "EXPORT_FORMATS",
    "FUNCTION_DOCS",
    "ExportResult",
    "ExportedSimulator",
    "compile_c_source",
    "export_from_cli",
    "export_model",
    "load_exported",
]

EXPORT_FORMATS = ("casadi", "c", "card")
CARD_NAME = "model_card.json"
CARD_FORMAT = "octo_casadi.model_card"
CARD_VERSION = 1
"""Version of the card layout; bumped whenever a reader of an older version would misread it."""
DEFAULT_C_FLAGS = ("-O2",)

_X = ("m, m/s", "state x = (q, v): the 4n free positions ordered as layout.q_names, then their velocities")
_Z = ("N/m", "compartment pressures (pressure times depth), the algebraic states; empty for the ODE")
_P = ("see layout.p_units", "parameters of the activation command, layout.p_names (ac_a [-], ac_t [s])")
_U = ("-", "controls: segment activations of a piecewise-constant command (empty otherwise)")
_T = ("s", "time")
_Q = ("m", "free positions, layout.q_names")
_V = ("m/s", "free velocities, same order as q")
_A = ("-", "segment activations, segment 0 proximal")
_RHS = {
    "inputs": {"t": _T, "x": _X, "z": _Z, "p": _P, "u": _U},
    "outputs": {
        "ode": ("m/s, m/s^2", "dx/dt = (v, q'')"),
        "alg": (
            "m^2/s^2",
            "G q'' - gamma + k_v G v + k_p (s(q) - s_c), zero on the solution (DAE only; empty for the ODE)",
        ),
        "quad": ("-", "empty (no quadratures)"),
        "zero": ("-", "empty (no zero-crossing functions)"),
    },
}

FUNCTION_DOCS: dict[str, dict[str, Any]] = {
    "dae": {
        "description": "index-1 DAE with the pressures as algebraic states (for IDAS), integrator signature",
        **_RHS,
    },
    "ode": {
        "description": "ODE with the pressures eliminated (Y05 Eq. 4; for CVODES), integrator signature; z is empty",
        **_RHS,
    },
    "pressure": {
        "description": "consistent compartment pressures of a state (the eliminated formula)",
        "inputs": {"t": _T, "x": _X, "p": _P, "u": _U},
        "outputs": {"pressure": ("N/m", "compartment pressures, compartment 0 at the base")},
    },
    "acceleration": {
        "description": "accelerations q'' = M^-1 (f + G^T p) with the consistent pressures",
        "inputs": {"t": _T, "x": _X, "p": _P, "u": _U},
        "outputs": {"qdd": ("m/s^2", "accelerations of the free coordinates")},
    },
    "activation": {
        "description": "the exported activation command: segment and muscle activations",
        "inputs": {"t": _T, "p": _P, "u": _U},
        "outputs": {"a": _A, "a_muscle": ("-", "activation of each muscle, layout.muscle_names")},
    },
    "constraint": {
        "description": "constant-area constraints: areas s(q), residuals c = s(q) - s_c and their Jacobian G",
        "inputs": {"q": _Q},
        "outputs": {
            "s": ("m^2", "compartment areas (shoelace)"),
            "c": ("m^2", "constraint residuals s(q) - s_c"),
            "G": ("m", "Jacobian ds/dq = dc/dq (n x 4n, sparse); the pressure forces are G^T p"),
        },
    },
    "points": {
        "description": "positions of all 2n+2 masses, the clamped base pair included, layout.point_names",
        "inputs": {"q": _Q},
        "outputs": {"px": ("m", "x of each point"), "py": ("m", "y of each point")},
    },
    "forces": {
        "description": "applied forces on the free coordinates (without the pressure forces G^T p)",
        "inputs": {"q": _Q, "v": _V, "a": _A},
        "outputs": {
            "f": ("N", "total applied force f_muscle + f_gravity + f_drag + f_shear"),
            "f_muscle": ("N", "muscle forces"),
            "f_gravity": ("N", "weight minus buoyancy"),
            "f_drag": ("N", "water drag"),
            "f_shear": ("N", "shear viscosity on the compartment diagonals (zero unless muscle.shear_viscosity > 0)"),
        },
    },
    "drag": {
        "description": "water drag on the free coordinates, split into its two parts (Y05 Eqs. 6-7)",
        "inputs": {"q": _Q, "v": _V},
        "outputs": {"f_drag_per": ("N", "perpendicular drag"), "f_drag_tan": ("N", "tangential drag")},
    },
    "muscles": {
        "description": "muscle lengths, lengthening rates, tensions and activations, layout.muscle_names",
        "inputs": {"q": _Q, "v": _V, "a": _A},
        "outputs": {
            "length": ("m", "muscle lengths"),
            "velocity": ("m/s", "lengthening rates"),
            "tension": ("N", "tensions, positive when pulling"),
            "activation": ("-", "muscle activations"),
        },
    },
    "energy": {
        "description": "energy terms",
        "inputs": {"q": _Q, "v": _V},
        "outputs": {
            "kinetic": ("J", "kinetic energy"),
            "gravity": ("J", "potential of weight minus buoyancy"),
            "elastic": ("J", "energy in the passive elastic elements of the muscles"),
        },
    },
    "external": {
        "description": (
            "external perturbation (params.perturbation: a force pulse or a water current; zero for kind "
            "'none'); the dae and ode add it to f"
        ),
        "inputs": {"t": _T, "q": _Q, "v": _V},
        "outputs": {"f_ext": ("N", "external force on the free coordinates")},
    },
}
"""Every exported function: description, and (unit, meaning) of each input and output."""

C_LIBRARIES = {
    "dae": ("dae",),
    "ode": ("ode",),
    "functions": tuple(k for k in FUNCTION_DOCS if k not in ("dae", "ode")),
}
"""Generated C files (c/<prefix>_<key>.c) and the functions each defines; dae and ode also hold their Jacobians."""


def _sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def function_hash(fn: ca.Function) -> str:
    """sha256 of ``fn.serialize()``: equal for a function and its saved-and-loaded copy."""
    return _sha256_text(fn.serialize())


# ---------------------------------------------------------------------------------------------- export
@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_model` wrote."""

    directory: Path
    formats: tuple[str, ...]
    functions: dict[str, ca.Function]
    """Live functions by short key ('dae', 'ode', 'pressure', ...); their names are '<prefix>_<key>'."""
    integrator: ca.Function
    """The configured integrator, ``(x0, z0, p, u) -> (xf, zf)`` in the model's state order
    (``Simulator.integrator.function()``: a CasADi MX function around the SUNDIALS integrator,
    which sees x[state_order])."""
    hashes: dict[str, str]
    """sha256 of each function's ``serialize()``, by function name (the card's ``functions.*.sha256``)."""
    files: dict[str, Path] = field(default_factory=dict)
    """Every file written, by path relative to ``directory``."""
    card: dict[str, Any] | None = None
    libraries: dict[str, Path] = field(default_factory=dict)
    """Compiled shared libraries (only with ``compile_c=True``), by C file key."""
    compile_time: float = 0.0
    export_time: float = 0.0

    @property
    def card_path(self) -> Path | None:
        return self.directory / CARD_NAME if self.card is not None else None

    def summary(self) -> str:
        """A few lines for the command line."""
        n = self.card["layout"]["n_segments"] if self.card else self.functions["dae"].size1_in("x") // 8
        lines = [
            f"octo-arm export: {n} segments, formats {', '.join(self.formats)}, "
            f"{len(self.files)} files in {self.directory} ({self.export_time:.2f} s)"
        ]
        groups = {"casadi": "casadi/", "c": "c/"}
        for fmt, sub in groups.items():
            if fmt in self.formats:
                names = sorted(p for p in self.files if p.startswith(sub))
                lines.append(f"  {fmt:<8} {len(names)} files: {', '.join(Path(p).name for p in names)}")
        if self.libraries:
            lines.append(
                f"  compiled {', '.join(p.name for p in self.libraries.values())} in {self.compile_time:.1f} s"
            )
        if self.card is not None:
            lines.append(f"  card     {self.card_path}")
        return "\n".join(lines)


def _named(fn: ca.Function, name: str, sym: dict[str, ca.SX]) -> ca.Function:
    """``fn`` renamed, built on the given symbols (so that it is a plain SX function)."""
    ins = [sym[i] for i in fn.name_in()]
    return ca.Function(name, ins, fn.call(ins), fn.name_in(), fn.name_out())


def build_export_functions(model, activation: Activation, prefix: str = "octo_arm") -> dict[str, ca.Function]:
    """The exported functions of a model and a command, by short key (see :data:`FUNCTION_DOCS`)."""
    dae = build_dae(model, activation)
    ode = build_ode(model, activation)
    d = dae.dae
    t, x, p, u = d["t"], d["x"], d["p"], d["u"]
    sym = {"t": model.t, "q": model.q, "v": model.v, "a": model.a}
    a = dae.segment_activation(t, p, u)
    fns = {
        "dae": dynamics_function(dae.dae, f"{prefix}_dae"),
        "ode": dynamics_function(ode.dae, f"{prefix}_ode"),
        "pressure": ca.Function(
            f"{prefix}_pressure", [t, x, p, u], [dae.pressure(t, x, p, u)], ["t", "x", "p", "u"], ["pressure"]
        ),
        "acceleration": ca.Function(
            f"{prefix}_acceleration", [t, x, p, u], [dae.acceleration(t, x, p, u)], ["t", "x", "p", "u"], ["qdd"]
        ),
        "activation": ca.Function(
            f"{prefix}_activation",
            [t, p, u],
            [a, ca.mtimes(ca.DM(model.layout.activation_map), a)],
            ["t", "p", "u"],
            ["a", "a_muscle"],
        ),
        "constraint": ca.Function(
            f"{prefix}_constraint",
            [model.q],
            [model.areas, model.areas - ca.DM(model.target_area), model.jacobian],
            ["q"],
            ["s", "c", "G"],
        ),
        "points": ca.Function(f"{prefix}_points", [model.q], list(model.points(model.q)), ["q"], ["px", "py"]),
    }
    for key in ("forces", "drag", "muscles", "energy", "external"):
        fns[key] = _named(model.function(key), f"{prefix}_{key}", sym)
    for key, fn in fns.items():  # the documentation and the functions must not drift apart
        doc = FUNCTION_DOCS[key]
        assert list(doc["inputs"]) == fn.name_in() and list(doc["outputs"]) == fn.name_out(), key
    return dict(sorted(fns.items(), key=lambda kv: list(FUNCTION_DOCS).index(kv[0])))


def _io(fn: ca.Function, i: int, out: bool, doc: tuple[str, str]) -> dict[str, Any]:
    sp = fn.sparsity_out(i) if out else fn.sparsity_in(i)
    return {
        "name": fn.name_out(i) if out else fn.name_in(i),
        "shape": [sp.size1(), sp.size2()],
        "nnz": sp.nnz(),
        "dense": sp.is_dense(),
        "unit": doc[0],
        "description": doc[1],
    }


def _layout_card(model, activation: Activation, n_z: int) -> dict[str, Any]:
    lay = model.layout
    q_names = lay.q_names()
    p_units = []
    if isinstance(activation, TravellingWave):
        rows = {r["name"]: r for r in describe_parameters(activation.wave)}
        p_units = [rows[name]["unit"] for name in activation.parameter_names]
    return {
        "n_segments": lay.n_segments,
        "n_pairs": lay.n_pairs,
        "n_points": lay.n_points,
        "n_q": lay.n_q,
        "n_x": 2 * lay.n_q,
        "n_z": n_z,
        "n_p": activation.n_parameters,
        "n_u": activation.n_controls,
        "n_muscles": lay.n_muscles,
        "q_names": q_names,
        "x_names": q_names + ["v" + name for name in q_names],
        "z_names": [f"pressure_{j}" for j in range(lay.n_segments)],
        "p_names": list(activation.parameter_names),
        "p_units": p_units,
        "u_names": [f"a_{j}" for j in range(activation.n_controls)],
        "point_names": [f"{side}_{pair}" for pair in range(lay.n_pairs) for side in ("ventral", "dorsal")],
        "muscle_names": lay.muscle_names(),
        "muscle_endpoints": lay.muscle_endpoints.tolist(),
        "compartment_corners": lay.compartment_corners.tolist(),
        "activation_map": lay.activation_map.tolist(),
        "conventions": (
            "q lists the mass pairs 1..n (pair 0, the base, is clamped and not a state), each as "
            "(x_ventral, y_ventral, x_dorsal, y_dorsal) (Y05 App. A); point 2i is the ventral mass of pair i, "
            "point 2i+1 the dorsal one; compartment j lies between pairs j and j+1, its corners "
            "(ventral j, ventral j+1, dorsal j+1, dorsal j); muscles: n dorsal longitudinal, n ventral "
            "longitudinal, n+1 transverse; segment activation j drives compartment j (j = 0 proximal); "
            "the reference arm runs along +x with its dorsal side at +y, gravity along -y"
        ),
    }


def _build_card(model, activation, options, sim, fns, integrator, hashes, prefix) -> dict[str, Any]:
    lay = model.layout
    theta = activation.parameter_values()
    controls = activation.control_values(sim.grid[:-1], lay.n_segments)
    x0 = sim.initial_state()
    u0 = controls[:, :1] if controls.size else np.zeros((0, 1))
    z0 = np.asarray(fns["pressure"](0.0, x0, theta, u0)).ravel()
    wave_rows = describe_parameters(activation.wave, "activation.") if isinstance(activation, TravellingWave) else []
    functions = {}
    for key, fn in fns.items():
        doc = FUNCTION_DOCS[key]
        functions[key] = {
            "name": fn.name(),
            "description": doc["description"],
            "file": f"casadi/{fn.name()}.casadi",
            "c_file": f"c/{prefix}_{next(k for k, v in C_LIBRARIES.items() if key in v)}.c",
            "c_jacobian": f"jac_{fn.name()}" if key in ("dae", "ode") else None,
            "sha256": hashes[fn.name()],
            "sha256_of": "Function.serialize() (equal for the saved and the loaded function)",
            "inputs": [_io(fn, i, False, doc["inputs"][fn.name_in(i)]) for i in range(fn.n_in())],
            "outputs": [_io(fn, i, True, doc["outputs"][fn.name_out(i)]) for i in range(fn.n_out())],
        }
    n_z = lay.n_segments
    return {
        "format": CARD_FORMAT,
        "format_version": CARD_VERSION,
        "prefix": prefix,
        "model": (
            "Planar octopus-arm model of Yekutieli et al., J Neurophysiol 94:1443-1458 (2005): 2(n+1) point "
            "masses in ventral/dorsal pairs, Hill-type or linear muscles, gravity and buoyancy, water drag, "
            "constant-area compartments with the pressures as Lagrange multipliers, index-reduced with "
            "Baumgarte drift control (equations: octo_casadi docs/model.md)"
        ),
        "units": {
            "length": "m",
            "time": "s",
            "mass": "kg",
            "force": "N",
            "pressure": "N/m (planar model: pressure times depth)",
            "area": "m^2",
            "energy": "J",
            "activation": "- (0..1)",
        },
        "versions": {
            "octo_casadi": package_version(),
            "casadi": ca.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
        "layout": _layout_card(model, activation, n_z),
        "numeric": {
            "q0": model.q0.tolist(),
            "x0": x0.tolist(),
            "z0": z0.tolist(),
            "base_points": model.base_points.tolist(),
            "target_area": model.target_area.tolist(),
            "mass": model.mass.tolist(),
            "arm_length": model.params.geometry.length,
            "notes": (
                "x0 = (q0, 0): the initial posture at rest; z0 its consistent pressures; base_points the "
                "clamped (ventral, dorsal) base pair [m]; target_area s_c [m^2]; mass the diagonal of M per "
                "free coordinate [kg]"
            ),
        },
        "activation": {
            "kind": type(activation).__name__,
            "metadata": activation.metadata(),
            "p_values": theta.tolist(),
            "switch_times": activation.switch_times().tolist(),
        },
        "parameters": describe_parameters(model.params) + wave_rows + describe_parameters(options, "solver."),
        "octo_casadi": {"params": asdict(model.params), "activation": activation.metadata(), "solver": asdict(options)},
        "functions": functions,
        "integrator": {
            "name": integrator.name(),
            "solver": options.solver,
            "formulation": "dae" if options.solver == "idas" else "ode",
            "file": f"casadi/{prefix}_integrator.casadi",
            "sha256": None,
            "sha256_of": (
                "the bytes of the .casadi file (a loaded integrator's serialize() differs from the saved one's "
                "in CasADi 3.8, unlike a plain function's)"
            ),
            "signature": str(integrator),
            "t0": 0.0,
            "grid": sim.grid[1:].tolist(),
            "notes": (
                "integrator(x0, z0, p, u) -> xf (n_x x len(grid)): the state at every grid time after t0; u has "
                "one column per grid interval; z0 is a guess for the pressures (IDAS computes consistent ones, "
                "calc_ic)"
            ),
        },
        "simulation": {
            "grid": sim.grid.tolist(),
            "output_index": sim.output_index.tolist(),
            "controls": controls.tolist(),
            "integrator_options": {
                s: integrator_options(
                    options.replace(solver=s), lay.n_q, n_z if s == "idas" else 0, model.params.perturbation
                )
                for s in ("idas", "cvodes")
            },
            "state_order": sim.state_order.tolist(),
            "state_order_notes": (
                f"solver.state_order = {options.state_order!r}: the integrator sees x[state_order] (the saved "
                "integrator does this inside and takes and returns x in the model's order). An integrator built "
                "from the DAE runs in any order; this one makes the sparse LU's factors sparser "
                "(octo_casadi.ordering)"
            ),
        },
        "c": {
            "files": {
                k: {
                    "source": f"c/{prefix}_{k}.c",
                    "header": f"c/{prefix}_{k}.h",
                    "functions": [fns[f].name() for f in v],
                }
                for k, v in C_LIBRARIES.items()
            },
            "compile_shared": f"gcc -O2 -shared -fPIC {prefix}_dae.c -o {prefix}_dae.so -lm",
            "compile_object": f"gcc -O2 -c {prefix}_dae.c -o {prefix}_dae.o",
            "notes": (
                "plain C generated by casadi.CodeGenerator, needs only libm; each function f has f_work, f_n_in, "
                "f_sparsity_in/out, ...; arguments and results are the nonzeros of each input and output "
                "(column-major, CCS for sparse ones); jac_<name> is the Jacobian that casadi.external and the "
                "SUNDIALS integrators use"
            ),
        },
        "files": {},
    }


def _makefile(prefix: str) -> str:
    libs = " ".join(f"{prefix}_{k}.so" for k in C_LIBRARIES)
    objs = " ".join(f"{prefix}_{k}.o" for k in C_LIBRARIES)
    return (
        "# Generated by octo_casadi.export. `make` builds the shared libraries for casadi.external,\n"
        "# `make objects` the static objects to link into a C or C++ program (link with -lm).\n"
        "# The compiler is make's CC (cc unless given: make CC=clang).\nCFLAGS ?= -O2\n\n"
        f"all: {libs}\n\nobjects: {objs}\n\n"
        "%.so: %.c\n\t$(CC) $(CFLAGS) -shared -fPIC $< -o $@ -lm\n\n"
        "%.o: %.c\n\t$(CC) $(CFLAGS) -fPIC -c $< -o $@\n\n"
        f"clean:\n\trm -f {libs} {objs}\n\n.PHONY: all objects clean\n"
    )


def _write_c(directory: Path, name: str, functions: list[ca.Function]) -> list[Path]:
    """Generate <name>.c and <name>.h into ``directory``, atomically (via a temporary directory)."""
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": True})
    for fn in functions:
        gen.add(fn)
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        gen.generate(str(tmp) + os.sep)
        out = []
        for ext in (".c", ".h"):
            os.replace(Path(tmp) / f"{name}{ext}", directory / f"{name}{ext}")
            out.append(directory / f"{name}{ext}")
    return out


def compile_c_source(
    source: str | os.PathLike,
    output: str | os.PathLike | None = None,
    *,
    flags: Sequence[str] = DEFAULT_C_FLAGS,
    shared: bool = True,
) -> tuple[Path, float, bool]:
    """Compile a generated C file with the system compiler: ``cc <flags> -shared -fPIC src -o out -lm``.

    ``output`` defaults to a file in the octo_casadi cache (``$OCTO_CASADI_CACHE/export``) named
    by a hash of the source, the compiler and the flags, so each source compiles once. With
    ``shared=False`` it builds a static object (``-c``). Returns (path, seconds, cached).
    Raises :class:`octo_casadi.codegen.CompilerError`.
    """
    compiler = find_compiler()
    if compiler is None:
        raise CompilerError("no C compiler found (looked for $CC, cc, gcc, clang): install one, or load the .casadi")
    source = Path(source)
    ext = ".so" if shared else ".o"
    if output is None:
        key = "\n".join([_sha256_file(source), compiler, *flags, ext])
        digest = hashlib.sha256(key.encode()).hexdigest()[:20]
        output = cache_dir() / "export" / f"{source.stem}_{digest}{ext}"
        if output.is_file():
            return output, 0.0, True
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    cmd = [compiler, *flags, "-shared", "-fPIC"] if shared else [compiler, *flags, "-fPIC", "-c"]
    with tempfile.TemporaryDirectory(dir=output.parent) as tmp:
        tmp_out = Path(tmp) / output.name
        proc = subprocess.run([*cmd, str(source), "-o", str(tmp_out), "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise CompilerError(f"{compiler} failed on {source}: {proc.stderr[-2000:]}")
        os.replace(tmp_out, output)
    return output, time.perf_counter() - start, False


def _normalise_formats(formats: Iterable[str] | str) -> tuple[str, ...]:
    if isinstance(formats, str):
        formats = [formats]
    out: list[str] = []
    for f in formats:
        for g in EXPORT_FORMATS if f == "all" else (f,):
            if g not in EXPORT_FORMATS:
                raise ParameterError(f"export format = {g!r} is not allowed: use casadi, c, card or all")
            if g not in out:
                out.append(g)
    if not out:
        raise ParameterError("export formats are empty: use casadi, c, card or all")
    return tuple(out)


def export_model(
    params: ArmParameters | None = None,
    activation: Activation | None = None,
    out_dir: str | os.PathLike = "octo_arm_export",
    formats: Iterable[str] | str = EXPORT_FORMATS,
    *,
    options: SolverOptions | None = None,
    prefix: str = "octo_arm",
    compile_c: bool = False,
    flags: Sequence[str] = DEFAULT_C_FLAGS,
) -> ExportResult:
    """Export the model of ``params`` driven by ``activation`` into ``out_dir``.

    Parameters
    ----------
    params : the arm; default: the paper's (20 segments, nonlinear muscles).
    activation : the kind of command compiled into the time-dependent functions; its numeric
        parameters (ac_a, ac_t of a travelling wave: the functions' and the integrator's ``p``)
        and controls are only defaults, recorded in the card. Default: the standard wave.
    out_dir : directory to write (created; files of an earlier export are replaced).
    formats : any of 'casadi' (``.casadi`` files of every function and of the configured
        integrator), 'c' (generated C with headers and a Makefile), 'card' (model_card.json);
        'all' for all three.
    options : solver options of the exported integrator and of the card's output grid;
        default ``SolverOptions()`` (IDAS, rtol 1e-6, 1.5 s).
    prefix : prefix of every function name (and so of every C symbol).
    compile_c : also compile the C files into shared libraries in ``out_dir/c`` (seconds to
        tens of seconds for 20 segments); :func:`load_exported` otherwise compiles on demand.
    flags : compiler flags for ``compile_c``.
    """
    start = time.perf_counter()
    fmts = _normalise_formats(formats)
    if not prefix.isidentifier():
        raise ParameterError(f"prefix = {prefix!r} is not allowed: use a C identifier, e.g. 'octo_arm'")
    options = (options or SolverOptions()).replace(backend="vm")
    activation = activation or TravellingWave()
    model = build_arm_model(params)
    sim = Simulator(activation=activation, options=options, model=model)
    fns = build_export_functions(model, activation, prefix)
    integrator = sim.integrator.function()
    hashes = {fn.name(): function_hash(fn) for fn in fns.values()}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}

    if "casadi" in fmts:
        for fn in fns.values():
            files[f"casadi/{fn.name()}.casadi"] = atomic_write(out / "casadi" / f"{fn.name()}.casadi", fn.save)
        files[f"casadi/{prefix}_integrator.casadi"] = atomic_write(
            out / "casadi" / f"{prefix}_integrator.casadi", integrator.save
        )

    libraries: dict[str, Path] = {}
    compile_time = 0.0
    if "c" in fmts:
        for key in C_LIBRARIES:  # libraries and objects of an earlier export would not match the new sources
            for ext in (".so", ".o"):
                (out / "c" / f"{prefix}_{key}{ext}").unlink(missing_ok=True)
        for key, members in C_LIBRARIES.items():
            functions = [fns[m] for m in members]
            if key in ("dae", "ode"):
                functions.append(fns[key].jacobian())
            for path in _write_c(out / "c", f"{prefix}_{key}", functions):
                files[f"c/{path.name}"] = path

        def write_makefile(tmp: str) -> None:
            Path(tmp).write_text(_makefile(prefix))

        files["c/Makefile"] = atomic_write(out / "c" / "Makefile", write_makefile)
        if compile_c:
            for key in C_LIBRARIES:
                lib, seconds, _ = compile_c_source(
                    out / "c" / f"{prefix}_{key}.c", out / "c" / f"{prefix}_{key}.so", flags=flags
                )
                libraries[key] = lib
                files[f"c/{lib.name}"] = lib
                compile_time += seconds

    card = None
    if "card" in fmts:
        card = _build_card(model, activation, options, sim, fns, integrator, hashes, prefix)
        card["files"] = {name: _sha256_file(path) for name, path in sorted(files.items())}
        card["integrator"]["sha256"] = card["files"].get(card["integrator"]["file"])

        def write_card(tmp: str) -> None:
            Path(tmp).write_text(json.dumps(card, indent=1, allow_nan=False) + "\n")

        files[CARD_NAME] = atomic_write(out / CARD_NAME, write_card)
    return ExportResult(
        directory=out,
        formats=fmts,
        functions=fns,
        integrator=integrator,
        hashes=hashes,
        files=dict(sorted(files.items())),
        card=card,
        libraries=libraries,
        compile_time=compile_time,
        export_time=time.perf_counter() - start,
    )


export = export_model


def export_from_cli(
    config, formats: Sequence[str] | str, out_dir: str | os.PathLike, *, compile_c: bool = False
) -> ExportResult:
    """What ``octo-arm export`` runs: export the arm, wave and solver of a :class:`octo_casadi.config.RunConfig`.

    ``formats`` are any of 'casadi', 'c', 'card', 'all' (as given on the command line).
    Raises :class:`ParameterError` for a bad format and :class:`CompilerError` when
    ``compile_c`` finds no compiler.
    """
    return export_model(
        config.arm, TravellingWave(config.wave), out_dir, formats, options=config.solver, compile_c=compile_c
    )


# ---------------------------------------------------------------------------------------------- load
def _read_card(directory: Path) -> dict[str, Any]:
    path = directory / CARD_NAME
    if not path.is_file():
        raise FileNotFoundError(f"{str(directory)!r} is not an octo_casadi export: it has no {CARD_NAME}")
    try:
        card = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{str(path)!r} is not an octo_casadi model card: not valid JSON ({exc})") from None
    if not isinstance(card, dict) or card.get("format") != CARD_FORMAT:
        raise ValueError(f"{str(path)!r} is not an octo_casadi model card")
    version = card.get("format_version")
    if not isinstance(version, int) or version > CARD_VERSION:
        raise ValueError(f"{str(path)!r} has format_version {version!r}; this octo_casadi reads up to {CARD_VERSION}")
    missing = [k for k in _CARD_KEYS if k not in card]
    if missing:
        raise ValueError(f"{str(path)!r} is an incomplete model card: it lacks {', '.join(missing)}; export again")
    return card


_CARD_KEYS = ("prefix", "integrator", "layout", "numeric", "simulation", "activation", "functions")
"""Top-level entries of the model card that :class:`ExportedSimulator` reads."""


class ExportedSimulator:
    """A simulator rebuilt from an export directory: no model building, only the exported functions.

    Parameters
    ----------
    directory : what :func:`export_model` wrote (needs the card and the 'casadi' or 'c' files).
    backend : 'casadi' (the ``.casadi`` functions, CasADi's virtual machine), 'c' (the
        generated C: the shipped ``c/<name>.so`` if present, else compiled from ``c/<name>.c``
        into the cache), or 'auto' (a shipped library, else the ``.casadi`` files, else the C).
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
        self.card = card = _read_card(self.directory)
        self.prefix = card["prefix"]
        self.solver = solver or card["integrator"]["solver"]
        if self.solver not in ("idas", "cvodes"):
            raise ParameterError(f"solver = {self.solver!r} is not allowed: use 'idas' or 'cvodes'")
        self.kind = "dae" if self.solver == "idas" else "ode"
        self.flags = tuple(flags)
        self.compile_time = 0.0
        self._verified: set[str] = set()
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
        if not path.is_file():
            return False
        rel = path.relative_to(self.directory).as_posix()
        digest = self.card.get("files", {}).get(rel)
        if digest is None:
            return False
        if rel not in self._verified:
            if _sha256_file(path) != digest:
                raise ValueError(
                    f"{path} is not the file the model card describes (sha256 differs): it was modified or "
                    "belongs to another export; export again"
                )
            self._verified.add(rel)
        return True

    def _shipped_library(self, c_key: str) -> Path | None:
        """A compiled library in the export directory that belongs to its C source, if any.

        One the card lists (compiled by ``export_model(compile_c=True)``), or one compiled by the
        user from the exported source afterwards (not older than that source).
        """
        lib = self.directory / "c" / f"{self.prefix}_{c_key}.so"
        source = self.directory / "c" / f"{self.prefix}_{c_key}.c"
        if self._listed(lib):
            return lib.resolve()
        if lib.is_file() and self._listed(source) and lib.stat().st_mtime >= source.stat().st_mtime:
            return lib.resolve()
        return None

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
        shipped = self._shipped_library(c_key)
        if shipped is not None:
            return shipped
        source = self.directory / "c" / f"{self.prefix}_{c_key}.c"
        if not self._listed(source):
            raise FileNotFoundError(
                f"{source} is missing or not part of this export (the model card does not list it): export with "
                "the 'c' format, or use backend='casadi'"
            )
        lib, seconds, _ = compile_c_source(source, flags=self.flags)
        self.compile_time += seconds
        return lib

    # ------------------------------------------------------------------ simulation
    def initial_state(self, q: np.ndarray | None = None, v: np.ndarray | None = None) -> np.ndarray:
        """x0 = (q, v): the exported posture at rest by default; given q, v are projected onto the constraints."""
        if q is None and v is None:
            return self.x0.copy()
        nq = self.layout["n_q"]
        q = self.q0.copy() if q is None else np.array(q, dtype=float)
        v = np.zeros(nq) if v is None else np.array(v, dtype=float)
        constraint = self.function("constraint")
        w = 1.0 / self.mass
        for _ in range(20):
            _, c, G = constraint(q)
            c, G = c.full().ravel(), G.full()
            if np.max(np.abs(c) / self.target_area) < 1e-14:
                break
            q -= w * (G.T @ np.linalg.solve((G * w) @ G.T, c))
        G = constraint(q)[2].full()
        v -= w * (G.T @ np.linalg.solve((G * w) @ G.T, G @ v))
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
