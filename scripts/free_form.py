"""Free-form activation: is the least-effort command a proximal-to-distal stiffening wave?

Finds the minimal sigmoid wave for T* (octo_casadi.optimal_control.minimal_amplitude), then
the least-effort piecewise-constant field a_i(t) that extends the arm by the same T*
(solve_free_form, single shooting with adjoint sensitivities), started from that wave.
Reports both efforts, the field's front times and speed, and draws the field as an image.

    python scripts/free_form.py                  # 8 segments, 8 intervals
    python scripts/free_form.py --quick          # 4 segments, 4 intervals (CI-sized)
    python scripts/free_form.py --segments 20 --intervals 10   # the paper's arm (long)

Writes docs/optimal_control/free_form[_quick].json and .png.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import octo_casadi as oc  # noqa: E402
from octo_casadi.cli import positive_int, run_guarded  # noqa: E402
from octo_casadi.integration.interrupt import kept_on_interrupt  # noqa: E402
from octo_casadi.optimal_control import AmplitudeOptions, solve_free_form  # noqa: E402
from octo_casadi.plotting import save_figure  # noqa: E402
from octo_casadi.trajectory import atomic_write, check_output_directory, software_versions  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "optimal_control"


def _g(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3g}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="CI-sized: 4 segments, 4 intervals, rtol 1e-5")
    p.add_argument("--segments", type=int, help="number of segments (default 8; 4 with --quick)")
    p.add_argument("--intervals", type=positive_int, help="time intervals K (default 8; 4 with --quick)")
    p.add_argument("--target-time", type=float, default=0.6, help="T* [s] (default 0.6)")
    p.add_argument("--max-iter", type=positive_int, default=150, help="IPOPT iteration limit (default 150)")
    p.add_argument("--name", help="output file stem (default free_form[_quick])")
    p.add_argument("--out", type=Path, default=OUT, help=f"output directory (default {OUT})")
    args = p.parse_args()
    check_output_directory(args.out, "--out")
    n = args.segments if args.segments is not None else (4 if args.quick else 8)
    K = args.intervals if args.intervals is not None else (4 if args.quick else 8)
    T = args.target_time
    solver = oc.SolverOptions(rtol=1e-5 if args.quick else 1e-6, atol=1e-7 if args.quick else 1e-8)
    arm = oc.ArmParameters()
    arm = arm.replace(geometry=arm.geometry.replace(n_segments=n))
    start = time.perf_counter()
    wave = oc.minimal_amplitude(T, arm, solver_options=solver)
    if not wave.ok:
        raise SystemExit(f"free_form: no minimal wave for T* = {T} s: {wave.message}")
    t_wave = time.perf_counter() - start
    name = args.name or ("free_form_quick" if args.quick else "free_form")
    print(f"minimal wave a* = {wave.ac_a:.4g} ({t_wave:.0f} s); IPOPT on the free-form field ...", flush=True)
    with kept_on_interrupt(args.out / f"{name}.json", {"wave": wave.to_dict()}, "minimal wave's numbers"):
        result = solve_free_form(
            T,
            arm,
            intervals=K,
            wave=oc.WaveParameters(ac_a=wave.ac_a, ac_t=wave.ac_t),
            solver_options=solver,
            options=AmplitudeOptions(max_iter=args.max_iter),
        )
    data = {
        "segments": n,
        "intervals": K,
        "target_time": T,
        "wave": wave.to_dict(),
        "wave_time": t_wave,
        "free_form": result.to_dict(),
        "effort_ratio": result.effort / result.wave_effort,
        "versions": software_versions(),
        "command": " ".join(["python", "scripts/free_form.py", *sys.argv[1:]]),
    }
    body = json.dumps(data, indent=1)
    atomic_write(args.out / f"{name}.json", lambda tmp: Path(tmp).write_text(body))
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True, sharey=True)
    from octo_casadi.optimal_control import wave_field

    start_field = wave_field(oc.WaveParameters(ac_a=wave.ac_a, ac_t=wave.ac_t), result.times, T / K, n)
    vmax = max(result.activation.max(), start_field.max())
    for ax, field, title in (
        (axes[0], start_field, f"minimal wave (effort {result.wave_effort:.3g} s)"),
        (axes[1], result.activation, f"least effort (effort {result.effort:.3g} s, {result.status})"),
    ):
        im = ax.imshow(
            field.T, origin="lower", aspect="auto", extent=(0, T, 0.5, n + 0.5), vmin=0, vmax=vmax, cmap="viridis"
        )
        ax.set_xlabel("time [s]")
        ax.set_title(title, fontsize=9)
    axes[0].set_ylabel("segment (1 = base)")
    if result.front_time is not None:
        axes[1].plot(result.front_time, np.arange(1, n + 1), "w.", label="half-maximum time")
        axes[1].legend(fontsize=7, loc="lower right")
    fig.colorbar(im, ax=axes, label="activation")
    save_figure(fig, args.out / f"{name}.png")
    print(
        f"wave a* = {wave.ac_a:.4g}: effort {result.wave_effort:.4g} s; free form: effort {result.effort:.4g} s "
        f"({data['effort_ratio']:.2f} of the wave), {result.status}, {result.iterations} iterations, front speed "
        f"{_g(result.front_speed)} segments/s (correlation {_g(result.front_correlation)}); {result.wall_time:.0f} s"
    )


if __name__ == "__main__":
    sys.exit(run_guarded("free_form", main))
