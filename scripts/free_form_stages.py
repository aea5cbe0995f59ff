"""The free-form answer staged over segment counts: certified or not, its effort against the wave's, its shape.

Each stage is one ``solve_task`` (all three starts and the mesh check unless told otherwise),
written as the JSON of ``octo-arm free-form --json`` (``TaskResult.to_dict()``) with the stage's
name, the machine's load and the CPU time (with the worker processes') added. The three starts run on
three processes (``--workers``; 1 runs them one after the other):

    python scripts/free_form_stages.py run ci4          # 4 segments, the CI hold task (minutes)
    python scripts/free_form_stages.py run ci4ms --max-iter 50   # the same by multiple shooting (an hour)
    python scripts/free_form_stages.py run point4       # 4 segments, the CI problem's target-point task
    python scripts/free_form_stages.py run rest4        # 4 segments, the CI problem's rest task
    python scripts/free_form_stages.py run doc8         # 8 segments, the documented task (about 100 minutes)
    python scripts/free_form_stages.py run doc8col      # the same by collocation (M = 24, reduced space)
    python scripts/free_form_stages.py run point8       # 8 segments, the target-point task of the same window
    python scripts/free_form_stages.py run rest8        # 8 segments, the rest task of the same window
    python scripts/free_form_stages.py run doc20 --starts wave --no-mesh-check   # 20 segments (hours)
    python scripts/free_form_stages.py run doc20 --starts "" --start-from doc8   # from the 8-segment answer
    python scripts/free_form_stages.py bound doc20 --from doc8   # an upper bound: doc8's answer carried over, scaled
    python scripts/free_form_stages.py report           # the markdown table of every stage on disk
    python scripts/free_form_stages.py status point8    # where a stage under way (or killed) stands

Each start is kept as it runs in the cache (``checkpoints/free_form_stage_<name>``, or ``--checkpoint
DIR``, e.g. a directory that outlives the machine's cache; ``--no-checkpoint`` not): a run stopped or
killed and started again (with the same ``--checkpoint``) resumes there, its finished starts taken as
they were. ``--hessian-refresh R`` takes the exact Hessian at every R-th iteration only (SR1 between), and
``--hessian-secant-tol TOL`` brings it forward when the updated one's relative secant error exceeds TOL.

Results go to docs/optimal_control/free_form_stage_<name>.json (written atomically); a stage already
on disk is not rerun unless ``--force``. Ctrl-C during a stage keeps solve_task's best verified start
(status ``feasible``, ``certification.interrupted``) and writes it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

import octo_casadi as oc
from octo_casadi.cli import run_guarded
from octo_casadi.files import atomic_write
from octo_casadi.optimal_control import ControlGrid, Task, resample_segments, solve_task
from octo_casadi.optimal_control.field_shape import field_shape
from octo_casadi.trajectory import json_clean

OUT = Path(__file__).resolve().parents[1] / "docs" / "optimal_control"


@dataclass(frozen=True)
class Stage:
    segments: int
    task: Task
    intervals: int
    mesh: int
    method: str = "single-shooting"
    why: str = ""
    continuation: str = "mesh"
    """Collocation only: how its mesh is reached (``solve_task``'s ``continuation``)."""


CI_HOLD = Task("hold", 0.2, hold=0.05, report_extra=0.0)
"""The CI hold task (4 segments, T* = 0.2 s, H = 0.05 s, no report past the window): stages ci4 and ci4ms."""
DOC_HOLD = Task("hold", 0.5, hold=0.125)
"""The documented hold task (T* = 0.5 s, H = 0.125 s): stages doc4, doc8, doc8col and doc20."""
CI_WAVE_TIP = (0.11729128506743085, 0.1573495181973442)
"""The tip at T* = 0.2 s [m] of the CI hold task's least wave (ac_a = 0.378337, 4 segments, sampled on
its 2-interval grid), measured by ``wave_reference`` and ``verify_field``: the point task's target."""
CI_WAVE_KINETIC = 3.4711280588778625e-4
"""That wave's kinetic energy at T* [J], measured the same way: the rest task's bound is half of it."""
DOC8_POINT = (0.23115624, 0.00269314)
"""The 8-segment point task's target [m]: the middle of the box the tip of the wave at ac_a = 0.3 (ac_t =
T* = 0.5 s, sampled on the 4-interval grid) sweeps over the window [0.5, 0.625] s, which that tip keeps
within 7.4 mm of (measured by ``verify_field``). Our choice: the documented least wave's own tip at
T* cannot be the target as on the CI problem, since on 8 segments the extended arm keeps turning
through the hold and that tip moves 4 cm (no wave stays within 1 cm of it); from ac_a = 0.3 on
the tip settles (within 3-7 mm of the box's middle)."""
DOC8_WAVE_KINETIC = 3.066508178958242e-05
"""That wave's kinetic energy at T* [J], measured the same way: the 8-segment rest task's bound is half of it."""

STAGES = {
    "ci4": Stage(
        4,
        CI_HOLD,
        2,
        1,
        why="the CI hold task: the 4-segment problem whose optimum does not fold the tip",
    ),
    "ci4ms": Stage(
        4,
        CI_HOLD,
        2,
        1,
        method="multiple-shooting",
        why="the CI hold task by multiple shooting (its interval-block Hessian): the same optimum by another "
        "transcription",
    ),
    "point4": Stage(
        4,
        Task("point", 0.2, hold=0.05, target=CI_WAVE_TIP, tolerance=0.01, report_extra=0.0),
        2,
        1,
        why="the target-point task on the CI problem: the tip within 1 cm of the CI hold wave's own tip at T*",
    ),
    "rest4": Stage(
        4,
        Task("rest", 0.2, hold=0.05, kinetic_bound=0.5 * CI_WAVE_KINETIC, report_extra=0.0),
        2,
        1,
        why="the rest task on the CI problem: S(T*) >= 0.95 with half the CI hold wave's kinetic energy at T*",
    ),
    "doc4": Stage(4, DOC_HOLD, 4, 3, why="the documented task on 4 segments: its least wave folds the tip"),
    "doc8": Stage(8, DOC_HOLD, 4, 3, why="the documented task; no wave measured on 8 segments folds"),
    "doc8col": Stage(
        8,
        DOC_HOLD,
        4,
        24,
        method="collocation",
        continuation="reduced-space",
        why="the documented task by collocation: M = 24 (h = 5.2 ms), the reduced-space route; measured: M = 12 does "
        "not reproduce S to 1e-4, and M = 24 reached by mesh continuation does not converge",
    ),
    "point8": Stage(
        8,
        Task("point", 0.5, hold=0.125, target=DOC8_POINT, tolerance=0.01),
        4,
        3,
        why="the target-point task on 8 segments: the tip within 1 cm of where the wave at ac_a = 0.3 holds it",
    ),
    "rest8": Stage(
        8,
        Task("rest", 0.5, hold=0.125, kinetic_bound=0.5 * DOC8_WAVE_KINETIC),
        4,
        3,
        why="the rest task on 8 segments: S(T*) >= 0.95 with half the documented least wave's kinetic energy at T*",
    ),
    "doc20": Stage(20, DOC_HOLD, 4, 3, why="the documented task on the paper's arm"),
}
"""The staged problems (docs/optimal_control.md, "The answer staged over segment counts")."""


def arm(n: int) -> oc.ArmParameters:
    p = oc.ArmParameters()
    return p.replace(geometry=p.geometry.replace(n_segments=n))


def _children_cpu() -> float:
    """CPU seconds of this process's ended children (the starts' worker processes) so far."""
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    return used.ru_utime + used.ru_stime


def path_of(name: str) -> Path:
    return OUT / f"free_form_stage_{name}.json"


def carried_over(source: str, st: Stage, model, progress=None) -> tuple[np.ndarray, float, dict]:
    """Stage ``source``'s answer (on disk) made a feasible field of stage ``st``: on the same control
    grid, carried over to ``st``'s segment count along the arm (``resample_segments``) and scaled by
    the least factor that makes it do the task (``least_scale``). Returns (t_grid, mesh step, the
    ``least_scale`` result); ``progress(k, margin)``: after each plain simulation."""
    from octo_casadi.optimal_control.verification import least_scale

    if not path_of(source).exists():
        print(f"{source}: {path_of(source)} does not exist: run that stage first")
        raise SystemExit(2)
    data = json.loads(path_of(source).read_text())
    t_grid = ControlGrid(st.intervals).times(st.task)
    if not np.allclose(data["t_grid"], t_grid, rtol=0, atol=1e-9):
        raise SystemExit(f"{source}: its control grid {data['t_grid']} is not {t_grid.tolist()}")
    start = resample_segments(np.asarray(data["activation"]), st.segments)
    step = float(t_grid[1] - t_grid[0]) / st.mesh
    scaled = least_scale(st.task, model, t_grid, start, step, progress=progress)
    return t_grid, step, scaled | ({} if scaled["scale"] is not None else {"field": start})


def checkpoint_of(name: str) -> Path:
    """Where a stage's starts are kept while it runs (``solve_task(checkpoint=...)``): in the cache."""
    from octo_casadi.codegen.cache import cache_dir

    return cache_dir() / "checkpoints" / f"free_form_stage_{name}"


def run(
    name: str,
    starts: tuple[str, ...],
    check_mesh: bool,
    max_iter: int,
    workers: int = 1,
    start_from: str | None = None,
    hessian_refresh: int = 1,
    checkpoint: Path | None = None,
    hessian_secant_tol: float | None = None,
) -> dict:
    st = STAGES[name]
    given, scale = {}, None
    if start_from is not None:  # carried over and scaled until it does the task: a feasible start
        scaled = carried_over(start_from, st, oc.build_arm_model(arm(st.segments)))[2]
        scale = scaled["scale"]
        given[f"from_{start_from}"] = scaled["field"]
        print(f"start from_{start_from}: {start_from}'s answer carried over, scaled by {scale}")
    load0 = os.getloadavg()
    cpu0 = time.process_time()
    children0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f"stage {name}: {st.segments} segments, {st.task.describe()}, {st.method}, K = {st.intervals}, M = {st.mesh}")
    if checkpoint is not None:
        print(f"  its starts are kept in {checkpoint}: a run stopped or killed resumes from there")
    result = solve_task(
        st.task,
        arm(st.segments),
        method=st.method,
        continuation=st.continuation,
        grid=ControlGrid(st.intervals),
        mesh=st.mesh,
        smoothing=(0.0,),
        starts=starts,
        check_mesh=check_mesh,
        max_iter=max_iter,
        progress=True,
        workers=workers,
        start_fields=given,
        hessian_refresh=hessian_refresh,
        hessian_secant_tol=hessian_secant_tol,
        checkpoint=checkpoint,
    )
    print(result.summary())
    data = result.to_dict() | {
        "stage": name,
        "stage_why": st.why,
        "intervals": st.intervals,
        "mesh": st.mesh,
        "cpu_time": time.process_time() - cpu0 + _children_cpu() - (children0.ru_utime + children0.ru_stime),
        "workers": workers,
        "start_from": start_from,
        "start_from_scale": scale,
        "hessian_refresh": hessian_refresh,
        "hessian_secant_tol": hessian_secant_tol,
        "load_average": {"start": load0[0], "end": os.getloadavg()[0]},
        "octo_casadi": oc.__version__,
    }
    body = json.dumps(data, indent=1)
    atomic_write(path_of(name), lambda tmp: Path(tmp).write_text(body))
    print(f"wrote {path_of(name)}")
    if checkpoint is not None and not result.certification.get("interrupted"):
        shutil.rmtree(checkpoint, ignore_errors=True)  # all of it is in the JSON now
    return data


