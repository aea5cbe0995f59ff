"""Bad input, table by table: every case fails at once with an error that says what was wrong (issue #7).

Three surfaces, one table each (the files surface has one per kind of file):

* ``API_CASES``: the Python API (the parameter dataclasses and their ``replace``, ``parameters_from_dict``, the
  activation commands, ``simulate`` and ``Simulator``). Each case checks the exception type (``ParameterError``, or
  ``ValueError`` where that is the API's contract, e.g. for array shapes) and that the message names the parameter
  and the value given (and, where there is one, the allowed range).
* ``CLI_CASES``: ``octo-arm`` flags and subcommands through ``octo_casadi.cli.main`` in-process, and
  ``SUBPROCESS_CASES`` through a real ``python -m octo_casadi.cli`` or ``octo-arm`` process. Each case checks exit
  status 2, exactly one line on stderr naming the flag or parameter, no traceback, and (in-process) that nothing
  was simulated, exported or written.
* Files: ``NPZ_CASES`` (missing, empty, truncated, foreign, newer-format or inconsistent trajectory files) given
  to ``Trajectory.load`` and to ``octo-arm analyze``, ``plot`` and ``animate``; ``TOML_CASES`` (missing file,
  syntax errors, unknown tables and keys, wrong types) given to ``load_config`` and ``octo-arm simulate
  --config``; ``EXPORT_CASES`` (missing or corrupt ``.casadi`` files and model cards) given to
  ``octo_casadi.export.load_exported``. Each case checks the error names the file (or the key in it).

Nothing here integrates the arm: the errors must come before any simulation (the command-line tests replace
``simulate`` by a function that fails the test if it is called).
"""

from __future__ import annotations

import io
import json
import math
import os
import shutil
import stat
import subprocess
import sys
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import cli
from octo_casadi import sweep as sweep_module
from octo_casadi.config import ConfigError, load_config
from octo_casadi.export import CARD_VERSION, load_exported
from octo_casadi.model.activation import PiecewiseConstantActivation, TravellingWave
from octo_casadi.optimal_control.curve import target_times
from octo_casadi.optimal_control.task import Task
from octo_casadi.parameters import (
    ArmParameters,
    DragParameters,
    EnvironmentParameters,
    GeometryParameters,
    LinearMuscleParameters,
    MuscleParameters,
    NonlinearMuscleParameters,
    ParameterError,
    SolverOptions,
    WaveParameters,
    parameters_from_dict,
)
from octo_casadi.trajectory import FORMAT_VERSION, TrajectoryFileError

HUGE = "9" * 400
"""An integer of 400 digits (float() of it overflows)."""

N_SMALL = 4
"""Segments of the small arm the simulator cases use (it is built, never integrated)."""


@cache
def small_simulator() -> oc.Simulator:
    """A 4-segment simulator, built once for the cases that need a model."""
    return oc.Simulator(
        ArmParameters(geometry=GeometryParameters(n_segments=N_SMALL)), TravellingWave(), SolverOptions(duration=0.05)
    )


def pw(columns: int) -> PiecewiseConstantActivation:
    """A one-piece command with ``columns`` segment activations."""
    return PiecewiseConstantActivation([0.0], [[0.5] * columns])


# ============================================================================ 1. the Python API
def _snapshots(count: Any) -> Any:
    from octo_casadi.plotting import snapshot_indices

    return snapshot_indices(np.linspace(0.0, 1.0, 11), count)


def _reach_snapshots(count: Any) -> Any:
    from octo_casadi.plotting import plot_snapshots

    return plot_snapshots(oc.Trajectory(**good_arrays()), count)


