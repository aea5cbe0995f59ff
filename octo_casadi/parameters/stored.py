"""Parameters to and from plain data: building groups from the tables of a configuration or a
result file, :data:`ADDED_LATER` for files written before a parameter existed, and the flat
rows of tables and model cards."""

from __future__ import annotations

import copy
import dataclasses
from typing import Any, TypeVar

from .fields import ParameterError

__all__ = ["ADDED_LATER", "describe_parameters", "parameters_from_dict", "with_added_later"]


_T = TypeVar("_T")


ADDED_LATER: dict[str, Any] = {
    "drag.radius": "current",
    "solver.state_order": "model",
    "solver.restart_every": 0.0,
    "geometry.rest_shape": "straight",
    "geometry.mass_area": "relaxed",
    "muscle.nonlinear.active_curve": "quartic",
    "muscle.nonlinear.active_gaussian_width": 0.3,
    "muscle.nonlinear.passive_curve": "cubic",
    "muscle.nonlinear.passive_exponential_shape": 4.0,
    "muscle.nonlinear.passive_toe_fraction": 0.5,
    "muscle.nonlinear.passive_scale": 1.0,
    "drag.added_mass": "none",
}
"""Parameters added after result files were first written, each with the value that reproduces
what files written before it computed: a stored configuration without the key means that value
(which may differ from today's default, as for the state order)."""


def with_added_later(sections: dict[str, Any]) -> dict[str, Any]:
    """A copy of a stored configuration (a mapping of sections such as 'drag' or 'solver' to their
    parameters) in which every :data:`ADDED_LATER` key it lacks holds its earlier value."""
    out = copy.deepcopy(dict(sections))
    for dotted, value in ADDED_LATER.items():
        *path, key = dotted.split(".")  # a section, or a nested table such as muscle.nonlinear
        table: Any = out
        for name in path:
            table = table.get(name) if isinstance(table, dict) else None
        if isinstance(table, dict):
            table.setdefault(key, value)
    return out


def parameters_from_dict(cls: type[_T], data: dict[str, Any] | None, where: str = "") -> _T:
    """Build a (nested) parameter dataclass from a plain dict, rejecting unknown keys.

    Parameters
    ----------
    cls : the dataclass type, e.g. :class:`ArmParameters`.
    data : mapping of field names to values; nested dataclasses take nested mappings.
    where : dotted name of this table in error messages (e.g. 'geometry'); nested tables
        extend it ('muscle.linear').
    """
    if data is not None and not isinstance(data, dict):
        raise ParameterError(f"{where or cls.__name__} must be a table of parameters, got {data!r}")
    data = dict(data or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    prefix = where or cls.__name__
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ParameterError(
            f"{prefix}: unknown parameter(s) {', '.join(unknown)}; allowed: {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        ftype = fields[name].default_factory  # nested dataclasses use default_factory
        if dataclasses.is_dataclass(ftype):
            if not isinstance(value, dict):
                raise ParameterError(f"{prefix}.{name} must be a table of parameters, got {value!r}")
            kwargs[name] = parameters_from_dict(ftype, value, f"{where}.{name}" if where else name)  # type: ignore[arg-type]
        else:
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except TypeError as exc:  # wrong kind of value for a nested field
        raise ParameterError(f"{prefix}: {exc}") from None


def describe_parameters(obj: Any, prefix: str = "") -> list[dict[str, Any]]:
    """Flatten a parameter dataclass into rows (name, value, unit, source) for tables and cards."""
    rows: list[dict[str, Any]] = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            rows.extend(describe_parameters(value, name + "."))
        else:
            rows.append(
                {
                    "name": name,
                    "value": value,
                    "unit": f.metadata.get("unit", ""),
                    "source": f.metadata.get("source", ""),
                }
            )
    return rows