def bound_path(name: str, source: str) -> Path:
    return OUT / f"free_form_bound_{name}_from_{source}.json"


def bound(name: str, source: str) -> dict:
    """An upper bound on stage ``name``'s optimal effort without a solve: stage ``source``'s answer
    carried over to this arm and scaled by the least factor that makes it do the task
    (``least_scale``), judged by the plain simulation as a solve's answer is, against the least wave."""
    from tqdm import tqdm

    from octo_casadi.optimal_control.verification import wave_reference

    st = STAGES[name]
    t0, load0 = time.perf_counter(), os.getloadavg()
    print(f"bound {name}: {source}'s answer carried over to {st.segments} segments, {st.task.describe()}")
    model = oc.build_arm_model(arm(st.segments))
    with tqdm(desc="least scale", unit="simulation") as bar:
        t_grid, step, scaled = carried_over(source, st, model, progress=lambda k, m: bar.update())
    with tqdm(desc="least wave", unit="simulation") as bar:
        wave = wave_reference(st.task, model, t_grid, step, progress=lambda a, m: bar.update())
    if scaled["scale"] is None:
        raise SystemExit(f"bound {name}: {scaled['message']}")
    check = scaled["check"]
    data = {
        "stage": name,
        "source": source,
        "status": "feasible",
        "what": "no solve: a field the plain simulation checked does the task, so its effort bounds the optimum's "
        "from above",
        "scale": scaled["scale"],
        "effort": scaled["effort"],
        "wave_ac_a": wave["ac_a"],
        "wave_effort": wave["effort"],
        "effort_over_wave": None if not wave["effort"] else scaled["effort"] / wave["effort"],
        "verification": check,
        "shape": field_shape(t_grid, scaled["field"], target_time=st.task.target_time),
        "t_grid": t_grid.tolist(),
        "activation": scaled["field"].tolist(),
        "task": asdict(st.task),
        "segments": st.segments,
        "intervals": st.intervals,
        "mesh": st.mesh,
        "simulations": wave["runs"] + scaled["runs"],
        "wall_time": time.perf_counter() - t0,
        "load_average": {"start": load0[0], "end": os.getloadavg()[0]},
        "octo_casadi": oc.__version__,
    }
    body = json.dumps(json_clean(data), indent=1)
    atomic_write(bound_path(name, source), lambda tmp: Path(tmp).write_text(body))
    ratio = data["effort_over_wave"]
    print(
        f"scale {data['scale']:.6g}: effort {data['effort']:.6g} s, {ratio:.3f} of the least wave's "
        f"(ac_a {wave['ac_a']:.6g}, {wave['effort']:.6g} s); hold min S {check['hold_min_straightness']:.6f}, "
        f"physically possible: {check['physically_possible']}\nwrote {bound_path(name, source)}"
    )
    return data