API_CASES = [
    # --- geometry
    pytest.param(lambda: GeometryParameters(length=-0.1), ParameterError, ["length", "-0.1", "> 0"], id="length-neg"),
    pytest.param(lambda: GeometryParameters(n_segments=1), ParameterError, ["n_segments", "1", ">= 3"], id="n-1"),
    pytest.param(
        lambda: GeometryParameters(n_segments=2.5), ParameterError, ["n_segments", "2.5", "integer"], id="n-2.5"
    ),
    pytest.param(
        lambda: GeometryParameters(n_segments="20"), ParameterError, ["n_segments", "'20'", "not a number"], id="n-str"
    ),
    pytest.param(lambda: GeometryParameters(n_segments=True), ParameterError, ["n_segments", "True"], id="n-bool"),
    pytest.param(
        lambda: GeometryParameters(n_segments=401), ParameterError, ["n_segments", "401", "<= 400"], id="n-401"
    ),
    pytest.param(
        lambda: GeometryParameters(n_segments=math.inf), ParameterError, ["n_segments", "inf", "finite"], id="n-inf"
    ),
    pytest.param(
        lambda: GeometryParameters(n_segments=math.nan), ParameterError, ["n_segments", "nan", "finite"], id="n-nan"
    ),
    pytest.param(
        lambda: GeometryParameters(tip_width=0.02),
        ParameterError,
        ["tip_width", "0.02", "base_width"],
        id="tip-wider-than-base",
    ),
    pytest.param(
        lambda: GeometryParameters(base_width=0.3),
        ParameterError,
        ["base_width", "0.3", "length"],
        id="base-wider-than-long",
    ),
    pytest.param(
        lambda: GeometryParameters(arm_density=-1.0), ParameterError, ["arm_density", "-1", "> 0"], id="density-neg"
    ),
    pytest.param(
        lambda: GeometryParameters(arm_density=math.nan), ParameterError, ["arm_density", "nan"], id="density-nan"
    ),
    pytest.param(
        lambda: GeometryParameters(transverse_end_fraction=0),
        ParameterError,
        ["transverse_end_fraction", "0", "> 0"],
        id="end-fraction-0",
    ),
    pytest.param(
        lambda: EnvironmentParameters(water_density=-1.0),
        ParameterError,
        ["water_density", "-1", ">= 0"],
        id="water-density-neg",
    ),
    # --- muscles and drag
    pytest.param(
        lambda: MuscleParameters(model="hill"), ParameterError, ["model", "'hill'", "'nonlinear'"], id="muscle-model"
    ),
    pytest.param(
        lambda: MuscleParameters(shear_viscosity=-1.0),
        ParameterError,
        ["shear_viscosity", "-1", ">= 0"],
        id="shear-viscosity-neg",
    ),
    pytest.param(
        lambda: MuscleParameters(relaxed_length_ratio=1.5),
        ParameterError,
        ["relaxed_length_ratio", "1.5", "<= 1"],
        id="relaxed-ratio",
    ),
    pytest.param(
        lambda: NonlinearMuscleParameters(passive_unit_length=0.7),
        ParameterError,
        ["passive_unit_length", "0.7", "passive_slack_length"],
        id="unit-below-slack",
    ),
    pytest.param(
        lambda: LinearMuscleParameters(stiffness_length="rest"),
        ParameterError,
        ["stiffness_length", "'rest'", "'relaxed'"],
        id="stiffness-length",
    ),
    pytest.param(
        lambda: MuscleParameters(nonlinear=LinearMuscleParameters()),
        ParameterError,
        ["nonlinear", "LinearMuscleParameters(", "NonlinearMuscleParameters"],
        id="muscle-group-wrong-class",
    ),
    pytest.param(
        lambda: DragParameters(sharing="mass"), ParameterError, ["sharing", "'mass'", "'corner'"], id="drag-sharing"
    ),
    pytest.param(
        lambda: DragParameters(model="quadratic"),
        ParameterError,
        ["model", "'quadratic'", "'reynolds'"],
        id="drag-model",
    ),
    pytest.param(lambda: DragParameters(c_per=-1.0), ParameterError, ["c_per", "-1", ">= 0"], id="c-per-neg"),
    pytest.param(
        lambda: ArmParameters(geometry=3), ParameterError, ["geometry", "3", "GeometryParameters"], id="arm-group-int"
    ),
    pytest.param(
        lambda: ArmParameters(geometry={"n_segments": 3}),
        ParameterError,
        ["geometry", "{'n_segments': 3}", "parameters_from_dict"],
        id="arm-group-dict",
    ),
    # --- the activation wave
    pytest.param(lambda: WaveParameters(ac_a=1.5), ParameterError, ["ac_a", "1.5", "<= 1"], id="ac-a-1.5"),
    pytest.param(lambda: WaveParameters(ac_a=-0.1), ParameterError, ["ac_a", "-0.1", ">= 0"], id="ac-a-neg"),
    pytest.param(lambda: WaveParameters(ac_a=math.nan), ParameterError, ["ac_a", "nan", "finite"], id="ac-a-nan"),
    pytest.param(lambda: WaveParameters(ac_a=None), ParameterError, ["ac_a", "None", "not a number"], id="ac-a-none"),
    pytest.param(lambda: WaveParameters(ac_t=0.0), ParameterError, ["ac_t", "0", "> 0"], id="ac-t-0"),
    pytest.param(
        lambda: WaveParameters(profile="square"), ParameterError, ["profile", "'square'", "'constant'"], id="profile"
    ),
    pytest.param(
        lambda: WaveParameters(termination_position=1.5),
        ParameterError,
        ["termination_position", "1.5", "None"],
        id="termination",
    ),
    pytest.param(lambda: TravellingWave(ac_a=2), ParameterError, ["ac_a", "2", "<= 1"], id="wave-ac-a-2"),
    pytest.param(
        lambda: TravellingWave(speed=2), ParameterError, ["TravellingWave", "speed", "ac_t"], id="wave-unknown-name"
    ),
    # --- solver options
    pytest.param(lambda: SolverOptions(rtol=0.0), ParameterError, ["rtol", "0", ">= 1e-14"], id="rtol-0"),
    pytest.param(lambda: SolverOptions(rtol=1.0), ParameterError, ["rtol", "1", "<= 0.1"], id="rtol-1"),
    pytest.param(lambda: SolverOptions(rtol=0.5), ParameterError, ["rtol", "0.5"], id="rtol-0.5"),
    pytest.param(lambda: SolverOptions(atol=0.0), ParameterError, ["atol", "0", ">= 1e-16"], id="atol-0"),
    pytest.param(lambda: SolverOptions(solver="rk4"), ParameterError, ["solver", "'rk4'", "'idas'"], id="solver"),
    pytest.param(
        lambda: SolverOptions(backend="gpu"), ParameterError, ["backend", "'gpu'", "'compiled'"], id="backend"
    ),
    pytest.param(
        lambda: SolverOptions(linear_solver="mumps"),
        ParameterError,
        ["linear_solver", "'mumps'", "'csparse'"],
        id="linear-solver",
    ),
    pytest.param(lambda: SolverOptions(max_order=6), ParameterError, ["max_order", "6", "<= 5"], id="max-order-6"),
    pytest.param(
        lambda: SolverOptions(duration=math.inf), ParameterError, ["duration", "inf", "> 0 s"], id="duration-inf"
    ),
    pytest.param(
        lambda: SolverOptions(output_step=2.0, duration=1.0),
        ParameterError,
        ["output_step", "2", "duration = 1"],
        id="step-beyond-duration",
    ),
    pytest.param(
        lambda: SolverOptions().replace(tolerance=1e-3),
        ParameterError,
        ["SolverOptions", "tolerance", "rtol"],
        id="replace-unknown-name",
    ),
    # --- parameters_from_dict
    pytest.param(
        lambda: parameters_from_dict(ArmParameters, {"geometry": {"n_segment": 3}}),
        ParameterError,
        ["geometry", "n_segment", "n_segments"],
        id="dict-unknown-key",
    ),
    pytest.param(
        lambda: parameters_from_dict(ArmParameters, {"muscle": {"linear": {"k": 1}}}),
        ParameterError,
        ["muscle.linear", "k", "damping"],
        id="dict-unknown-nested-key",
    ),
    pytest.param(
        lambda: parameters_from_dict(ArmParameters, {"geometry": 3}),
        ParameterError,
        ["geometry", "3", "table"],
        id="dict-group-not-table",
    ),
    pytest.param(
        lambda: parameters_from_dict(ArmParameters, [1, 2], "params"),
        ParameterError,
        ["params", "[1, 2]", "table"],
        id="dict-not-a-dict",
    ),
    # --- activation commands, simulate and the Simulator
    pytest.param(
        lambda: PiecewiseConstantActivation([0.0, 1.0], [[0.5] * 4]),
        ParameterError,
        ["values", "1 rows", "times (2)"],
        id="pw-rows",
    ),
    pytest.param(
        lambda: PiecewiseConstantActivation(["a"], [[0.5] * 4]),
        ParameterError,
        ["PiecewiseConstantActivation.times", "'a'"],
        id="pw-times-not-numbers",
    ),
    pytest.param(
        lambda: PiecewiseConstantActivation([0.0], [["x"] * 4]),
        ParameterError,
        ["PiecewiseConstantActivation.values", "'x'"],
        id="pw-values-not-numbers",
    ),
    pytest.param(
        lambda: PiecewiseConstantActivation([1.0, 0.0], [[0.5] * 4] * 2),
        ParameterError,
        ["times", "increasing"],
        id="pw-times-decrease",
    ),
    pytest.param(
        lambda: PiecewiseConstantActivation([0.0], [[1.5] * 4]),
        ParameterError,
        ["values", "1.5", "[0, 1]"],
        id="pw-value-1.5",
    ),
    pytest.param(
        lambda: oc.simulate(activation=pw(3), model=small_simulator().model),
        ParameterError,
        ["values", "3 columns", f"({N_SMALL})"],
        id="pw-columns",
    ),
    pytest.param(
        lambda: oc.simulate(model=small_simulator().model, initial_q=np.zeros(3)),
        ValueError,
        ["initial q", "(3,)", f"({4 * N_SMALL},)"],
        id="initial-q-shape",
    ),
    pytest.param(
        lambda: small_simulator().initial_state(v=np.zeros((2, 8))),
        ValueError,
        ["initial v", "(2, 8)", f"({4 * N_SMALL},)"],
        id="initial-v-shape",
    ),
    pytest.param(
        lambda: small_simulator().run(TravellingWave(profile="bell")),
        ValueError,
        ["Simulator.run", "activation differs"],
        id="run-other-activation",
    ),
    pytest.param(
        lambda: small_simulator().run(x0=np.zeros(3)),
        ValueError,
        ["x0", "(3,)"],
        id="run-x0-shape",
    ),
    pytest.param(
        lambda: oc.simulate(params={"n_segments": 4}), ParameterError, ["params", "ArmParameters"], id="params-dict"
    ),
    pytest.param(
        lambda: oc.simulate(options="idas"), ParameterError, ["options = 'idas'", "SolverOptions"], id="options-str"
    ),
    pytest.param(
        lambda: oc.Simulator(activation=0.5), ParameterError, ["activation = 0.5", "Activation"], id="activation-float"
    ),
    pytest.param(
        lambda: small_simulator().run(x0=np.full(2 * small_simulator().model.n_q, np.nan)),
        ValueError,
        ["x0", "NaN"],
        id="run-x0-nan",
    ),
    pytest.param(
        lambda: small_simulator().run("wave"), ParameterError, ["activation = 'wave'", "Activation"], id="run-str"
    ),
    pytest.param(
        lambda: oc.simulate(small_simulator().model.params, initial_q=np.zeros(small_simulator().model.n_q)),
        ParameterError,
        ["initial q", "Jacobian is singular"],
        id="initial-q-degenerate",
    ),
    # numbers too large to convert (hundreds of digits), and sizes that cannot fit
    pytest.param(
        lambda: GeometryParameters(n_segments=10**400),
        ParameterError,
        ["n_segments", "401 digits", "<= 400"],
        id="n-huge",
    ),
    pytest.param(
        lambda: SolverOptions(max_num_steps=10**400),
        ParameterError,
        ["max_num_steps", "401 digits", "at most 2147483647"],
        id="steps-huge",
    ),
    pytest.param(
        lambda: SolverOptions(max_num_steps=2**40), ParameterError, ["max_num_steps = 1099511627776"], id="steps-2^40"
    ),
    pytest.param(lambda: SolverOptions(rtol=10**400), ParameterError, ["rtol", "401 digits"], id="rtol-huge-int"),
    pytest.param(
        lambda: SolverOptions(output_step=1e-9),
        ParameterError,
        ["output_step = 1e-09", "1.5e+09 output times", "1,000,000"],
        id="output-step-tiny",
    ),
    pytest.param(
        lambda: SolverOptions(duration=1e7, output_step=1.0), ParameterError, ["1e+07 output times"], id="duration-huge"
    ),
    # 2 segments: the default initial shape folds the first compartment (the documented least is 3)
    pytest.param(lambda: GeometryParameters(n_segments=2), ParameterError, ["n_segments = 2", ">= 3"], id="n-2"),
    # rerun of something that is not a trajectory's metadata
    pytest.param(lambda: oc.rerun({}), ParameterError, ["metadata['params'] is missing"], id="rerun-empty"),
    pytest.param(lambda: oc.rerun([1]), ParameterError, ["list", "not a trajectory's metadata"], id="rerun-list"),
    pytest.param(
        lambda: oc.rerun({"params": 3, "solver": {}, "activation": {}}),
        ParameterError,
        ["metadata['params'] is int 3"],
        id="rerun-params-int",
    ),
    pytest.param(
        lambda: oc.rerun({"params": {}, "activation": {}}),
        ParameterError,
        ["metadata['solver'] is missing"],
        id="rerun-no-solver",
    ),
    pytest.param(
        lambda: oc.rerun({"params": {"geometry": []}, "solver": {}, "activation": {}}),
        ParameterError,
        ["geometry", "[]"],
        id="rerun-geometry-list",
    ),
    pytest.param(
        lambda: oc.rerun({"params": {}, "solver": {}, "activation": {"kind": "travelling_wave", "wave": 3}}),
        ParameterError,
        ["metadata['activation']", "not a stored command"],
        id="rerun-activation-bad",
    ),
    pytest.param(
        lambda: oc.minimal_amplitude(0.5, options={"threshold": 0.9}),
        ParameterError,
        ["options = {'threshold': 0.9}", "AmplitudeOptions"],
        id="amplitude-options-dict",
    ),
    # --- the amplitude curve's grid (octo-arm amplitude-curve --from --to --points)
    pytest.param(lambda: target_times(0.4, 0.6, 0), ParameterError, ["points = 0", ">= 1", "<= 10000"], id="curve-0"),
    pytest.param(lambda: target_times(0.4, 0.6, 2.0), ParameterError, ["points = 2.0", "integer"], id="curve-2.0"),
    pytest.param(
        lambda: target_times(0.4, 0.6, int(HUGE)), ParameterError, ["points", "400 digits", "<= 10000"], id="curve-huge"
    ),
    pytest.param(lambda: target_times(0.0, 0.6, 3), ParameterError, ["t_from = 0", "(0, 60] s"], id="curve-from-0"),
    pytest.param(lambda: target_times(0.4, 61, 3), ParameterError, ["t_to = 61", "(0, 60] s"], id="curve-to-61"),
    pytest.param(
        lambda: target_times(0.4, math.nan, 3), ParameterError, ["t_to = nan", "(0, 60] s"], id="curve-to-nan"
    ),
    pytest.param(
        lambda: target_times(0.5, 0.4, 3), ParameterError, ["t_to = 0.4", ">= t_from = 0.5 s"], id="curve-to-before"
    ),
    pytest.param(lambda: target_times("0.4", 0.6, 3), ParameterError, ["t_from = '0.4'", "number"], id="curve-str"),
    # --- figures (octo-arm simulate --plot, plot --snapshots)
    pytest.param(lambda: _snapshots(0), ParameterError, ["n_snapshots = 0", ">= 1"], id="snapshots-0"),
    pytest.param(lambda: _snapshots(2.5), ParameterError, ["n_snapshots = 2.5", "integer"], id="snapshots-2.5"),
    pytest.param(lambda: _reach_snapshots(-1), ParameterError, ["n_snapshots = -1", ">= 1"], id="reach-snapshots"),
    # --- a free-form task (octo-arm free-form --task --target-x --target-y)
    pytest.param(
        lambda: Task("hold", 0.5, target=(0.1, 0.0)),
        ParameterError,
        ["target = (0.1, 0.0)", "'point'"],
        id="task-target-not-point",
    ),
]


