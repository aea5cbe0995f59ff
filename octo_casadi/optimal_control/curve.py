"""The amplitude-time curve: the minimal amplitude a*(T*) over a range of target reach times.

Each point is one :class:`~octo_casadi.optimal_control.amplitude.AmplitudeProblem`, solved
in increasing T*: the previous point's a* (larger, since a faster reach needs more force)
is a feasible warm start for the next one. The curve is written after every point, as a
CSV table and a JSON file holding the settings and every point's full result, both
atomically; a rerun with the same settings and file resumes where it stopped, and Ctrl-C
loses only the point being computed.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ..model.arm import build_arm_model
from ..parameters import AmplitudeOptions, ParameterError, SolverOptions, with_added_later
from ..trajectory import atomic_write, software_versions
from .amplitude import AmplitudeProblem, AmplitudeResult
from .target import MAX_TARGET_TIME, ReachTarget

__all__ = ["CURVE_COLUMNS", "CurveFileError", "amplitude_curve", "load_curve"]

CURVE_COLUMNS = (
    "target_time",
    "status",
    "ac_a",
    "ac_t",
    "extension_time",
    "straightness_at_target",
    "bracketed_ac_a",
    "closest_reach_time",
    "iterations",
    "ipopt_status",
    "wall_time",
)
"""Columns of the CSV table, one row per target time (times in s)."""

CURVE_FORMAT_VERSION = 1


class CurveFileError(ValueError):
    """An existing curve file cannot be resumed (other settings, foreign or corrupt)."""


def curve_settings(target: ReachTarget, solver_options: SolverOptions, options: AmplitudeOptions) -> dict[str, Any]:
    """What a curve file's points depend on (its target time aside), as plain data."""
    return {
        "params": asdict(target.params),
        "wave": {k: v for k, v in asdict(target.wave).items() if k not in ("ac_a", "ac_t")},
        "ac_t": target.ac_t,
        "free_ac_t": target.free_ac_t,
        # the backend (VM or compiled C) computes the same numbers; the problem may also choose it itself
        "solver": {k: v for k, v in asdict(solver_options).items() if k != "backend"},
        "options": asdict(options),
    }


