"""Curve sensitivity: each claim of docs/reproduction.md rerun under every F_a x F_p combination.

Y05 fits its nonlinear force-length curves to unpublished data, so ours are a choice
(``muscle.nonlinear.active_curve`` and ``passive_curve``, docs/model.md). This script reruns the
reproduction's claims (Figs. 7-10, the drag balance, part II's amplitude-time relation) with each of
the 3 x 3 combinations and says, per claim and combination, the measured value and whether the claim
holds by the criterion stated in :data:`CLAIMS`. Writes docs/reproduction/curve_sensitivity.json:
``{"variants": [...], "claims": [{"claim": ..., "criterion": ..., "results": {variant: {"value": ...,
"holds": bool}}}], "size": {...}}``.

Reduced size (every claim, every variant): 16 segments, 1.5 s runs (1.0 s for the amplitude
bisections), the virtual-machine backend (each variant is a different model; at this size a run takes
about a second and compiling one some 14 s), Fig. 8C with ac_t in {0.6, 0.8, 1.0, 1.2} s, Fig. 9 with
three drag points (c_per 4x, c_tan 4x, both 0) against the standard, Fig. 10 with L:T 0.5 and 2 and
D:V 2, part II with a*(T*) by bisection on plain simulations (to 5e-4) at T* = 0.6 and 1.0 s.
``--quick``: 10 segments, 1.2 s, the diagonal variants only. Each finished variant is kept in
out/curve_sensitivity/ and a rerun resumes from there.
"""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path
from typing import Any

import _repro
import numpy as np
from scipy.integrate import trapezoid
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.analysis import bend_point, drag_work, psi
from octo_casadi.cli import run_guarded
from octo_casadi.optimal_control.amplitude import AmplitudeProblem
from octo_casadi.trajectory import atomic_write, json_clean

ACTIVE = ("quartic", "parabola", "gaussian")
PASSIVE = ("cubic", "exponential", "toe_linear")
DEFAULT_VARIANT = "quartic+cubic"
AC_T = (0.6, 0.8, 1.0, 1.2)
T_STAR = (0.6, 1.0)

CLAIMS: dict[str, str] = {
    "fig7_bend_travels_base_to_tip": "the bend starts within 0.3 of the arm from the base and ends beyond 0.9",
    "fig7_bend_path_almost_straight": "largest deviation of the bend's path from its chord < 10% of the chord",
    "fig7_phase1_minor_decrease": "phase 1's decrease of V_tan < 25% of its initial value",
    "fig7_phase2_monotonic": "at least 80% of phase 2's output steps rise",
    "fig7_phase3_plateau": "mean V_tan over the last quarter of phase 3 >= 75% of the peak",
    "fig7_arm_extends": "straightness reaches 0.95 within the run (value: the extension time [s])",
    "fig7_models_almost_identical": "Psi(linear, this nonlinear) < Psi(c_per 4x, standard), the drag change "
    "docs/reproduction.md section 5 counts as a visibly different movement",
    "fig8c_peak_falls_with_ac_t": "the peak V_tan falls strictly from ac_t = 0.6 to 1.2 s (values: peaks [m/s])",
    "fig8c_time_to_peak_varies": "the time to peak spans more than 0.05 s over ac_t = 0.6-1.2 s (value: span [s])",
    "fig9_c_per_4x_smaller_than_c_tan_4x": "Psi(c_per 4x) < Psi(c_tan 4x) (values: the two Psi)",
    "fig9_both_zero_largest": "Psi(both 0) exceeds Psi(c_per 4x) and Psi(c_tan 4x)",
    "fig10_stronger_longitudinal_shorter": "final length at L:T = 2 < 1 < 0.5 (values: % of the 1:1 length)",
    "fig10_length_range_90_110": "final lengths at L:T = 0.5 and 2 within 88-112% of 1:1 (Y05 90-110%, 2 points slack)",
    "fig10_dv2_curves_up_not_curl": "at D:V = 2 the centre line turns dorsally by 0-180 deg (value: turning [rad])",
    "drag_balance_almost_same": "integrated |tangential| / |perpendicular| drag force in [0.8, 1.25]",
    "partII_amplitude_time_tied": "a*(0.6 s) > a*(1.0 s) (values: the two a*, bisection)",
}


