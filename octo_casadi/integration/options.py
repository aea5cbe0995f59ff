"""What the integrator is told: SUNDIALS options, the step rule, output times, pieces, statistics, advice.

Every integrator of the arm (:class:`octo_casadi.Simulator`, the export loader
:class:`octo_casadi.export.ExportedSimulator`, the sensitivities of
:mod:`octo_casadi.optimal_control.sensitivity`) takes its options from
:func:`integrator_options`, which needs the arm's perturbation: the step rule
(:func:`max_step_size`) cannot be left out by any of them.
"""

from __future__ import annotations

import itertools
import re
from typing import Any

import numpy as np

from ..parameters import PerturbationParameters, SolverOptions

__all__ = [
    "ADVICE",
    "QR_FROM_SEGMENTS",
    "STAT_KEYS",
    "SUMMED_STATS",
    "add_stats",
    "advice",
    "integration_grid",
    "integrator_options",
    "max_step_size",
    "output_times",
    "pieces",
    "resolved_linear_solver",
    "run_stats",
    "sundials_flag",
]

STAT_KEYS = {
    "nsteps": "steps",
    "nfevals": "rhs_evaluations",
    "n_call_jacF": "jacobian_evaluations",
    "nlinsetups": "linear_solver_setups",
    "netfails": "error_test_failures",
    "nncfails": "convergence_failures",
    "nniters": "newton_iterations",
    "hlast": "last_step_size",
    "qlast": "last_order",
    "t_proc_daeF": "residual_cpu_time",
    "t_proc_jacF": "jacobian_cpu_time",
}
"""CasADi's integrator statistics, by the names a Trajectory's ``stats`` gives them."""

SUMMED_STATS = (
    "nsteps",
    "nfevals",
    "n_call_jacF",
    "nlinsetups",
    "netfails",
    "nncfails",
    "nniters",
    "t_proc_daeF",
    "t_proc_jacF",
)
"""Integrator counters that add up over the pieces of a run (the others are those of the last piece)."""

ADVICE = {
    "TOO_MUCH_WORK": "raise SolverOptions.max_num_steps, loosen rtol/atol, or try the other solver",
    "TOO_MUCH_ACC": "loosen rtol/atol: the requested accuracy is below machine precision here",
    "ERR_FAIL": "loosen rtol/atol, lower ac_a, or try the other solver (repeated error-test failures)",
    "CONV_FAIL": "lower ac_a, loosen rtol/atol, or try the other solver (the Newton iteration did not converge)",
    "LSETUP_FAIL": "check the state for an inverted compartment or a muscle of zero length",
    "LSOLVE_FAIL": "check the state for an inverted compartment or a muscle of zero length",
    "RHSFUNC_FAIL": "the model returned NaN or Inf: check for an inverted compartment or zero-length muscle",
    "RES_FAIL": "the model returned NaN or Inf: check for an inverted compartment or zero-length muscle",
}
"""What to try after a SUNDIALS failure, by (part of) its return flag."""

QR_FROM_SEGMENTS = 60
"""'auto' linear solver in the model's state order: CasADi's sparse QR from this many segments on,
its sparse LU below (SolverOptions.linear_solver; measured in docs/performance.md)."""


def sundials_flag(message: str) -> str:
    """The SUNDIALS return flag named in a CasADi integrator error, e.g. 'IDA_TOO_MUCH_WORK'."""
    match = re.search(r'returned "?([A-Z_]+)"?', message)
    return match.group(1) if match else "unknown"


def advice(flag: str) -> str:
    """What to try after a failure with SUNDIALS flag ``flag`` (see :data:`ADVICE`)."""
    return next((text for key, text in ADVICE.items() if key in flag), "loosen rtol/atol or try the other solver")


def resolved_linear_solver(options: SolverOptions, n_segments: int) -> str:
    """The linear solver the integrator uses: ``options.linear_solver`` with 'auto' resolved.

    In nested-dissection order the sparse LU stays the cheaper at every resolution (at 80
    segments 0.82 of the QR's instructions per step); in the model's order its factors fill
    in, and the QR, which orders its columns itself, is the cheaper from 60 segments on.
    """
    if options.linear_solver != "auto":
        return options.linear_solver
    if options.state_order == "model" and n_segments >= QR_FROM_SEGMENTS:
        return "qr"
    return "csparse"