def settings_digest(settings: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()[:16]


def settings_match(stored: dict[str, Any], settings: dict[str, Any]) -> bool:
    """Whether a curve file (``load_curve``) was computed with ``settings``; parameters added since
    it was written count with the value that reproduces it (``parameters.ADDED_LATER``)."""
    held = stored.get("settings")
    if not isinstance(held, dict):
        return False
    held = dict(held)
    if isinstance(held.get("params"), dict):
        held["params"] = with_added_later(held["params"])
    if isinstance(held.get("solver"), dict):
        solver = {k: v for k, v in held["solver"].items() if k != "backend"}  # files before it was left out
        held["solver"] = with_added_later({"solver": solver})["solver"]
    wanted = json.loads(json.dumps(settings, default=str))
    return settings_digest(held) == settings_digest(wanted)


def load_curve(path: str | Path) -> dict[str, Any]:
    """Read a curve's JSON file (``<out>.json``): settings, digest and points."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CurveFileError(f"curve file {path} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CurveFileError(f"curve file {path} is not a readable JSON curve: {exc}") from None
    if not isinstance(data, dict) or data.get("kind") != "amplitude_curve":
        raise CurveFileError(f"curve file {path} is not an octo_casadi amplitude curve")
    if data.get("format_version") != CURVE_FORMAT_VERSION:
        raise CurveFileError(
            f"curve file {path} has format_version {data.get('format_version')!r}; this octo_casadi reads "
            f"{CURVE_FORMAT_VERSION}"
        )
    return data


def _write(csv_path: Path, json_path: Path, header: dict[str, Any], points: list[dict[str, Any]]) -> None:
    points = sorted(points, key=lambda p: p["target_time"])
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for p in points:
        row = {k: p.get(k) for k in CURVE_COLUMNS}
        check = p.get("verification", {})
        row["bracketed_ac_a"] = check.get("bracketed_ac_a", check.get("bisection_ac_a"))  # the latter: older files
        writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    atomic_write(csv_path, lambda tmp: Path(tmp).write_text(buf.getvalue()))
    body = json.dumps({**header, "points": points}, indent=1)
    atomic_write(json_path, lambda tmp: Path(tmp).write_text(body))


def amplitude_curve(
    target_times: Sequence[float],
    target: ReachTarget | None = None,
    *arm_and_wave: Any,
    solver_options: SolverOptions | None = None,
    options: AmplitudeOptions | None = None,
    out: str | Path | None = None,
    progress: bool = True,
    backend: str | None = None,
    **target_fields: Any,
) -> list[AmplitudeResult | dict[str, Any]]:
    """a*(T*) for each target time (increasing order), resumable through ``out``.

    Parameters
    ----------
    target_times : the target reach times T* [s].
    target : the arm, the wave's shape and the travelling-time rule, as a :class:`ReachTarget`
        whose target time is replaced by each of ``target_times`` (default: the paper's arm and
        wave, ac_t = ``options.ac_t_ratio * T*``). A fixed ``ac_t`` is the same at every point;
        ``free_ac_t`` minimises ac_a over (ac_a, ac_t) at each point. The separate arguments of
        earlier releases still work: ``amplitude_curve(times, arm, wave, ac_t=..., free_ac_t=...)``.
    out : the CSV file to write (its JSON twin ``<out>.json`` holds the settings and full
        results); an existing pair with the same settings is resumed, one with other
        settings raises :class:`CurveFileError` and is left untouched.
    progress : show a tqdm bar.

    Returns the points in increasing T*: :class:`AmplitudeResult` for points computed in
    this call, their stored dicts for points resumed from ``out``.
    """
    solver_options = solver_options or SolverOptions()
    options = options or AmplitudeOptions()
    times = sorted({float(t) for t in np.asarray(target_times, dtype=float).ravel()})
    if not times or any(not (0.0 < t <= MAX_TARGET_TIME) for t in times):
        raise ParameterError(
            f"target_times = {list(target_times)!r} is out of range: use times in (0, {MAX_TARGET_TIME:g}] s"
        )
    if isinstance(target, ReachTarget):
        target = ReachTarget.of(target, *arm_and_wave, **target_fields)
    else:  # the separate arguments of earlier releases: amplitude_curve(times, arm, wave, ac_t=...)
        arm_and_wave = (target, *arm_and_wave) if target is not None else arm_and_wave
        target = ReachTarget.of(times[0], *arm_and_wave, **target_fields)
    settings = curve_settings(target, solver_options, options)
    header = {
        "kind": "amplitude_curve",
        "format_version": CURVE_FORMAT_VERSION,
        "settings": settings,
        "digest": settings_digest(settings),
        "versions": software_versions(),
    }
    done: dict[float, dict[str, Any]] = {}
    csv_path = json_path = None
    if out is not None:
        csv_path = Path(out)
        json_path = csv_path.with_name(csv_path.name + ".json")
        if json_path.exists():
            stored = load_curve(json_path)
            if not settings_match(stored, settings):
                raise CurveFileError(
                    f"{json_path} holds a curve computed with other settings; choose another --out or remove "
                    f"{csv_path} and {json_path} to start afresh"
                )
            done = {float(p["target_time"]): p for p in stored.get("points", [])}
    model = build_arm_model(target.params)
    results: dict[float, AmplitudeResult | dict[str, Any]] = {t: done[t] for t in times if t in done}
    todo = [t for t in times if t not in done]
    stored_points = list(done.values())
    guess: float | None = None
    bar = tqdm(
        total=len(times), initial=len(times) - len(todo), desc="amplitude curve", unit="point", disable=not progress
    )
    try:
        for t_star in todo:
            problem = AmplitudeProblem(
                target.replace(target_time=t_star),
                solver_options=solver_options,
                options=options,
                backend=backend,
                model=model,
            )
            if guess is not None:  # a plain run the start's bracket can begin from (the previous a* extends)
                problem.extended(guess)
            result = problem.solve(keep_trajectory=False)
            if result.ok and result.ac_a is not None:
                guess = result.ac_a
            results[t_star] = result
            stored_points.append(result.to_dict())
            if csv_path is not None:
                _write(csv_path, json_path, header, stored_points)
            bar.set_postfix_str(
                f"T*={t_star:.3g} s: {result.status} a*={result.ac_a if result.ac_a is not None else '-'}"
            )
            bar.update()
    finally:
        bar.close()
    return [results[t] for t in times]


__all__ += ["MAX_CURVE_POINTS", "curve_summary", "target_times"]  # the grid and the lines of a curve

MAX_CURVE_POINTS = 10_000
"""The most target times of one amplitude curve (our choice: an optimisation each, minutes apiece)."""


def target_times(t_from: float, t_to: float, points: int) -> np.ndarray:
    """``points`` target reach times T* evenly spaced from ``t_from`` to ``t_to`` [s], both included:
    the grid of an amplitude curve (``octo-arm amplitude-curve --from --to --points``).

    Raises :class:`ParameterError` naming the argument, its value and the allowed range: ``points``
    an integer in [1, :data:`MAX_CURVE_POINTS`], the times in (0, 60] s with ``t_to >= t_from``.
    """
    if isinstance(points, bool) or not isinstance(points, int | np.integer):
        raise ParameterError(f"points = {points!r} is not an integer: use an integer >= 1 and <= {MAX_CURVE_POINTS}")
    if not 1 <= points <= MAX_CURVE_POINTS:
        shown = str(points) if abs(points) < 10**30 else f"an integer of {len(str(abs(points)))} digits"
        raise ParameterError(f"points = {shown} is out of range: use an integer >= 1 and <= {MAX_CURVE_POINTS}")
    for name, value in (("t_from", t_from), ("t_to", t_to)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise ParameterError(f"{name} = {value!r} is not a number: use a target time in (0, 60] s")
        if not 0 < value <= 60:
            raise ParameterError(f"{name} = {value:g} is out of range: use a target time in (0, 60] s")
    if t_to < t_from:
        raise ParameterError(f"t_to = {t_to:g} is out of range: use a time >= t_from = {t_from:g} s")
    return np.linspace(float(t_from), float(t_to), int(points))


def curve_summary(points: Sequence[AmplitudeResult | dict[str, Any]]) -> str:
    """One line per point of an amplitude curve as :func:`amplitude_curve` returns them: T* [s],
    status, ac_a (``-`` where there is none) and ac_t [s]."""
    lines = []
    for p in points:
        r = p if isinstance(p, dict) else p.to_dict()
        a = "-" if r["ac_a"] is None else f"{r['ac_a']:.4f}"
        lines.append(f"  T* {r['target_time']:.3f} s  {r['status']:<13} ac_a {a}  ac_t {r['ac_t']:.3f} s")
    return "\n".join(lines)
