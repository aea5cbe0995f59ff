"""Results print themselves: what ``octo-arm`` prints of a result is the result's own ``summary()``
(the trajectory, the minimal amplitude, the free-form task, the sweep), so a Python user gets the
same lines; each summary says what the result holds, including when it failed."""

from __future__ import annotations

import dataclasses

from problems import quick_reach

from octo_casadi.analysis import extension_time, straightness


def test_trajectory_summary_says_what_the_run_did() -> None:
    traj = quick_reach()
    lines = traj.summary().splitlines()
    assert lines[0] == "nonlinear muscles, 6 segments, IDAS, ac_a 0.625, ac_t 0.3 s, constant front"
    assert lines[1].split() == ["status", "success"]
    assert lines[2].split() == ["simulated", f"{traj.t[-1]:.3f}", "s", "of", "0.5", "s"]
    assert f"{traj.stats['steps']} ({traj.stats['rhs_evaluations']} rhs" in traj.summary()
    ext = extension_time(traj)
    assert ext is not None and lines[-1].split()[:4] == ["straight", "at", f"{ext:.3f}", "s"]
    assert lines[-1].endswith(f"final {straightness(traj)[-1]:.3f})")


def test_trajectory_summary_of_a_failed_field_run_says_so() -> None:
    """A partial run of a piecewise-constant field: its status, the field (not a wave it did not
    follow), the time it reached, and a shear viscosity marked as a model change."""
    traj = quick_reach()
    meta = dict(traj.metadata, status="failed")
    meta["activation"] = {"kind": "piecewise_constant", "times": [0.0, 0.1, 0.2], "values": [[0.5] * 6] * 3}
    meta["params"] = {**meta["params"], "muscle": {**meta["params"]["muscle"], "shear_viscosity": 9.0}}
    cut = dataclasses.replace(traj, metadata=meta, **{a: getattr(traj, a)[:10] for a in ("t", "ventral", "dorsal")})
    lines = cut.summary().splitlines()
    assert "piecewise-constant activation (3 pieces)" in lines[0] and "ac_a" not in lines[0]
    assert lines[0].endswith("shear viscosity 9 N s/m^2 (not the paper's model)")
    assert lines[1].split() == ["status", "failed"]
    assert lines[2].split()[1:] == [f"{traj.t[9]:.3f}", "s", "of", "0.5", "s"]
    assert "straight at       never" in lines[-1]
