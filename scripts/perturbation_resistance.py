"""Perturbation resistance (Y05 part II's prediction): higher amplitude, same kinematics, smaller deviation.

For one kinematic plan (a travelling wave with ac_t = T*, the arm extended by T*), find the
minimal amplitude a* (octo_casadi.optimal_control), then run the reach at six amplitudes
spaced geometrically from a* to 1, with and without a lateral force pulse on the distal half.
Reports, per amplitude: the extension time and the largest distance of any mass from the a*
run without perturbation (how much the kinematics change), and the largest distance between
the perturbed and unperturbed runs of that amplitude (how much the pulse deviates the arm),
when it is largest, and what is left of it at T* and at the end of the run (T* + 0.5 s).

    python scripts/perturbation_resistance.py            # 10 segments (about 20 s with compilation)
    python scripts/perturbation_resistance.py --quick    # 4 segments, CI-sized (a few seconds)

Writes docs/optimal_control/<name>.json and <name>.png: name perturbation (10 segments),
perturbation_quick (--quick) or --name; --out changes the directory.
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
from tqdm import tqdm  # noqa: E402

import octo_casadi as oc  # noqa: E402
from octo_casadi.cli import run_guarded  # noqa: E402
from octo_casadi.integration.interrupt import kept_on_interrupt  # noqa: E402
from octo_casadi.parameters import PerturbationParameters  # noqa: E402
from octo_casadi.plotting import save_figure  # noqa: E402
from octo_casadi.trajectory import atomic_write, check_output_directory, software_versions  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "optimal_control"
POINTS = 6


def deviation(a: oc.Trajectory, b: oc.Trajectory) -> np.ndarray:
    """Largest distance of any mass between two runs at each common output time [m]."""
    k = min(len(a.t), len(b.t))
    d = np.hypot(*(a.ventral[:k] - b.ventral[:k]).transpose(2, 0, 1))
    e = np.hypot(*(a.dorsal[:k] - b.dorsal[:k]).transpose(2, 0, 1))
    return np.maximum(d.max(axis=1), e.max(axis=1))


def _fmt(t: float | None) -> str:
    return "never" if t is None else f"{t:.3f} s"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="CI-sized: 4 segments, rtol 1e-5")
    p.add_argument("--segments", type=int, help="override the number of segments")
    p.add_argument("--target-time", type=float, default=0.8, help="T* = ac_t of the kinematic plan [s]")
    p.add_argument("--force", type=float, default=0.01, help="lateral pulse force [N] (distal half)")
    p.add_argument("--pulse-start", type=float, default=0.4, help="pulse start as a fraction of T* (default 0.4)")
    p.add_argument("--name", help="output file stem (default perturbation[_quick])")
    p.add_argument("--out", type=Path, default=OUT, help=f"output directory (default {OUT})")
    args = p.parse_args()
    check_output_directory(args.out, "--out")
    name = args.name or ("perturbation_quick" if args.quick else "perturbation")
    n = args.segments if args.segments is not None else (4 if args.quick else 10)
    T = args.target_time
    solver = oc.SolverOptions(rtol=1e-5 if args.quick else 1e-6, atol=1e-7 if args.quick else 1e-8)
    base = oc.ArmParameters()
    base = base.replace(geometry=base.geometry.replace(n_segments=n))
    # the pulse is checked before the minimal amplitude is sought (that takes a while)
    pulse = PerturbationParameters(
        kind="pulse", force_y=args.force, start=args.pulse_start * T, duration=0.05, ramp=0.005
    )
    perturbed = base.replace(perturbation=pulse)
    start = time.perf_counter()
    best = oc.minimal_amplitude(T, base, solver_options=solver)
    if not best.ok:
        raise SystemExit(f"perturbation_resistance: no minimal amplitude for T* = {T} s: {best.message}")
    run_opts = solver.replace(duration=T + 0.5, backend="compiled" if oc.codegen.find_compiler() else "vm")
    rows, reference = [], None
    amplitudes = np.geomspace(max(best.ac_a, 1e-3), 1.0, POINTS)
    with kept_on_interrupt(args.out / f"{name}.json", rows, "amplitudes' rows"):
        for a in tqdm(amplitudes, desc="amplitudes", unit="point"):
            a, f = float(a), float(a / best.ac_a)
            wave = oc.TravellingWave(ac_a=a, ac_t=best.ac_t)
            free = oc.simulate(base, wave, run_opts)
            pushed = oc.simulate(perturbed, wave, run_opts)
            reference = reference or free
            gap = deviation(pushed, free)
            rows.append(
                {
                    "factor": f,
                    "ac_a": a,
                    "extension_time": oc.extension_time(free),
                    "kinematic_change": float(deviation(free, reference).max() / base.geometry.length),
                    "deviation": float(gap.max() / base.geometry.length),
                    "deviation_time": float(free.t[int(np.argmax(gap))]),
                    "deviation_at_target": float(gap[np.searchsorted(free.t, T)] / base.geometry.length),
                    "deviation_at_end": float(gap[-1] / base.geometry.length),
                    "status": [free.status, pushed.status],
                }
            )
            tqdm.write(
                f"a = {a:.4f} ({f:.3g} a*): extended at {_fmt(rows[-1]['extension_time'])}, kinematics change "
                f"{rows[-1]['kinematic_change']:.3g} L, pulse deviation {rows[-1]['deviation']:.3g} L "
                f"(largest at {rows[-1]['deviation_time']:.3f} s; {rows[-1]['deviation_at_target']:.3g} L at T*)"
            )
    data = {
        "segments": n,
        "target_time": T,
        "minimal_amplitude": best.to_dict(),
        "pulse": {"force_y": args.force, "start": pulse.start, "duration": pulse.duration, "region": pulse.region},
        "rows": rows,
        "wall_time": time.perf_counter() - start,
        "versions": software_versions(),
        "command": " ".join(["python", "scripts/perturbation_resistance.py", *sys.argv[1:]]),
    }
    body = json.dumps(data, indent=1)
    atomic_write(args.out / f"{name}.json", lambda tmp: Path(tmp).write_text(body))
    fig, ax = plt.subplots(figsize=(5, 3.5), constrained_layout=True)
    amps = [r["ac_a"] / best.ac_a for r in rows]
    ax.plot(amps, [r["deviation"] for r in rows], "o-", label="deviation caused by the pulse")
    ax.plot(amps, [r["kinematic_change"] for r in rows], "s--", label="change of the unperturbed movement")
    ax.set_xlabel("amplitude / minimal amplitude a*")
    ax.set_ylabel("largest distance of a mass / arm length")
    ax.set_title(f"{n} segments, T* = ac_t = {T:g} s, {args.force * 1e3:g} mN pulse")
    ax.legend()
    save_figure(fig, args.out / f"{name}.png")
    print(f"wrote {args.out / (name + '.json')} in {data['wall_time']:.0f} s")


if __name__ == "__main__":
    sys.exit(run_guarded("perturbation_resistance", main))