@pytest.mark.parametrize(("call", "error", "fragments"), API_CASES)
def test_api_rejects_bad_input(call: Callable[[], Any], error: type[Exception], fragments: list[str]) -> None:
    """The call raises ``error`` (exactly that class or a subclass) with every fragment in its message."""
    with pytest.raises(error) as info:
        call()
    message = str(info.value)
    for text in fragments:
        assert text in message, f"{text!r} not in {message!r}"


# ============================================================================ 2. the command line
CLI_CASES = [
    # simulate: the model's parameters (named by our own validation)
    pytest.param(["simulate", "--segments", "1"], ["n_segments = 1", ">= 3"], id="segments-1"),
    pytest.param(["simulate", "--shear-viscosity", "-1"], ["shear_viscosity = -1", ">= 0"], id="shear-viscosity-neg"),
    pytest.param(["optimize", "--target-time", "0.8", "--shear-viscosity", "x"], ["--shear-viscosity"], id="opt-shear"),
    pytest.param(["simulate", "--segments", "2.5"], ["--segments", "'2.5'"], id="segments-2.5"),
    pytest.param(["simulate", "--segments", "many"], ["--segments", "'many'"], id="segments-word"),
    pytest.param(["simulate", "--ac-a", "2"], ["ac_a = 2", "<= 1"], id="ac-a-2"),
    pytest.param(["simulate", "--ac-a", "1.2"], ["ac_a = 1.2"], id="ac-a-1.2"),
    pytest.param(["simulate", "--ac-a", "nan"], ["ac_a = nan", "finite"], id="ac-a-nan"),
    pytest.param(["simulate", "--ac-t", "-1"], ["ac_t = -1", "> 0"], id="ac-t-neg"),
    pytest.param(["simulate", "--rtol", "0"], ["rtol = 0", ">= 1e-14"], id="rtol-0"),
    pytest.param(["simulate", "--rtol", "1"], ["rtol = 1", "<= 0.1"], id="rtol-1"),
    pytest.param(["simulate", "--atol", "-1"], ["atol = -1"], id="atol-neg"),
    pytest.param(["simulate", "--duration", "0"], ["duration = 0", "> 0"], id="duration-0"),
    pytest.param(["simulate", "--duration", "inf"], ["duration = inf", "finite"], id="duration-inf"),
    pytest.param(["simulate", "--duration", "0.001"], ["duration = 0.001"], id="duration-below-output-step"),
    pytest.param(["simulate", "--snapshots", "0"], ["--snapshots = 0", ">= 1"], id="snapshots-0"),
    # simulate: choices (argparse)
    pytest.param(["simulate", "--solver", "foo"], ["--solver", "'foo'", "idas"], id="solver-foo"),
    pytest.param(["simulate", "--backend", "gpu"], ["--backend", "'gpu'", "vm"], id="backend-gpu"),
    pytest.param(["simulate", "--muscle", "hill"], ["--muscle", "'hill'", "nonlinear"], id="muscle-hill"),
    pytest.param(["simulate", "--profile", "square"], ["--profile", "'square'", "bell"], id="profile-square"),
    pytest.param(["simulate", "--bogus"], ["--bogus"], id="unknown-flag"),
    pytest.param(["simulate", "--ac-a"], ["--ac-a", "expected one argument"], id="flag-without-value"),
    # subcommands
    pytest.param(["simulat"], ["'simulat'", "simulate"], id="unknown-subcommand"),
    pytest.param([], ["command"], id="no-subcommand"),
    pytest.param(["export", "--segments", "1", "--out", "exp"], ["n_segments = 1"], id="export-segments-1"),
    pytest.param(["export", "--segments", "4"], ["--out"], id="export-without-out"),
    pytest.param(["sweep", "--config", "s.toml", "--workers", "0"], ["--workers = 0", ">= 1"], id="sweep-workers-0"),
    # analyze, plot, animate: options are checked before the run is read
    pytest.param(["analyze"], ["required", "RUN.npz"], id="analyze-without-run"),
    pytest.param(
        ["analyze", "run.npz", "--velocity-window", "-1"], ["--velocity-window = -1"], id="velocity-window-neg"
    ),
    pytest.param(
        ["analyze", "run.npz", "--tip-fraction", "1.5"], ["--tip-fraction = 1.5", "(0, 1]"], id="tip-fraction"
    ),
    pytest.param(["analyze", "run.npz", "--curvature-threshold", "0"], ["--curvature-threshold = 0"], id="curvature-0"),
    pytest.param(["plot", "run.npz", "--kind", "speed", "--out", "f.png"], ["--kind", "'speed'"], id="plot-kind"),
    pytest.param(
        ["plot", "run.npz", "--kind", "velocity", "--out", "f.xyz"], ["--out = 'f.xyz'", ".png"], id="plot-format"
    ),
    pytest.param(
        ["plot", "run.npz", "--kind", "velocity", "--out", "f.png", "--snapshots", "0"],
        ["--snapshots = 0"],
        id="plot-snapshots-0",
    ),
    pytest.param(["animate", "run.npz", "--out", "a.avi"], ["--out = 'a.avi'"], id="animate-format"),
    pytest.param(["animate", "run.npz", "--out", "a.gif", "--every", "0"], ["--every = 0"], id="animate-every-0"),
    pytest.param(["animate", "run.npz", "--out", "a.gif", "--fps", "0"], ["--fps = 0"], id="animate-fps-0"),
    # free-form and simulate --activation-file (docs/optimal_control.md)
    pytest.param(["free-form"], ["--target-time"], id="free-form-without-target-time"),
    pytest.param(["free-form", "--target-time", "0"], ["target-time", "target_time = 0"], id="free-form-time-0"),
    pytest.param(["free-form", "--target-time", "x"], ["--target-time", "'x'"], id="free-form-time-word"),
    pytest.param(["free-form", "--target-time", "nan"], ["--target-time = nan"], id="free-form-time-nan"),
    pytest.param(["free-form", "--target-time", "0.5", "--hold", "-1"], ["hold = -1"], id="free-form-hold-neg"),
    pytest.param(["free-form", "--target-time", "0.5", "--task", "reach"], ["--task", "'reach'"], id="free-form-task"),
    pytest.param(["free-form", "--target-time", "0.5", "--task", "point"], ["--target-x"], id="free-form-point"),
    pytest.param(
        ["free-form", "--target-time", "0.5", "--target-x", "0.1", "--target-y", "0"],
        ["--target-x", "--task point"],
        id="free-form-target-without-point",
    ),
    pytest.param(
        [
            "free-form",
            "--target-time",
            "0.5",
            "--task",
            "point",
            "--target-x",
            "0.1",
            "--target-y",
            "0",
            "--tolerance",
            "0",
        ],
        ["tolerance = 0"],
        id="free-form-tolerance-0",
    ),
    pytest.param(["free-form", "--target-time", "0.5", "--threshold", "1.5"], ["threshold = 1.5"], id="ff-threshold"),
    pytest.param(["free-form", "--target-time", "0.5", "--segments", "1"], ["n_segments = 1"], id="free-form-segs-1"),
    pytest.param(["free-form", "--target-time", "0.5", "--intervals", "0"], ["--intervals", ">= 1"], id="ff-intervals"),
    pytest.param(["free-form", "--target-time", "0.5", "--mesh", "0"], ["--mesh", ">= 1"], id="free-form-mesh-0"),
    pytest.param(["free-form", "--target-time", "0.5", "--method", "rk4"], ["--method", "'rk4'"], id="ff-method"),
    pytest.param(["free-form", "--target-time", "0.5", "--starts", "wave,foo"], ["--starts", "foo"], id="ff-starts"),
    pytest.param(["free-form", "--target-time", "0.5", "--max-iter", "0"], ["--max-iter", ">= 1"], id="ff-max-iter"),
    pytest.param(["free-form", "--target-time", "0.5", "--max-iter", HUGE], ["--max-iter", "digits"], id="ff-it-huge"),
    pytest.param(["free-form", "--target-time", "0.5", "--intervals", HUGE], ["--intervals", "digits"], id="ff-k-huge"),
    pytest.param(["sweep", "--config", "s.toml", "--workers", HUGE], ["--workers", "400 digits"], id="workers-huge"),
    pytest.param(
        ["free-form", "--target-time", "0.5", "--field", "f.json", "--json", "f.json"],
        ["--json", "--field"],
        id="free-form-field-is-json",
    ),
    pytest.param(
        ["simulate", "--activation-file", "missing.npz"], ["missing.npz", "does not exist"], id="activation-missing"
    ),
    pytest.param(["animate", "run.npz", "--out", "a.gif", "--fps", "1e400"], ["--fps = inf"], id="animate-fps-inf"),
    # numbers too large to convert (hundreds of digits), in every integer flag
    pytest.param(["simulate", "--segments", HUGE], ["n_segments", "400 digits"], id="segments-huge"),
    pytest.param(["export", "--segments", HUGE, "--out", "e"], ["n_segments", "400 digits"], id="export-segments-huge"),
    pytest.param(["simulate", "--snapshots", HUGE], ["--snapshots", "400 digits", "<= 1000"], id="snapshots-huge"),
    pytest.param(
        ["plot", "run.npz", "--kind", "snapshots", "--out", "f.png", "--snapshots", HUGE],
        ["--snapshots", "400 digits"],
        id="plot-snapshots-huge",
    ),
    pytest.param(
        ["amplitude-curve", "--from", "0.5", "--to", "0.6", "--points", HUGE, "--out", "c.csv"],
        ["--points", "400 digits", "<= 10000"],
        id="curve-points-huge",
    ),
    pytest.param(
        ["amplitude-curve", "--from", "0.5", "--to", "0.4", "--out", "c.csv"],
        ["--to = 0.4", ">= --from = 0.5 s"],
        id="curve-to-before-from",
    ),
    pytest.param(
        ["optimize", "--target-time", "0.8", "--segments", HUGE], ["n_segments", "400 digits"], id="opt-segments-huge"
    ),
    # work that cannot fit, refused with its size before any
    pytest.param(["simulate", "--output-step", "1e-9"], ["output_step = 1e-09", "output times"], id="output-step-tiny"),
    # the documented least number of segments
    pytest.param(["simulate", "--segments", "2"], ["n_segments = 2", ">= 3"], id="segments-2"),
    pytest.param(["compile", "--segments", "2"], ["n_segments = 2", ">= 3"], id="compile-segments-2"),
    pytest.param(["compile", "--solver", "rk4"], ["--solver", "'rk4'"], id="compile-solver"),
    # outputs that are inputs
    pytest.param(
        ["export", "--config", "d/model_card.json", "--out", "d"],
        ["--out = ", "would write over the input --config", "model_card.json"],
        id="export-over-its-config",
    ),
    pytest.param(
        ["export", "--config", "d/casadi/x.toml", "--out", "d", "--format", "casadi"],
        ["would write over the input --config"],
        id="export-over-a-config-inside",
    ),
    pytest.param(
        ["sweep", "--config", "d/summary.csv", "--out", "d"],
        ["would write over the input --config"],
        id="sweep-over-config",
    ),
    pytest.param(
        ["amplitude-curve", "--from", "0.5", "--to", "0.6", "--config", "c.csv.json", "--out", "c.csv"],
        ["--out = 'c.csv' writes 'c.csv.json'", "--config"],
        id="curve-companion-over-config",
    ),
    pytest.param(
        ["amplitude-curve", "--from", "0.5", "--to", "0.6", "--out", "a.csv.json"]
        + ["--plot", "p.png", "--compare", "a.csv"],
        ["--out = 'a.csv.json' is the input --compare"],
        id="curve-out-over-compared-json",
    ),
]


