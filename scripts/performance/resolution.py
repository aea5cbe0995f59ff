"""## Cost against arm resolution: the default simulator at 10-80 segments, and its subsections: the
paper's method against resolution (:mod:`.paper_method`), the linear solver, the state order, and
the instructions per step (:mod:`.instructions`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import octo_casadi as oc
from octo_casadi.integration.options import resolved_linear_solver
from octo_casadi.integration.ordering import factor_fill, state_order

from .common import STATE_ORDERS, arm, lightly_damped_modes
from .instructions import instruction_section
from .paper_method import baseline_segments_section

if TYPE_CHECKING:
    from .runner import Run


def measure(run: Run) -> None:
    """The default simulator, the linear solver and the state order at each of ``run.segments``."""
    rec, wave, segments, opts = run.rec, run.wave, run.segments, run.opts
    ours, ours_interleaved, default_backend = run.ours, run.ours_interleaved, run.default_backend
    # 2. cost against arm resolution (the default simulator), and nonlinear against linear
    for n in segments:
        row, kept = {}, []
        for model in ("nonlinear", "linear"):
            row[model] = ours(arm(model, n), opts(backend=default_backend), keep=kept)
        # the least damped fast mode of the extended arm: what sets the step size once it is still
        row["modes"] = lightly_damped_modes(kept[0], wave.wave.ac_a, count=1)
        rec.put("segments", str(n), row)
        run.bar.update()

    # 2b. the linear solver against arm resolution: csparse (factors in the order given, pressures
    # last) and qr (orders its columns itself), timed alternately; 'auto' picks between them
    for n in segments:
        params = arm("nonlinear", n)
        lu, qr = ours_interleaved(
            [params, params],
            [opts(backend=default_backend, linear_solver=ls) for ls in ("csparse", "qr")],
            runs=2 if n >= 80 else None,
        )
        rec.put("linear_solver", str(n), {"csparse": lu, "qr": qr, "auto": resolved_linear_solver(opts(), n)})
    run.bar.update()

    # 2c. the state order against arm resolution: the model's (base to tip) and nested dissection,
    # timed alternately, with the nonzeros of the sparse LU's factors of the Newton matrix in each
    for n in segments:
        params = arm("nonlinear", n)
        dae = oc.build_dae(oc.build_arm_model(params), wave).dae
        row = {}
        timed = ours_interleaved(
            [params, params],
            [opts(backend=default_backend, state_order=k) for k in STATE_ORDERS],
            runs=3 if n >= 80 else None,
        )
        for kind, result in zip(STATE_ORDERS, timed, strict=True):
            row[kind] = dict(result, factor_nonzeros=factor_fill(dae, state_order(kind, n)))
        rec.put("state_order", str(n), row)
    run.bar.update()


def resolution_section(data: dict[str, Any]) -> list[str]:
    """The tables of cost against resolution, with the subsections that were measured."""
    c = data["cases"]
    st = data["settings"]
    lines = [
        "",
        "## Cost against arm resolution",
        "",
        "The default simulator (IDAS, compiled C when a compiler is present). Mode: the least damped "
        "lateral mode faster than 100 rad/s of the extended nonlinear arm at its final state (see 'Where the "
        "steps go'); steps per period: the nonlinear run's steps over the number of its periods in the reach. "
        "Per step: the nonlinear run's wall time over its steps; residual and Jacobian: the share of "
        "that wall time CasADi spent in those calls (the rest is linear solves and the integrator itself):",
        "",
        "| segments | nonlinear [s] | steps | linear [s] | steps | nonlinear / linear | "
        "cost / previous row | error / L | mode [Hz] | damping ratio | steps per period | per step [us] | "
        "residual | Jacobian |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    prev = None
    for n, row in c["segments"].items():
        nl_, li = row["nonlinear"], row["linear"]
        ratio = "" if prev is None else f"{nl_['wall_time_s'] / prev:.2f}"
        mode = (row.get("modes") or [None])[0]
        if mode:
            mode_cells = (
                f"{mode['frequency_Hz']:.0f} | {mode['damping_ratio']:.4f} | "
                f"{nl_['steps'] / (mode['frequency_Hz'] * st['duration_s']):.0f}"
            )
        else:
            mode_cells = "- | - | -"
        wall = nl_["wall_time_s"]
        lines.append(
            f"| {n} | {wall:.3f} | {nl_['steps']} | {li['wall_time_s']:.3f} | {li['steps']} | "
            f"{wall / li['wall_time_s']:.2f} | {ratio} | {nl_['error_over_L']:.1e} | {mode_cells} | "
            f"{1e6 * wall / nl_['steps']:.1f} | {nl_.get('residual_time_s', 0.0) / wall:.0%} | "
            f"{nl_.get('jacobian_time_s', 0.0) / wall:.0%} |"
        )
        prev = wall
    lines += baseline_segments_section(data)
    if c.get("linear_solver"):
        lines += [
            "",
            "### The linear solver against resolution",
            "",
            "Nonlinear standard reach in the default (nested-dissection) state order, CasADi's sparse LU "
            "(`csparse`, which factors in the order given, pressures last) and sparse QR (`qr`, which orders "
            "the columns itself), their runs alternated; `auto`, the default, takes the one in the last column "
            "(in the model's state order it takes `qr` from 60 segments on, see 'Instructions per step'):",
            "",
            "| segments | csparse [s] | steps | qr [s] | steps | qr / csparse | auto |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | --- |",
        ]
        for n, row in c["linear_solver"].items():
            lu, qr = row["csparse"], row["qr"]
            lines.append(
                f"| {n} | {lu['wall_time_s']:.3f} | {lu['steps']} | {qr['wall_time_s']:.3f} | {qr['steps']} | "
                f"{qr['wall_time_s'] / lu['wall_time_s']:.2f} | {row['auto']} |"
            )
    if c.get("state_order"):
        lines += [
            "",
            "### The state order against resolution",
            "",
            "Nonlinear standard reach with the default linear solver, the integrator's state in the model's "
            "order (base to tip) and in nested-dissection order of the mass pairs (`SolverOptions.state_order`, "
            "`octo_casadi.integration.ordering`; the default), their runs alternated. Factor nonzeros: L + U of the "
            "sparse LU of the Newton matrix in that order, pressures last (`ordering.factor_fill`). Per step: "
            "wall time over steps (the step counts differ by roundoff only):",
            "",
            "| segments | model order [s] | per step [us] | factor nonzeros | nested dissection [s] | per step [us] | "
            "factor nonzeros | time per step, nested / model | nonzeros, nested / model |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for n, row in c["state_order"].items():
            mo, nd = row["model"], row["nested_dissection"]
            per_m, per_n = mo["wall_time_s"] / mo["steps"], nd["wall_time_s"] / nd["steps"]
            lines.append(
                f"| {n} | {mo['wall_time_s']:.3f} | {1e6 * per_m:.1f} | {mo['factor_nonzeros']} | "
                f"{nd['wall_time_s']:.3f} | {1e6 * per_n:.1f} | {nd['factor_nonzeros']} | {per_n / per_m:.2f} | "
                f"{nd['factor_nonzeros'] / mo['factor_nonzeros']:.2f} |"
            )
    lines += instruction_section(data)
    return lines