def max_step_size(perturbation: PerturbationParameters) -> float | None:
    """The longest step [s] the integrator may take while the arm is perturbed; None without a perturbation.

    Our choice: half the window's ramp (half its duration without a ramp). An arm at rest lets
    IDAS take long steps, which could step over a short pulse unseen.
    """
    if perturbation.kind == "none":
        return None
    return 0.5 * (perturbation.ramp if perturbation.ramp > 0 else perturbation.duration)


def integrator_options(
    options: SolverOptions, n_q: int, n_z: int, perturbation: PerturbationParameters
) -> dict[str, Any]:
    """CasADi/SUNDIALS options for an integrator of the arm (model's state order; ``n_z`` 0 for the ODE).

    ``perturbation`` is the arm's (``params.perturbation``): while one is set the step is capped
    (:func:`max_step_size`).
    """
    opts: dict[str, Any] = {
        "abstol": options.atol,
        "reltol": options.rtol,
        "max_num_steps": options.max_num_steps,
        "max_order": float(options.max_order),
        "linear_solver": resolved_linear_solver(options, n_q // 4),
        "disable_internal_warnings": True,
    }
    if options.solver == "idas":
        # Per-component absolute tolerances: positions atol, velocities atol / time scale,
        # pressures (outside the error test anyway). CasADi's CVODES interface takes only a
        # scalar, so CVODES holds the velocities to atol itself.
        abstolv = [options.atol] * n_q + [options.atol / options.velocity_time_scale] * n_q + [1.0] * n_z
        opts.update({"calc_ic": True, "suppress_algebraic": True, "abstolv": abstolv})
    cap = max_step_size(perturbation)
    if cap is not None:
        opts["max_step_size"] = cap
    return opts


def output_times(options: SolverOptions) -> np.ndarray:
    """The output grid [s]: from 0 to the duration in equal steps of at most ``options.output_step``."""
    n = max(1, int(np.ceil(options.duration / options.output_step - 1e-9)))
    return np.linspace(0.0, options.duration, n + 1)


def integration_grid(outputs: np.ndarray, switch_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The integration grid (the output times and the command's switch times inside them) [s], and
    the index of each output time in it."""
    duration = float(outputs[-1])
    switches = np.asarray(switch_times, dtype=float)
    switches = switches[(switches > 0.0) & (switches < duration)]
    grid = np.sort(np.concatenate([outputs, switches]))
    grid = grid[np.concatenate([[True], np.diff(grid) > 0.0])]  # np.unique, without its import of numpy.ma
    return grid, np.searchsorted(grid, outputs)


def pieces(grid: np.ndarray, every: float) -> list[tuple[int, int]]:
    """Index ranges (start, end) of the integration grid, each about ``every`` [s] long (one piece if 0).

    A piece ends at the first grid time at or after each multiple of ``every``, so the pieces depend
    on the options alone and a rerun splits the run the same way.
    """
    last = len(grid) - 1
    if every <= 0.0:
        return [(0, last)]
    multiple = np.floor(grid / every * (1.0 + 1e-12))  # the multiples of ``every`` a grid time has reached
    ends = np.flatnonzero(np.diff(multiple) > 0) + 1
    bounds = [0, *(int(i) for i in ends if i < last), last]
    return list(itertools.pairwise(bounds))


def add_stats(total: dict[str, Any], piece: dict[str, Any]) -> None:
    """Add one integrator call's statistics to a run's: counters add up, the rest is the latest."""
    summed = {k: total.get(k, 0) + piece.get(k, 0) for k in SUMMED_STATS}
    total.update(piece)
    total.update(summed)


def run_stats(raw: dict[str, Any]) -> dict[str, Any]:
    """A run's statistics, by :data:`STAT_KEYS`' names, from CasADi's (``raw``)."""
    stats = {new: raw.get(old) for old, new in STAT_KEYS.items() if old in raw}
    return {k: (float(v) if isinstance(v, float) else v) for k, v in stats.items()}