def exit_status(argv: Sequence[str]) -> int:
    """``octo-arm argv`` in-process: the status main() returns, or the one argparse exits with."""
    try:
        return cli.main(list(argv))
    except SystemExit as exc:
        return int(exc.code or 0)


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """Run in an empty directory where simulating, exporting or sweeping fails the test."""

    def must_not_run(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("bad input reached the work it should have stopped")

    monkeypatch.setattr(sys.modules["octo_casadi.cli.simulate"], "simulate", must_not_run)
    monkeypatch.setattr(sys.modules["octo_casadi.export"], "export_from_cli", must_not_run)  # oc.export is a function
    monkeypatch.setattr(sweep_module, "run_sweep", must_not_run)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def one_error_line(err: str) -> str:
    """The single line of stderr (no traceback)."""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize(("argv", "fragments"), CLI_CASES)
def test_cli_rejects_bad_input(
    argv: list[str], fragments: list[str], no_work: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Exit status 2 and one line on stderr naming the flag or parameter; nothing simulated or written."""
    assert exit_status(argv) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "error" in line
    for text in fragments:
        assert text in line, f"{text!r} not in {line!r}"
    assert list(no_work.iterdir()) == []


OCTO_ARM = shutil.which("octo-arm")

SUBPROCESS_CASES = [
    pytest.param(
        [sys.executable, "-m", "octo_casadi.cli", "simulate", "--segments", "0"],
        ["n_segments = 0"],
        id="module-segments-0",
    ),
    pytest.param(
        [sys.executable, "-m", "octo_casadi.cli", "analyze", "missing.npz"],
        ["missing.npz", "does not exist"],
        id="module-missing-run",
    ),
    pytest.param(
        [OCTO_ARM or "octo-arm", "simulate", "--rtol", "0", "--backend", "vm"],
        ["rtol = 0"],
        id="script-rtol-0",
        marks=pytest.mark.skipif(OCTO_ARM is None, reason="the octo-arm entry point is not installed"),
    ),
]


@pytest.mark.parametrize(("command", "fragments"), SUBPROCESS_CASES)
def test_cli_process_has_no_traceback(command: list[str], fragments: list[str], tmp_path: Path) -> None:
    """A real process: exit status 2, one line on stderr, no traceback."""
    proc = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    line = one_error_line(proc.stderr)
    for text in fragments:
        assert text in line, f"{text!r} not in {line!r}"


# ============================================================================ 3. files
# --- trajectory files (.npz)
T_SMALL = 3


def good_arrays() -> dict[str, np.ndarray]:
    """Arrays of a trajectory of T_SMALL times of a 4-segment arm (values irrelevant here)."""
    points = np.zeros((T_SMALL, N_SMALL + 1, 2))
    points[..., 0] = np.linspace(0.0, 0.24, N_SMALL + 1)
    return {
        "t": np.linspace(0.0, 0.02, T_SMALL),
        "ventral": points,
        "dorsal": points + [0.0, 0.01],
        "ventral_velocity": np.zeros_like(points),
        "dorsal_velocity": np.zeros_like(points),
        "pressure": np.zeros((T_SMALL, N_SMALL)),
        "activation": np.zeros((T_SMALL, N_SMALL)),
    }


def save_good(path: Path) -> None:
    oc.Trajectory(**good_arrays(), metadata={"status": "success"}).save(path)


def savez(path: Path, metadata: Any = None, **arrays: Any) -> None:
    """An .npz with the given arrays and, unless None, a metadata entry (a dict becomes its JSON string)."""
    if metadata is not None:
        arrays["metadata"] = np.array(json.dumps(metadata)) if isinstance(metadata, dict | list) else metadata
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


OURS = {"format": "octo_casadi.trajectory", "format_version": FORMAT_VERSION}


def truncate(path: Path) -> None:
    save_good(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def newer_version(path: Path) -> None:
    """A file as a later octo_casadi would write it: our layout, format_version + 1."""
    savez(path, {**OURS, "format_version": FORMAT_VERSION + 1}, **good_arrays())


def absurd_header(path: Path) -> None:
    """Our arrays, with the ventral positions' header claiming 2e12 values (16 TB) over a few bytes."""
    import zipfile

    savez(path, OURS, **good_arrays())
    with zipfile.ZipFile(path) as zf:
        entries = {n: zf.read(n) for n in zf.namelist()}
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (1_000_000, 1_000_000, 2)}
    )
    entries["ventral.npy"] = header.getvalue() + bytes(64)
    with zipfile.ZipFile(path, "w") as zf:
        for name, body in entries.items():
            zf.writestr(name, body)