def variant_params(variant: str, n: int, **changes: Any) -> oc.ArmParameters:
    active, passive = variant.split("+")
    base = _repro.arm(n)
    nl = base.muscle.nonlinear.replace(active_curve=active, passive_curve=passive)
    params = base.replace(muscle=base.muscle.replace(nonlinear=nl))
    if "drag" in changes:
        params = params.replace(drag=params.drag.replace(**changes["drag"]))
    if "muscle" in changes:
        params = params.replace(muscle=params.muscle.replace(**changes["muscle"]))
    return params


def drag_ratio(traj: oc.Trajectory) -> float:
    """Time integral of the summed tangential drag magnitudes over the perpendicular ones (the whole run)."""
    dw = drag_work(traj)
    t = dw.t

    def integral(part: str) -> float:
        f = np.asarray(getattr(dw, f"force_{part}"))
        return float(trapezoid(np.linalg.norm(f.reshape(len(t), -1, 2), axis=2).sum(axis=1), t))

    return integral("tangential") / integral("perpendicular")


def measure_variant(variant: str, n: int, duration: float, linear: oc.Trajectory, bar) -> dict[str, Any]:
    """Every claim's value and verdict for one curve combination."""
    opts = oc.SolverOptions(duration=duration)

    def run(ac_t: float = 1.0, **changes: Any) -> oc.Trajectory:
        traj = oc.simulate(variant_params(variant, n, **changes), oc.TravellingWave(ac_t=ac_t), opts)
        bar.update(1)
        return traj

    out: dict[str, Any] = {}
    std = run()
    s = _repro.reach_summary(std)
    if std.status != "success":
        return {c: {"value": f"run failed: {std.message}", "holds": False} for c in CLAIMS}
    out["fig7_bend_travels_base_to_tip"] = (
        [s["bend_start_fraction"], s["bend_end_fraction"]],
        s["bend_start_fraction"] is not None and s["bend_start_fraction"] <= 0.3 and s["bend_end_fraction"] >= 0.9,
    )
    dev = s["bend_path_deviation"]
    out["fig7_bend_path_almost_straight"] = (dev, dev is not None and dev < 0.10)
    dec = s.get("phase1_decrease")
    rel = dec / s["initial_velocity"] if dec is not None and s["initial_velocity"] else None
    out["fig7_phase1_minor_decrease"] = (rel, rel is not None and rel < 0.25)
    mono = s.get("phase2_monotonic_fraction")
    out["fig7_phase2_monotonic"] = (mono, mono is not None and mono >= 0.8)
    end = s.get("phase3_end_ratio")
    out["fig7_phase3_plateau"] = (end, end is not None and end >= 0.75)
    out["fig7_arm_extends"] = (s["extension_time"], s["extension_time"] is not None)

    per4 = run(drag={"c_per": 4 * 1.013})
    tan4 = run(drag={"c_tan": 4 * 0.0256})
    zero = run(drag={"c_per": 0.0, "c_tan": 0.0})
    psi_per4, psi_tan4, psi_zero = psi(per4, std), psi(tan4, std), psi(zero, std)
    psi_models = psi(linear, std)
    out["fig7_models_almost_identical"] = ([psi_models, psi_per4], psi_models < psi_per4)
    out["fig9_c_per_4x_smaller_than_c_tan_4x"] = ([psi_per4, psi_tan4], psi_per4 < psi_tan4)
    out["fig9_both_zero_largest"] = ([psi_zero, psi_per4, psi_tan4], psi_zero > max(psi_per4, psi_tan4))

    peaks, times = [], []
    for ac_t in AC_T:
        bend = bend_point(std if ac_t == 1.0 else run(ac_t=ac_t))
        peaks.append(bend.peak_velocity)
        times.append(bend.peak_velocity_time)
    ok = all(p is not None for p in peaks)
    out["fig8c_peak_falls_with_ac_t"] = (peaks, ok and bool(np.all(np.diff(peaks) < 0)))
    span = float(np.ptp(times)) if all(t is not None for t in times) else None
    out["fig8c_time_to_peak_varies"] = (span, span is not None and span > 0.05)

    lengths = {}
    for ratio in (0.5, 2.0):
        lengths[ratio] = _repro.reach_summary(run(muscle={"longitudinal_to_transverse": ratio}))["final_length"]
    pct = [100 * lengths[0.5] / s["final_length"], 100 * lengths[2.0] / s["final_length"]]
    out["fig10_stronger_longitudinal_shorter"] = (pct, pct[1] < 100 < pct[0])
    out["fig10_length_range_90_110"] = (pct, all(88 <= p <= 112 for p in pct))
    turning = _repro.dorsal_turning(run(muscle={"dorsal_to_ventral": 2.0}))
    out["fig10_dv2_curves_up_not_curl"] = (turning, 0 < turning < np.pi)

    ratio = drag_ratio(std)
    out["drag_balance_almost_same"] = (ratio, 0.8 <= ratio <= 1.25)

    a_star = []
    for t_star in T_STAR:
        problem = AmplitudeProblem(
            t_star,
            variant_params(variant, n),
            solver_options=oc.SolverOptions(),
            options=oc.AmplitudeOptions(verify_tolerance=1e-3),
            backend="vm",
        )
        try:
            a_star.append(problem.bisect())
        except (ValueError, RuntimeError) as exc:  # no bracket: passive or infeasible at this size
            a_star.append(f"no bisection: {exc}")
        bar.update(1)
    tied = all(isinstance(a, float) for a in a_star) and a_star[0] > a_star[1]
    out["partII_amplitude_time_tied"] = (a_star, tied)
    return {claim: {"value": value, "holds": bool(holds)} for claim, (value, holds) in out.items()}


