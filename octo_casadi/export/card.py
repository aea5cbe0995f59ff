"""The model card (model_card.json): what an export holds, how to read it, and the checks made when it is read."""

from __future__ import annotations

import json
import platform
from dataclasses import asdict
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..files import package_version
from ..integration.options import integrator_options
from ..model.activation import Activation, TravellingWave
from ..parameters import describe_parameters
from .functions import C_LIBRARIES, FUNCTION_DOCS

__all__ = ["CARD_FORMAT", "CARD_NAME", "CARD_VERSION", "build_card", "read_card"]

CARD_NAME = "model_card.json"
CARD_FORMAT = "octo_casadi.model_card"
CARD_VERSION = 1
"""Version of the card layout; bumped whenever a reader of an older version would misread it."""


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


def build_card(model, activation, options, sim, fns, integrator, hashes, prefix) -> dict[str, Any]:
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
                "(octo_casadi.integration.ordering)"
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


def read_card(directory: Path) -> dict[str, Any]:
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
    try:
        check_card(card)
    except MalformedCard as exc:
        raise ValueError(f"{str(path)!r} is a malformed model card: {exc}; export again") from None
    return card


_CARD_KEYS = (
    "prefix",
    "versions",
    "layout",
    "numeric",
    "activation",
    "octo_casadi",
    "functions",
    "integrator",
    "simulation",
    "files",
)
"""Top-level entries of the model card that :class:`ExportedSimulator` reads."""


class MalformedCard(ValueError):
    """An entry of the model card that the loader reads is missing or of the wrong type or size."""


def _entry(card: dict[str, Any], dotted: str, kind: type | tuple[type, ...]) -> Any:
    """``card[a][b]...`` for ``dotted`` 'a.b...', checked to be a ``kind``."""
    value: Any = card
    for i, key in enumerate(dotted.split(".")):
        if not isinstance(value, dict) or key not in value:
            where = ".".join(dotted.split(".")[:i]) or "the card"
            raise MalformedCard(f"{dotted} is missing ({where} has no {key!r})")
        value = value[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        names = " or ".join(k.__name__ for k in kinds)
        raise MalformedCard(f"{dotted} = {str(value)[:60]!r} is a {type(value).__name__}: it must be a {names}")
    return value


def _count(card: dict[str, Any], dotted: str, low: int) -> int:
    n = _entry(card, dotted, int)
    if n < low:
        raise MalformedCard(f"{dotted} = {n} is out of range: it must be >= {low}")
    return n


def _numbers(card: dict[str, Any], dotted: str, shape: tuple[int, ...]) -> np.ndarray:
    """A numeric array entry of the given shape (-1: any length), finite."""
    value = _entry(card, dotted, list)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise MalformedCard(f"{dotted} holds entries that are not numbers") from None
    if arr.ndim != len(shape) or any(want not in (-1, got) for want, got in zip(shape, arr.shape, strict=True)):
        want = "(" + ", ".join("any" if n == -1 else str(n) for n in shape) + ("," if len(shape) == 1 else "") + ")"
        raise MalformedCard(f"{dotted} has shape {arr.shape}: it must have shape {want}")
    if not np.all(np.isfinite(arr)):
        raise MalformedCard(f"{dotted} holds NaN or Inf")
    return arr


def _relative(dotted: str, name: str) -> None:
    parts = Path(name).parts
    if not parts or Path(name).is_absolute() or ".." in parts:
        raise MalformedCard(f"{dotted} = {name!r} is not a path inside the export directory")


def check_card(card: dict[str, Any]) -> None:
    """Raise :class:`MalformedCard` naming the first entry the loader reads that is missing, of the
    wrong type or of the wrong size (the card's own consistency: n_q = 4 n_segments, x0 of 2 n_q, ...)."""
    prefix = _entry(card, "prefix", str)
    if not prefix.isidentifier():
        raise MalformedCard(f"prefix = {prefix!r} is not a C identifier")
    _entry(card, "versions", dict)
    n = _count(card, "layout.n_segments", 1)
    n_q = _count(card, "layout.n_q", 1)
    if n_q != 4 * n:
        raise MalformedCard(f"layout.n_q = {n_q} does not match layout.n_segments = {n} (n_q = 4 n_segments)")
    n_u, n_p = _count(card, "layout.n_u", 0), _count(card, "layout.n_p", 0)
    names = _entry(card, "layout.p_names", list)
    if len(names) != n_p or not all(isinstance(x, str) for x in names):
        raise MalformedCard(f"layout.p_names must be {n_p} names (layout.n_p)")
    for dotted, shape in (
        ("numeric.q0", (n_q,)),
        ("numeric.x0", (2 * n_q,)),
        ("numeric.base_points", (2, 2)),
        ("numeric.mass", (n_q,)),
        ("numeric.target_area", (n,)),
        ("activation.p_values", (n_p,)),
    ):
        _numbers(card, dotted, shape)
    _entry(card, "activation.metadata", dict)
    _entry(card, "octo_casadi.params", dict)
    _entry(card, "octo_casadi.solver", dict)
    solver = _entry(card, "integrator.solver", str)
    if solver not in ("idas", "cvodes"):
        raise MalformedCard(f"integrator.solver = {solver!r} is not 'idas' or 'cvodes'")
    grid = _numbers(card, "simulation.grid", (-1,))
    if grid.size < 2 or grid[0] != 0.0 or np.any(np.diff(grid) <= 0):
        raise MalformedCard("simulation.grid must rise from 0 in at least two times")
    index = _numbers(card, "simulation.output_index", (-1,))
    if index.size < 1 or np.any(index != np.round(index)) or index.min() < 0 or index.max() >= grid.size:
        raise MalformedCard(f"simulation.output_index must be indices into simulation.grid (0..{grid.size - 1})")
    if "state_order" in card["simulation"]:  # exports from before the card recorded it have none
        _numbers(card, "simulation.state_order", (2 * n_q,))
    intervals = grid.size - 1
    if n_u:
        _numbers(card, "simulation.controls", (n_u, intervals))
    elif _entry(card, "simulation.controls", list):
        raise MalformedCard("simulation.controls must be empty: the command has no controls (layout.n_u = 0)")
    for key in ("dae", "ode", "pressure", "activation", "constraint"):  # what the loader calls
        _entry(card, f"functions.{key}", dict)
    for key in _entry(card, "functions", dict):
        _entry(card, f"functions.{key}", dict)
        _entry(card, f"functions.{key}.name", str)
        _relative(f"functions.{key}.file", _entry(card, f"functions.{key}.file", str))
    for name, digest in _entry(card, "files", dict).items():
        _relative(f"files[{name!r}]", name)
        if not isinstance(digest, str):
            raise MalformedCard(f"files[{name!r}] = {digest!r} is not a sha256 text")