def npy(path: Path) -> None:
    with open(path, "wb") as fh:
        np.save(fh, np.arange(5))


NPZ_CASES = [
    pytest.param(lambda p: None, ["does not exist"], id="missing"),
    pytest.param(lambda p: p.mkdir(), ["is not a file"], id="directory"),
    pytest.param(lambda p: p.write_bytes(b""), ["truncated or foreign"], id="empty"),
    pytest.param(truncate, ["truncated or foreign"], id="truncated"),
    pytest.param(lambda p: p.write_text("time,x\n0,1\n"), ["not a readable trajectory"], id="text"),
    pytest.param(npy, ["not an .npz archive"], id="npy-not-npz"),
    pytest.param(lambda p: savez(p, x=np.arange(3)), ["no metadata"], id="foreign-npz"),
    pytest.param(
        lambda p: savez(p, np.array([{"a": 1}], dtype=object)), ["truncated or foreign"], id="pickled-metadata"
    ),
    pytest.param(lambda p: savez(p, np.array("{not json")), ["truncated or foreign"], id="metadata-not-json"),
    pytest.param(lambda p: savez(p, [1, 2]), ["not a JSON object"], id="metadata-json-list"),
    pytest.param(lambda p: savez(p, {"format": "other", "format_version": 1}), ["format 'other'"], id="other-format"),
    pytest.param(
        newer_version,
        [f"format_version {FORMAT_VERSION + 1}", f"up to {FORMAT_VERSION}", "upgrade"],
        id="newer-version",
    ),
    pytest.param(
        lambda p: savez(p, {**OURS, "format_version": "1"}, **good_arrays()),
        ["format_version '1'", "not a version number"],
        id="version-string",
    ),
    pytest.param(
        lambda p: savez(p, {**OURS, "format_version": True}, **good_arrays()),
        ["format_version True", "not a version number"],
        id="version-bool",
    ),
    pytest.param(
        lambda p: savez(p, OURS, t=np.zeros(2)), ["lacks the arrays", "ventral", "activation"], id="lacking-arrays"
    ),
    pytest.param(
        lambda p: savez(p, OURS, **{**good_arrays(), "ventral": np.zeros(3)}),
        ["inconsistent shapes", "ventral (3,)"],
        id="inconsistent-shapes",
    ),
    pytest.param(
        lambda p: savez(p, OURS, **{**good_arrays(), "t": np.zeros(5)}),
        ["inconsistent shapes", "t (5,)"],
        id="too-many-times",
    ),
    pytest.param(
        lambda p: savez(p, OURS, **{k: v[:0] for k, v in good_arrays().items()}),
        ["holds no frames"],
        id="no-frames",
    ),
    # legal in form, absurd in content
    pytest.param(absurd_header, ["ventral", "claiming shape (1000000, 1000000, 2)", "corrupt"], id="absurd-shape"),
    pytest.param(
        lambda p: savez(p, OURS, **{**good_arrays(), "ventral": good_arrays()["ventral"] * np.nan}),
        ["non-finite values in ventral", "frame 0"],
        id="nan-positions",
    ),
    pytest.param(
        lambda p: savez(p, OURS, **{**good_arrays(), "t": np.array(["0", "0.01", "0.02"])}),
        ["holds t as <U4 values, not real numbers"],
        id="times-as-strings",
    ),
    pytest.param(
        lambda p: savez(p, OURS, **{**good_arrays(), "t": np.array([0.0, 0.02, 0.01])}),
        ["times t that do not increase"],
        id="times-decreasing",
    ),
    pytest.param(
        lambda p: savez(p, OURS, **{**good_arrays(), "pressure": np.zeros((T_SMALL, N_SMALL), dtype=complex)}),
        ["pressure as complex128"],
        id="complex-pressure",
    ),
]