def row(data: dict) -> str:
    shape = data.get("shape") or field_shape(
        data["t_grid"], np.array(data["activation"]), target_time=data["task"]["target_time"]
    )
    cert = data["certification"]
    ratio = data["effort"] / data["wave_effort"] if data.get("wave_effort") else math.nan
    starts = ", ".join(f"{s['start']} {s['status']} ({s.get('iterations') or 0} it)" for s in data["starts"])
    speed = shape.get("front_speed")
    front = "-" if speed is None else f"{speed:.3g} ({shape['front_correlation']:.2f})"
    size = data.get("size") or {}
    segments = data["arm"].get("n_segments", "-")
    return (
        f"| {data.get('stage', '-')} | {segments} | {data['status']} | {cert.get('certified')} "
        f"| {data['effort']:.6g} | {ratio:.3f} | {front} | {shape.get('wave_front_speed', math.nan):.3g} "
        f"| {size.get('variables', '-')} | {data['iterations']} | {data['wall_time']:.0f} | {starts} |"
    )


def report() -> str:
    head = (
        "| stage | segments | status | certified | effort [s] | / least wave | front [segments/s] (correlation) "
        "| wave's front | variables | iterations | wall [s] | starts |\n"
        "| --- | ---: | --- | --- | ---: | ---: | --- | ---: | ---: | ---: | ---: | --- |"
    )
    rows = [row(json.loads(path_of(name).read_text())) for name in STAGES if path_of(name).exists()]
    bounds = []
    for path in sorted(OUT.glob("free_form_bound_*_from_*.json")):
        b = json.loads(path.read_text())
        sh = b["shape"]
        bounds.append(
            f"| {b['stage']} | {b['segments']} | {b['source']}'s answer x {b['scale']:.4g} | {b['effort']:.6g} "
            f"| {b['effort_over_wave']:.3f} | {sh['front_speed']:.3g} ({sh['front_correlation']:.2f}) "
            f"| {b['verification']['hold_min_straightness']:.6f} | {b['verification']['physically_possible']} |"
        )
    if bounds:
        bounds = [
            "",
            "Upper bounds without a solve (`bound`):",
            "",
            "| stage | segments | field | effort [s] | / least wave | front [segments/s] (correlation) "
            "| hold min S | physically possible |",
            "| --- | ---: | --- | ---: | ---: | --- | ---: | --- |",
            *bounds,
        ]
    return "\n".join([head, *rows, *bounds])


