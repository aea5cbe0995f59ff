"""Part II's claim, measured: are the reach kinematics the same for every amplitude above a minimal one?

For three travelling times ac_t (= T*), simulate the paper's arm at multiples of a*(T*) (the
minimal amplitude that extends it by T*, docs/optimal_control.md) up to ac_a = 1. For each run,
record the extension time, the bend point's peak velocity and its time, and its whole velocity
profile (octo_casadi.analysis). Each profile is compared with the one at ac_a = 1 of the same T*,
on time normalised by each run's extension time (``velocity_profile_difference``): the relative
RMS difference says where the profile stops changing with the amplitude. A figure of the profiles
is written next to the JSON.

    python scripts/amplitude_kinematics.py [--segments N] [--out FILE.json]

a* here is the committed 20-segment curve's value (IPOPT, docs/optimal_control/amplitude_curve_20.csv),
so use the paper's arm (20 segments) unless you give --a-star values.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import octo_casadi as oc
from octo_casadi.analysis import bend_point, reach_metrics, velocity_profile_difference
from octo_casadi.cli import run_guarded
from octo_casadi.trajectory import atomic_write, json_clean

A_STAR_20 = {0.6: 0.1489, 0.8: 0.0792, 1.0: 0.0493}
"""a*(T*) of the 20-segment curve, ac_t = T* (docs/optimal_control.md)."""
MULTIPLES = (1.0, 1.5, 2.0, 3.0, 5.0, 8.0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=20)
    p.add_argument("--out", type=Path, default=Path("docs/optimal_control/amplitude_kinematics.json"))
    args = p.parse_args()
    arm = oc.ArmParameters()
    arm = arm.replace(geometry=arm.geometry.replace(n_segments=args.segments))
    rows, profiles = [], {}
    start = time.perf_counter()
    for T, a_star in A_STAR_20.items():
        amps = sorted({min(1.0, m * a_star) for m in MULTIPLES} | {1.0})
        reference = None  # the ac_a = 1 run's bend point and extension time, simulated first
        for ac_a in reversed(amps):
            traj = oc.simulate(arm, oc.TravellingWave(ac_a=ac_a, ac_t=T), oc.SolverOptions(duration=max(1.5, 2 * T)))
            m = reach_metrics(traj)
            bend = bend_point(traj)
            t_ext = m["extension_time"] or T  # a run that never extends is compared on t / T*
            if reference is None:
                reference = (bend, t_ext)
            profiles[(T, ac_a)] = (bend.t[bend.present], bend.velocity[bend.present])
            row = {
                "ac_t": T,
                "ac_a": ac_a,
                "ac_a_over_a_star": ac_a / a_star,
                "extension_time": m["extension_time"],
                "bend_peak_velocity": m["bend_peak_velocity"],
                "bend_peak_velocity_time": m["bend_peak_velocity_time"],
                "profile_difference_to_ac_a_1": velocity_profile_difference(
                    bend, reference[0], time_scale=t_ext, reference_time_scale=reference[1]
                ),
            }
            rows.append(row)
            print(json.dumps(json_clean(row)), flush=True)
    rows.sort(key=lambda r: (r["ac_t"], r["ac_a"]))
    data = {"segments": args.segments, "a_star": A_STAR_20, "rows": rows, "wall_time": time.perf_counter() - start}
    body = json.dumps(json_clean(data), indent=1)
    atomic_write(args.out, lambda tmp: open(tmp, "w").write(body))
    figure = args.out.with_suffix(".png")
    plot_profiles(rows, profiles, figure)
    print(f"wrote {args.out} and {figure}")


def plot_profiles(rows: list[dict], profiles: dict, path: Path) -> None:
    """One panel per T*: the bend point's velocity against t / (extension time), one curve per ac_a."""
    import matplotlib.pyplot as plt

    from octo_casadi.plotting.figures import save_figure

    times = sorted({r["ac_t"] for r in rows})
    fig, axes = plt.subplots(1, len(times), figsize=(4 * len(times), 3.4), sharey=True)
    for ax, T in zip(axes, times, strict=True):
        own = [r for r in rows if r["ac_t"] == T]
        colours = plt.cm.viridis(np.linspace(0, 0.9, len(own)))
        for r, c in zip(own, colours, strict=True):
            t, v = profiles[(T, r["ac_a"])]
            ax.plot(t / (r["extension_time"] or T), v, color=c, lw=1.2, label=f"{r['ac_a_over_a_star']:.3g} a*")
        ax.set_title(f"T* = {T:g} s (a* = {A_STAR_20[T]:g})")
        ax.set_xlabel("t / extension time")
        ax.set_xlim(0, 1.1)
        ax.legend(fontsize=6, loc="upper center", ncol=2)
    axes[0].set_ylabel("bend-point velocity [m/s]")
    fig.tight_layout()
    save_figure(fig, path)


if __name__ == "__main__":
    raise SystemExit(run_guarded("amplitude_kinematics", main))