def table(claims: list[dict[str, Any]], variants: list[str]) -> str:
    """Markdown table: one row per claim, one column per variant, Y/n per verdict."""
    head = "| claim | " + " | ".join(v.replace("+", " + ") for v in variants) + " | holds for |"
    rows = [head, "| --- |" + " :---: |" * len(variants) + " --- |"]
    for c in claims:
        marks = ["Y" if c["results"][v]["holds"] else "n" for v in variants]
        count = marks.count("Y")
        rows.append(f"| {c['claim']} | " + " | ".join(marks) + f" | {count}/{len(variants)} |")
    return "\n".join(rows)


def main(argv=None) -> dict:
    p = _repro.parser(__doc__.splitlines()[0])
    args = p.parse_args(argv)
    n, duration = (10, 1.2) if args.quick else (16, 1.5)
    variants = [f"{a}+{b}" for a, b in itertools.product(ACTIVE, PASSIVE)]
    if args.quick:
        variants = [f"{a}+{b}" for a, b in zip(ACTIVE, PASSIVE, strict=True)]
    keep = Path(args.sweep_dir).parent / ("curve_sensitivity" + ("_quick" if args.quick else ""))
    keep.mkdir(parents=True, exist_ok=True)
    per_variant = 3 + 3 + 3 + 3 + 1 + len(T_STAR)
    results: dict[str, dict[str, Any]] = {}
    with tqdm(total=per_variant * len(variants), disable=args.no_progress, desc="curve sensitivity") as bar:
        linear = oc.simulate(_repro.arm(n, model="linear"), oc.TravellingWave(), oc.SolverOptions(duration=duration))
        for variant in variants:
            path = keep / f"{variant}.json"
            if path.is_file():
                results[variant] = json.loads(path.read_text())
                bar.update(per_variant)
                continue
            results[variant] = measure_variant(variant, n, duration, linear, bar)
            text = json.dumps(json_clean(results[variant]), indent=2) + "\n"
            atomic_write(path, lambda tmp, text=text: Path(tmp).write_text(text))
    claims = [
        {"claim": claim, "criterion": criterion, "results": {v: results[v][claim] for v in variants}}
        for claim, criterion in CLAIMS.items()
    ]
    data = {
        "variants": variants,
        "default_variant": DEFAULT_VARIANT,
        "size": {
            "n_segments": n,
            "duration": duration,
            "backend": "vm",
            "fig8c_ac_t": list(AC_T),
            "partII_target_times": list(T_STAR),
            "partII_method": "bisection on plain simulations to 5e-4 (AmplitudeProblem.bisect)",
        },
        "claims": claims,
        "table": table(claims, variants),
    }
    path = _repro.write_json(args.json_dir, "curve_sensitivity", data, args.quick)
    print(data["table"])
    print(f"wrote {path}")
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_curve_sensitivity", lambda: main(sys.argv[1:])))
