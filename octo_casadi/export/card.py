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
    return card


_CARD_KEYS = ("prefix", "integrator", "layout", "numeric", "simulation", "activation", "functions")
"""Top-level entries of the model card that :class:`ExportedSimulator` reads."""
