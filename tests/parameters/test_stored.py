"""Parameter dataclasses: paper defaults, validation messages, dict round trips, provenance."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from octo_casadi.parameters import (
    ArmParameters,
    GeometryParameters,
    ParameterError,
    SolverOptions,
    WaveParameters,
    describe_parameters,
    parameters_from_dict,
)

ROOT = Path(__file__).resolve().parents[2]


def test_paper_defaults() -> None:
    """The defaults are the values of Y05 (part I)."""
    p = ArmParameters()
    assert (p.geometry.length, p.geometry.base_width, p.geometry.tip_width) == (0.240, 0.015, 0.001)
    assert p.geometry.n_segments == 20
    assert (p.geometry.arm_density, p.environment.water_density) == (1042.0, 1022.0)
    assert p.muscle.nonlinear.max_stress == 8.0e4
    assert p.muscle.relaxed_length_ratio == 0.8
    assert p.muscle.nonlinear.max_shortening_velocity == 10.0
    assert (p.muscle.linear.passive_stiffness, p.muscle.linear.active_stiffness) == (2000.0, 1.32e5)
    assert (p.muscle.linear.damping, p.muscle.linear.rest_length_ratio) == (9.0, 0.4)
    assert (p.drag.c_per, p.drag.c_tan) == (1.013, 0.0256)
    w = WaveParameters()
    assert (w.ac_a, w.ac_t, w.i0) == (0.625, 1.0, 1.0)
    assert w.termination_length == 0.4  # Fig. 8F: the amplitude falls to zero over about 0.4 of the arm
    assert p.environment.gravity == 9.81  # Y05 Eq. 2: the weight in water of each mass [m/s^2]


def test_frozen_and_replace_revalidates() -> None:
    g = GeometryParameters()
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.length = 1.0  # type: ignore[misc]
    assert g.replace(n_segments=7).n_segments == 7
    with pytest.raises(ParameterError):
        g.replace(n_segments=0)


def test_integer_valued_float_is_normalised() -> None:
    assert isinstance(GeometryParameters(n_segments=8.0).n_segments, int)


def test_dict_round_trip() -> None:
    """A parameter set survives asdict/parameters_from_dict (bad dicts: tests/test_bad_input.py)."""
    p = ArmParameters().replace(geometry=GeometryParameters(n_segments=9))
    again = parameters_from_dict(ArmParameters, dataclasses.asdict(p))
    assert again == p


def test_every_field_has_unit_and_source() -> None:
    """Provenance is part of the parameter: no field without a unit and a source."""
    rows = describe_parameters(ArmParameters()) + describe_parameters(WaveParameters())
    rows += describe_parameters(SolverOptions())
    assert len(rows) > 40
    for row in rows:
        assert row["unit"], row["name"]
        assert len(row["source"]) > 3, row["name"]


def test_curl_angle_range() -> None:
    from octo_casadi.parameters import InitialShapeParameters

    assert InitialShapeParameters(curl_angle=-math.pi).curl_angle == -math.pi
    with pytest.raises(ParameterError, match="curl_angle"):
        InitialShapeParameters(curl_angle=10.0)


def test_parameter_table_is_current() -> None:
    """The parameter table (docs/parameters.md) is generated from the dataclasses; it must not drift from them."""
    import runpy

    table = runpy.run_path(str(ROOT / "scripts" / "parameter_table.py"))["markdown_table"]()
    assert table in (ROOT / "docs" / "parameters.md").read_text()


def test_every_parameter_name_is_imported_from_the_package() -> None:
    """octo_casadi.parameters is a package of small modules; every name it had as one module is still
    importable from it, and each class has one home (the optimal-control package re-exports the same object)."""
    import octo_casadi
    import octo_casadi.optimal_control
    import octo_casadi.parameters as parameters

    for name in (
        "ADDED_LATER LARGEST_INTEGER MAX_OUTPUT_TIMES AmplitudeOptions ArmParameters ConstraintParameters "
        "DragParameters EnvironmentParameters GeometryParameters InitialShapeParameters LinearMuscleParameters "
        "MuscleParameters NonlinearMuscleParameters ParameterError PerturbationParameters SolverOptions "
        "WaveParameters check_optional_types describe_parameters param parameters_from_dict with_added_later"
    ).split():
        assert name in parameters.__all__ and getattr(parameters, name) is not None, name
    assert octo_casadi.optimal_control.AmplitudeOptions is parameters.AmplitudeOptions
    assert octo_casadi.AmplitudeOptions is parameters.AmplitudeOptions
    assert parameters.AmplitudeOptions.__module__ == "octo_casadi.parameters.options"
    for path in (ROOT / "octo_casadi" / "parameters").glob("*.py"):
        assert len(path.read_text().splitlines()) < 400, path.name
