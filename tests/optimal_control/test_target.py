"""optimal_control/target.py: the ReachTarget, validated, and the same problem as the separate arguments."""

from __future__ import annotations

import pytest

import octo_casadi as oc
from octo_casadi.optimal_control import AmplitudeOptions, AmplitudeProblem, ReachTarget
from tests.problems import small_params

N = 4
OPTIONS = oc.SolverOptions(rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize(
    "fields, shown",
    [
        ({"target_time": 0.0}, "ReachTarget.target_time = 0 s is out of range: use a number > 0 and <= 60 s"),
        ({"target_time": 61.0}, "ReachTarget.target_time = 61 s is out of range"),
        ({"target_time": float("nan")}, "ReachTarget.target_time = nan s is out of range"),
        ({"target_time": "0.8"}, "ReachTarget.target_time = '0.8' is not a number"),
        ({"target_time": True}, "ReachTarget.target_time = True is not a number"),
        ({"target_time": 0.8, "ac_t": -1.0}, "ReachTarget.ac_t = -1 s is out of range: use a number > 0 s"),
        ({"target_time": 0.8, "params": oc.WaveParameters()}, "ReachTarget.params = WaveParameters"),
        ({"target_time": 0.8, "wave": small_params(N)}, "ReachTarget.wave = ArmParameters"),
        ({"target_time": 0.8, "free_ac_t": "yes"}, "ReachTarget.free_ac_t = 'yes' is not allowed"),
    ],
)
def test_reach_target_validation_names_field_value_and_range(fields, shown):
    with pytest.raises(oc.ParameterError) as err:
        ReachTarget(**fields)
    assert shown in str(err.value)


def test_reach_target_is_the_problem_the_separate_arguments_describe():
    wave = oc.TravellingWave(profile="bell", beta=3.0)
    target = oc.ReachTarget(0.5, small_params(N), wave, ac_t=0.4, free_ac_t=True)
    assert target.wave == wave.wave and target.travelling_time(AmplitudeOptions()) == 0.4
    assert ReachTarget(0.5).travelling_time(AmplitudeOptions(ac_t_ratio=0.8)) == pytest.approx(0.4)
    new = AmplitudeProblem(target, solver_options=OPTIONS, backend="vm")
    old = AmplitudeProblem(0.5, small_params(N), wave, ac_t=0.4, free_ac_t=True, solver_options=OPTIONS, backend="vm")
    assert new.target == old.target == target
    assert (new.target_time, new.free_ac_t, new.wave) == (old.target_time, old.free_ac_t, old.wave)
    assert new.wave.profile == "bell" and new.wave.ac_t == 0.4 and new.wave.ac_a == 1.0
    assert target.replace(target_time=0.7).target_time == 0.7 and target.target_time == 0.5  # frozen
    with pytest.raises(TypeError, match="ac_t in the ReachTarget"):
        AmplitudeProblem(target, ac_t=0.3)
    with pytest.raises(TypeError, match="twice"):
        ReachTarget.of(0.5, target_time=0.6)