READERS = {
    "analyze": ["analyze", "bad.npz"],
    "plot": ["plot", "bad.npz", "--kind", "snapshots", "--out", "f.png"],
    "animate": ["animate", "bad.npz", "--out", "a.gif", "--no-progress"],
}


@pytest.mark.parametrize(("write", "fragments"), NPZ_CASES)
@pytest.mark.parametrize("reader", ["Trajectory.load", *READERS])
def test_bad_trajectory_file(
    reader: str,
    write: Callable[[Path], None],
    fragments: list[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """TrajectoryFileError from the API, exit status 2 from the commands; the message names the file."""
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "bad.npz"
    write(path)
    if reader == "Trajectory.load":
        with pytest.raises(TrajectoryFileError) as info:
            oc.Trajectory.load(path)
        message = str(info.value)
    else:
        assert exit_status(READERS[reader]) == 2
        message = one_error_line(capsys.readouterr().err)
        assert not (tmp_path / "f.png").exists() and not (tmp_path / "a.gif").exists()
    for text in ["bad.npz", *fragments]:
        assert text in message, f"{text!r} not in {message!r}"


# --- run configurations (.toml)
DIRECTORY = object()
"""Marks the case where the config path is a directory."""

TOML_CASES = [
    pytest.param(None, ["does not exist"], id="missing-file"),
    pytest.param(DIRECTORY, ["is not a file"], id="directory"),
    pytest.param("[solver\n", ["not valid TOML", "line 1"], id="syntax-error"),
    pytest.param("[solver]\nrtol = 1e-3\nrtol = 1e-4\n", ["not valid TOML", "line 3"], id="duplicate-key"),
    pytest.param(b"\xff\xfe[geometry]\n", ["not valid TOML", "utf-8"], id="not-utf8"),
    pytest.param("[muscles]\nmodel = 'linear'\n", ["unknown table(s) [muscles]", "muscle"], id="unknown-table"),
    pytest.param("[muscle.hill]\nx = 1\n", ["muscle", "unknown parameter(s) hill"], id="unknown-subtable"),
    pytest.param(
        "[geometry]\nn_segment = 3\n", ["geometry: unknown parameter(s) n_segment", "n_segments"], id="unknown-key"
    ),
    pytest.param("[solver]\nrtol = 'tight'\n", ["rtol = 'tight' is not a number"], id="string-for-number"),
    pytest.param("[geometry]\nn_segments = [1, 2]\n", ["n_segments = [1, 2]", "not a number"], id="array-for-integer"),
    pytest.param("[solver]\nbackend = true\n", ["backend = True", "'vm'"], id="bool-for-choice"),
    pytest.param("[activation]\nac_a = 3.0\n", ["ac_a = 3", "<= 1"], id="out-of-range"),
    pytest.param("[solver]\nduration = inf\n", ["duration = inf", "finite"], id="infinite"),
    pytest.param("geometry = 3\n", ["'geometry' must be a table"], id="value-for-table"),
    pytest.param("[muscle]\nnonlinear = 1\n", ["muscle.nonlinear must be a table"], id="value-for-subtable"),
    pytest.param(f"[geometry]\nn_segments = {HUGE}\n", ["n_segments", "400 digits"], id="huge-integer"),
    pytest.param(f"[activation]\nac_t = {HUGE}\n", ["ac_t", "400 digits"], id="huge-integer-for-float"),
    pytest.param("[solver]\nmax_num_steps = 9223372036854775807\n", ["max_num_steps", "2147483647"], id="int64-max"),
    pytest.param("[solver]\noutput_step = 1e-12\n", ["output_step = 1e-12", "output times"], id="output-step-tiny"),
]


def write_config(tmp_path: Path, content: Any) -> Path:
    path = tmp_path / "run.toml"
    if content is DIRECTORY:
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    return path


@pytest.mark.parametrize(("content", "fragments"), TOML_CASES)
def test_bad_config_file_api(content: Any, fragments: list[str], tmp_path: Path) -> None:
    """load_config raises ConfigError naming the file and the entry."""
    with pytest.raises(ConfigError) as info:
        load_config(write_config(tmp_path, content))
    for text in ["run.toml", *fragments]:
        assert text in str(info.value), f"{text!r} not in {str(info.value)!r}"


@pytest.mark.parametrize(("content", "fragments"), TOML_CASES)
def test_bad_config_file_cli(
    content: Any, fragments: list[str], no_work: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``octo-arm simulate --config`` exits with status 2 and one line naming the file and the entry."""
    write_config(no_work, content)
    assert exit_status(["simulate", "--config", "run.toml", "--out", "r.npz"]) == 2
    line = one_error_line(capsys.readouterr().err)
    for text in ["run.toml", *fragments]:
        assert text in line, f"{text!r} not in {line!r}"
    assert not (no_work / "r.npz").exists()


# --- exported models (.casadi files and the model card)
@pytest.fixture(scope="module")
def export_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 3-segment export with the .casadi functions and the model card (written once)."""
    out = tmp_path_factory.mktemp("export") / "arm"
    arm = ArmParameters(geometry=GeometryParameters(n_segments=3))
    oc.export_model(arm, None, out, ("casadi", "card"), options=SolverOptions(duration=0.05))
    return out


def edit_card(directory: Path, change: Callable[[dict[str, Any]], Any]) -> None:
    path = directory / "model_card.json"
    card = json.loads(path.read_text())
    path.write_text(json.dumps(change(card)))


def cut(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:100])


DAE = "casadi/octo_arm_dae.casadi"

EXPORT_CASES = [
    pytest.param(
        lambda d: (d / DAE).unlink() or load_exported(d),
        FileNotFoundError,
        ["octo_arm_dae.casadi", "octo_arm_dae.c", "missing"],
        id="casadi-file-missing",
    ),
    pytest.param(
        lambda d: (d / DAE).unlink() or load_exported(d, backend="casadi"),
        FileNotFoundError,
        ["octo_arm_dae.casadi", "missing"],
        id="casadi-file-missing-casadi-backend",
    ),
    pytest.param(
        lambda d: cut(d / DAE) or load_exported(d),
        ValueError,
        ["octo_arm_dae.casadi", "sha256 differs"],
        id="casadi-file-truncated",
    ),
    pytest.param(
        lambda d: (d / "casadi/octo_arm_activation.casadi").write_bytes(b"") or load_exported(d),
        ValueError,
        ["octo_arm_activation.casadi", "sha256 differs"],
        id="casadi-file-empty",
    ),
    pytest.param(
        lambda d: (d / "model_card.json").write_text('{"format": '),
        ValueError,
        ["model_card.json", "not valid JSON"],
        id="card-truncated",
    ),
    pytest.param(
        lambda d: edit_card(d, lambda c: {k: v for k, v in c.items() if k != "numeric"}),
        ValueError,
        ["model_card.json", "incomplete", "numeric"],
        id="card-missing-key",
    ),
    pytest.param(
        lambda d: (d / "model_card.json").write_bytes(b"\xff\xfe"),
        ValueError,
        ["model_card.json", "not valid JSON"],
        id="card-not-utf8",
    ),
    pytest.param(
        lambda d: (d / "model_card.json").write_text("[1, 2]"),
        ValueError,
        ["model_card.json", "not an octo_casadi model card"],
        id="card-foreign",
    ),
    pytest.param(
        lambda d: edit_card(d, lambda c: {**c, "format_version": c["format_version"] + 1}),
        ValueError,
        ["model_card.json", f"format_version {CARD_VERSION + 1}"],
        id="card-newer-version",
    ),
    *(
        pytest.param(
            lambda d, change=change: edit_card(d, change),
            ValueError,
            ["model_card.json", "malformed model card", *fragments],
            id=f"card-malformed-{name}",
        )
        for name, change, fragments in [
            ("n_q-text", lambda c: c["layout"].update(n_q="12") or c, ["layout.n_q = '12'", "int"]),
            ("n_q-mismatch", lambda c: c["layout"].update(n_q=8) or c, ["layout.n_q = 8", "n_segments = 3"]),
            ("layout-list", lambda c: {**c, "layout": []}, ["layout.n_segments is missing"]),
            ("x0-short", lambda c: c["numeric"].update(x0=[0.0, 1.0]) or c, ["numeric.x0", "(2,)", "(24,)"]),
            ("x0-text", lambda c: c["numeric"].update(x0=["a"] * 24) or c, ["numeric.x0", "not numbers"]),
            ("grid-dict", lambda c: c["simulation"].update(grid={}) or c, ["simulation.grid", "dict", "list"]),
            ("grid-falling", lambda c: c["simulation"].update(grid=[0.0, 0.05, 0.01]) or c, ["simulation.grid"]),
            ("output-index", lambda c: c["simulation"].update(output_index=[0, 99]) or c, ["output_index"]),
            ("dae-missing", lambda c: c["functions"].pop("dae") and c, ["functions.dae is missing"]),
            ("file-missing", lambda c: c["functions"]["pressure"].pop("file") and c, ["functions.pressure.file"]),
            ("file-outside", lambda c: c["functions"]["pressure"].update(file="../x.casadi") or c, ["not a path"]),
            ("files-list", lambda c: {**c, "files": []}, ["files", "list", "dict"]),
            ("prefix-path", lambda c: {**c, "prefix": "../octo"}, ["prefix = '../octo'", "C identifier"]),
            ("solver-none", lambda c: c["integrator"].update(solver=None) or c, ["integrator.solver = 'None'"]),
            ("p-values", lambda c: c["activation"].update(p_values=[0.5]) or c, ["activation.p_values", "(2,)"]),
            ("no-solver", lambda c: c["octo_casadi"].pop("solver") and c, ["octo_casadi.solver is missing"]),
        ]
    ),
    pytest.param(
        lambda d: load_exported(d, backend="fortran"),
        ParameterError,
        ["backend = 'fortran'", "'casadi'"],
        id="backend-fortran",
    ),
    pytest.param(
        lambda d: load_exported(d, solver="rk4"), ParameterError, ["solver = 'rk4'", "'idas'"], id="solver-rk4"
    ),
    pytest.param(
        lambda d: load_exported(d).run(x0=np.zeros(3)), ValueError, ["x0", "(3,)", "(24,)"], id="run-x0-shape"
    ),
    pytest.param(
        lambda d: load_exported(d).run(p=[0.5, 1.0, 2.0]), ValueError, ["p has 3 entries", "ac_a"], id="run-p-size"
    ),
    pytest.param(lambda d: load_exported(d).run(p=[5.0, 1.0]), ParameterError, ["ac_a = 5"], id="run-p-ac_a-5"),
    pytest.param(
        lambda d: load_exported(d).function("nope"), ParameterError, ["'nope' is unknown", "pressure"], id="fn-unknown"
    ),
    pytest.param(lambda d: load_exported(d).run(p=[0.5, -1.0]), ParameterError, ["ac_t = -1"], id="run-p-ac_t-neg"),
]


@pytest.mark.parametrize(("damage", "error", "fragments"), EXPORT_CASES)
def test_bad_export(
    damage: Callable[[Path], Any], error: type[Exception], fragments: list[str], export_dir: Path, tmp_path: Path
) -> None:
    """load_exported (or the loaded simulator) refuses a damaged export, naming the file or the parameter.

    ``damage`` gets a fresh copy of the export; cases that only damage a file leave loading it to the test.
    """
    directory = tmp_path / "arm"
    shutil.copytree(export_dir, directory)
    with pytest.raises(error) as info:
        damage(directory)
        load_exported(directory)
    for text in fragments:
        assert text in str(info.value), f"{text!r} not in {str(info.value)!r}"


def test_analyze_a_run_without_parameters_names_the_file(tmp_path, capsys):
    """A sound trajectory file whose metadata lacks the arm: analyze says which file and what to do."""
    path = tmp_path / "bare.npz"
    savez(path, OURS, **good_arrays())
    assert cli.main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "bare.npz" in err and "params" in err and len(err.splitlines()) == 1 and "Traceback" not in err


# ------------------------------------------------------------------ output paths, checked before any work
OUTPUT_CASES = [
    pytest.param(["simulate", "--out", "adir"], ["--out = 'adir'", "is a directory"], id="simulate-out-directory"),
    pytest.param(["simulate", "--out", "new/"], ["--out = 'new/'", "is a directory"], id="simulate-out-slash"),
    pytest.param(["simulate", "--out", "afile/x.npz"], ["--out = 'afile/x.npz'", "cannot be written"], id="under-file"),
    pytest.param(["simulate", "--plot", "fifo.png"], ["--plot = 'fifo.png'", "not a regular file"], id="plot-fifo"),
    pytest.param(["optimize", "--target-time", "0.8", "--json", "adir"], ["--json = 'adir'"], id="optimize-json"),
    pytest.param(
        ["amplitude-curve", "--from", "0.5", "--to", "0.6", "--out", "adir"], ["--out = 'adir'"], id="curve-out"
    ),
    pytest.param(
        ["amplitude-curve", "--from", "0.5", "--to", "0.6", "--out", "c.csv", "--plot", "c.png", "--compare", "no.csv"],
        ["--compare = 'no.csv'", "does not exist"],
        id="curve-compare-missing",
    ),
    pytest.param(["sweep", "--config", "s.toml", "--out", "afile"], ["--out = 'afile'", "not a directory"], id="sweep"),
    # names within the file system's limit (255) whose temporary file, or partial result on Ctrl-C, are not
    pytest.param(["simulate", "--out", "x" * 250 + ".npz"], ["--out = 'xxx", "shorter"], id="out-tmp-long"),
    pytest.param(["simulate", "--out", "x" * 226 + ".npz"], ["partial result", "shorter"], id="out-partial-long"),
    pytest.param(["analyze", "r.npz", "--json", "j" * 245 + ".json"], ["--json = 'jjj", "shorter"], id="json-tmp-long"),
    pytest.param(
        ["amplitude-curve", "--from", "0.5", "--to", "0.6", "--out", "c" * 240 + ".csv"],
        ["--out = 'ccc", "shorter file name"],
        id="curve-json-companion-long",
    ),
    pytest.param(["export", "--format", "card", "--out", "afile"], ["--out = 'afile'", "not a directory"], id="export"),
]


@pytest.mark.parametrize(("argv", "fragments"), OUTPUT_CASES)
def test_cli_refuses_an_unwritable_output_before_any_work(
    argv: list[str], fragments: list[str], no_work: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    """Exit 2 and one line naming the flag and the user's own path (not a temporary file), before
    simulating or optimising; nothing existing is replaced, a pipe is not turned into a file."""
    import octo_casadi.optimal_control as ocp

    def must_not_run(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the work started before the output path was checked")

    monkeypatch.setattr(ocp, "minimal_amplitude", must_not_run)
    monkeypatch.setattr(ocp, "amplitude_curve", must_not_run)
    (no_work / "adir").mkdir()
    (no_work / "afile").write_text("keep me")
    os.mkfifo(no_work / "fifo.png")
    (no_work / "s.toml").write_text('[grid]\n"activation.ac_a" = [0.5]\n')
    assert exit_status(argv) == 2
    line = one_error_line(capsys.readouterr().err)
    for text in fragments:
        assert text in line, f"{text!r} not in {line!r}"
    assert ".tmp" not in line
    assert (no_work / "afile").read_text() == "keep me"
    assert stat.S_ISFIFO((no_work / "fifo.png").stat().st_mode)
    assert not (no_work / "new").exists() and list((no_work / "adir").iterdir()) == []


def test_atomic_write_follows_a_link_and_refuses_devices(tmp_path: Path) -> None:
    from octo_casadi.trajectory import atomic_write

    target = tmp_path / "data.txt"
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    atomic_write(link, lambda tmp: Path(tmp).write_text("new"))
    assert link.is_symlink() and target.read_text() == "new"  # the link kept, its target written
    with pytest.raises(OSError, match="not a regular file"):
        atomic_write("/dev/null", lambda tmp: Path(tmp).write_text("x"))
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    with pytest.raises(IsADirectoryError) as info:
        atomic_write(tmp_path, lambda tmp: Path(tmp).write_text("x"))
    assert info.value.filename == str(tmp_path)


# ------------------------------------------------------------------ Ctrl-C while the package is imported
_INTERRUPT_AT_IMPORT_OF = """
import runpy, sys
AT = sys.argv[1]
class Interrupt:
    def find_spec(self, name, path=None, target=None):
        if name == AT:
            raise KeyboardInterrupt  # as Ctrl-C lands while CasADi, SciPy or Matplotlib are imported
sys.meta_path.insert(0, Interrupt())
sys.argv = ["octo-arm", "simulate", "--segments", "4"]
runpy.run_module("octo_casadi.cli", run_name="__main__")
"""


@pytest.mark.parametrize("module", ["casadi", "octo_casadi.export"])
def test_ctrl_c_during_import_is_one_line_and_status_130(module: str, tmp_path: Path) -> None:
    command = [sys.executable, "-c", _INTERRUPT_AT_IMPORT_OF, module]
    proc = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 130, proc.stderr
    assert one_error_line(proc.stderr) == "octo_casadi: interrupted while importing"


def test_the_import_hook_is_gone_once_imported() -> None:
    """A program that imports octo_casadi keeps its own Ctrl-C traceback."""
    from octo_casadi import import_guard

    assert sys.excepthook is not import_guard.hook
