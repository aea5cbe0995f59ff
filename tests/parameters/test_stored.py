"""Parameters to and from plain data (octo_casadi.parameters.stored): dict round trips, every field's
unit and source, the generated parameter table."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from octo_casadi.parameters import (
    ArmParameters,
    GeometryParameters,
    SolverOptions,
    WaveParameters,
    describe_parameters,
    parameters_from_dict,
)

ROOT = Path(__file__).resolve().parents[2]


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


def test_parameter_table_is_current() -> None:
    """The parameter table (docs/parameters.md) is generated from the dataclasses; it must not drift from them."""
    import runpy

    table = runpy.run_path(str(ROOT / "scripts" / "parameter_table.py"))["markdown_table"]()
    assert table in (ROOT / "docs" / "parameters.md").read_text()