def status(name: str, where: Path | None = None) -> str:
    """The kept starts of stage ``name`` (its checkpoint ``where``, by default in the cache), one line each."""
    from octo_casadi.optimal_control.checkpoint import checkpoint_report

    where = where or checkpoint_of(name)
    rows = checkpoint_report(where) if where.is_dir() else []
    if not rows:
        return f"{name}: no start kept in {where} (not started, or finished and written to {path_of(name)})"
    lines = [f"{name}: kept in {where}"]
    for r in rows:
        ended = f", {r['status']} ({r['ipopt_status']})" if r["state"] == "finished" else ""
        lines.append(
            f"  {r['start']:<8} {r['state']}{ended}: iteration {r['iteration']}, effort {r['effort']:.6g} s, "
            f"written {r['written']} UTC"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="solve one stage and write its JSON")
    r.add_argument("stage", choices=sorted(STAGES))
    r.add_argument("--starts", default="wave,pulse,zero", help="comma list of wave, pulse, zero")
    r.add_argument("--no-mesh-check", action="store_true")
    r.add_argument("--max-iter", type=int, default=80)
    r.add_argument("--workers", type=int, default=3, help="processes the starts run on (default 3: one per start)")
    r.add_argument("--force", action="store_true", help="rerun a stage already on disk")
    r.add_argument(
        "--start-from",
        choices=sorted(STAGES),
        help="one more start: that stage's answer (on disk), carried over to this stage's segments and scaled "
        "by the least factor that makes it do the task",
    )
    r.add_argument(
        "--hessian-refresh",
        type=int,
        default=1,
        metavar="R",
        help="the exact Hessian at every R-th IPOPT iteration, SR1 updates in between (default 1: every one)",
    )
    r.add_argument(
        "--hessian-secant-tol",
        type=float,
        metavar="TOL",
        help="with --hessian-refresh R > 1: refresh early when the updated Hessian's relative secant error exceeds TOL",
    )
    r.add_argument(
        "--checkpoint",
        type=Path,
        metavar="DIR",
        help="keep the starts as they run in DIR instead of the cache (a directory that outlives the cache)",
    )
    r.add_argument(
        "--no-checkpoint",
        action="store_true",
        help="do not keep the starts as they run (by default they are kept in the cache and a rerun resumes them)",
    )
    sub.add_parser("report", help="the markdown table of the stages on disk")
    st = sub.add_parser("status", help="where a stage's kept starts stand (a run under way, stopped or killed)")
    st.add_argument("stage", choices=sorted(STAGES))
    st.add_argument("--checkpoint", type=Path, metavar="DIR", help="the run's --checkpoint, if it had one")
    b = sub.add_parser("bound", help="an upper bound without a solve: another stage's answer carried over and scaled")
    b.add_argument("stage", choices=sorted(STAGES))
    b.add_argument("--from", dest="source", required=True, choices=sorted(STAGES), help="the stage whose answer to use")
    args = ap.parse_args(argv)
    if args.command == "report":
        print(report())
        return 0
    if args.command == "status":
        print(status(args.stage, args.checkpoint))
        return 0
    if args.command == "bound":
        bound(args.stage, args.source)
        return 0
    if path_of(args.stage).exists() and not args.force:
        print(f"{path_of(args.stage)} exists: not rerun (--force reruns it)")
        return 0
    starts = tuple(s.strip() for s in args.starts.split(",") if s.strip())
    if args.no_checkpoint and args.checkpoint is not None:
        raise oc.ParameterError("--checkpoint and --no-checkpoint exclude each other: use one")
    checkpoint = None if args.no_checkpoint else (args.checkpoint or checkpoint_of(args.stage))
    if args.force and checkpoint is not None and checkpoint.exists():
        print(f"--force: the kept starts in {checkpoint} are removed, every start is solved afresh")
        shutil.rmtree(checkpoint)
    run(
        args.stage,
        starts,
        not args.no_mesh_check,
        args.max_iter,
        args.workers,
        args.start_from,
        args.hessian_refresh,
        checkpoint,
        args.hessian_secant_tol,
    )
    return 0


if __name__ == "__main__":
    sys.exit(run_guarded("free_form_stages", main))
