"""## What each choice buys: the standard reach with the default simulator, one numerical choice (or
model detail) changed at a time."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import octo_casadi as oc

from .common import arm, error_over_length

if TYPE_CHECKING:
    from .runner import Run


def measure(run: Run) -> None:
    rec, wave, n_std, opts, ours, ref_for = run.rec, run.wave, run.n_std, run.opts, run.ours, run.ref_for
    default_backend = run.default_backend
    # 3. what each numerical choice buys (standard reach, IDAS)
    p0 = arm("nonlinear", n_std)
    nl = p0.muscle.nonlinear
    levers = {
        "default": (p0, opts(backend=default_backend)),
        "velocity atol = atol (time scale 1 s)": (p0, opts(backend=default_backend, velocity_time_scale=1.0)),
        "F_v smoothed, eps 0.01": (
            p0.replace(muscle=p0.muscle.replace(nonlinear=nl.replace(force_velocity_smoothing=0.01))),
            opts(backend=default_backend),
        ),
        "F_v smoothed, eps 0.05": (
            p0.replace(muscle=p0.muscle.replace(nonlinear=nl.replace(force_velocity_smoothing=0.05))),
            opts(backend=default_backend),
        ),
        "BDF order <= 3": (p0, opts(backend=default_backend, max_order=3)),
        "BDF order <= 4": (p0, opts(backend=default_backend, max_order=4)),
        "SX virtual machine": (p0, opts(backend="vm")),
        "sparse QR linear solver": (p0, opts(backend=default_backend, linear_solver="qr")),
        "dense LU linear solver": (p0, opts(backend=default_backend, linear_solver="lapacklu")),
        "state order of the model (base to tip)": (p0, opts(backend=default_backend, state_order="model")),
        "in pieces of 0.5 s (octo-arm simulate's default)": (p0, opts(backend=default_backend, restart_every=0.5)),
        "no passive viscosity (Eq. 10 exactly)": (
            p0.replace(muscle=p0.muscle.replace(nonlinear=nl.replace(passive_damping=0.0))),
            opts(backend=default_backend),
        ),
    }
    for name, (params, options) in levers.items():
        result = ours(params, options)
        # smoothing changes the model: report its distance from the faithful model's reference too
        result["distance_from_faithful_reference_over_L"] = (
            error_over_length(oc.simulate(params, wave, opts(rtol=1e-10, atol=1e-12)).points, ref_for(p0))
            if params != p0
            else 0.0
        )
        rec.put("levers", name, result)
    run.bar.update()


def levers_section(data: dict[str, Any]) -> list[str]:
    """The table of what each choice buys."""
    c = data["cases"]
    lines = [
        "",
        "## What each choice buys",
        "",
        "Standard reach with the default simulator, changing one thing at a time. 'Model change' is the "
        "distance of the changed model's own tight reference from the faithful model's.",
        "",
        "| variant | wall [s] | steps | rhs evals | error / L | model change / L |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, r in c["levers"].items():
        lines.append(
            f"| {name} | {r['wall_time_s']:.3f} | {r['steps']} | {r['rhs_evaluations']} | "
            f"{r['error_over_L']:.1e} | {r['distance_from_faithful_reference_over_L']:.1e} |"
        )
    return lines
