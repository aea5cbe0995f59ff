"""Fields and validation (octo_casadi.parameters.fields): frozen groups, replace() validates again,
integers given as floats."""

from __future__ import annotations

import dataclasses

import pytest

from octo_casadi.parameters import (
    GeometryParameters,
    ParameterError,
)


def test_frozen_and_replace_revalidates() -> None:
    g = GeometryParameters()
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.length = 1.0  # type: ignore[misc]
    assert g.replace(n_segments=7).n_segments == 7
    with pytest.raises(ParameterError):
        g.replace(n_segments=0)


def test_integer_valued_float_is_normalised() -> None:
    assert isinstance(GeometryParameters(n_segments=8.0).n_segments, int)
