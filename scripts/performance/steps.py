"""## Where the steps go: cumulative steps of the default simulator by simulated time, and the
lightly damped lateral modes of the extended arm that set them."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

import octo_casadi as oc

from .common import arm, lightly_damped_modes

if TYPE_CHECKING:
    from .runner import Run


def measure(run: Run) -> None:
    rec, wave, duration, default_backend = run.rec, run.wave, run.duration, run.default_backend
    p0 = arm("nonlinear", run.n_std)
    # 4. where the steps go: cumulative steps of the default simulator at increasing end times
    sim = oc.Simulator(
        p0, wave, oc.SolverOptions(duration=duration, output_step=duration / 15, backend=default_backend)
    )
    marks = np.linspace(duration / 15, duration, 15)
    profile = []
    for t_end in marks:
        s = oc.Simulator(
            p0, wave, sim.options.replace(duration=float(t_end), output_step=float(t_end)), model=sim.model
        )
        profile.append({"t_end_s": float(t_end), "steps": s.run().stats["steps"]})
    rec.put("step_profile", "idas_default", profile)
    rec.put("modes", "extended_arm", lightly_damped_modes(sim.run(), wave.wave.ac_a))
    run.bar.update()


def steps_section(data: dict[str, Any]) -> list[str]:
    """The step profile and the least damped modes."""
    c = data["cases"]
    prof = c["step_profile"]["idas_default"]
    lines = [
        "",
        "## Where the steps go",
        "",
        "Cumulative IDAS steps of the default simulator by simulated time:",
        "",
        "| up to t [s] | " + " | ".join(f"{p['t_end_s']:.2f}" for p in prof) + " |",
        "| --- | " + " | ".join("---:" for _ in prof) + " |",
        "| steps | " + " | ".join(str(p["steps"]) for p in prof) + " |",
        "",
        "The step rate stays about the same once the arm is extended and nearly still. The linearised "
        "model at the final state shows why: a family of lateral modes, whole mass pairs moving sideways "
        "against the tension of the activated muscles, is almost undamped (no muscle changes length to "
        "first order, so neither the force-velocity term nor the viscosity acts, and quadratic drag "
        "vanishes at small amplitude). The integrator has to follow them wherever they ring above its "
        "tolerance. The table 'Cost against arm resolution' shows the same mode at every resolution: its "
        "frequency grows in proportion to the number of segments (shorter, lighter segments under the same "
        "tension), its damping ratio falls, and the steps per period stay about the same, so the step count "
        "doubling with the number of segments is the physics of the discretised arm rather than a solver "
        "setting; damping these modes (the opt-in shear viscosity below) takes the step count down three- to "
        "eightfold and nearly removes its growth with the number of segments. Least damped modes faster than "
        "100 rad/s:",
        "",
        "| frequency [Hz] | damping ratio | largest coordinates |",
        "| ---: | ---: | --- |",
    ]
    for mode in c.get("modes", {}).get("extended_arm", []):
        coords = ", ".join(mode["largest_coordinates"])
        lines.append(f"| {mode['frequency_Hz']:.0f} | {mode['damping_ratio']:.4f} | {coords} |")
    return lines
