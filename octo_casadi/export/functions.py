"""The exported functions of the model and their documentation (names, units, meaning of every input and output)."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import casadi as ca

from ..codegen import dynamics_function
from ..formulation import build_dae, build_ode
from ..model.activation import Activation

__all__ = ["C_LIBRARIES", "FUNCTION_DOCS", "build_export_functions", "function_hash", "sha256_file", "sha256_text"]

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


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def function_hash(fn: ca.Function) -> str:
    """sha256 of ``fn.serialize()``: equal for a function and its saved-and-loaded copy."""
    return sha256_text(fn.serialize())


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
