"""Fields and validation: :func:`param` records a parameter's unit, source and allowed range,
:class:`Validated` checks every field of a parameter group against them when it is built, and
:class:`ParameterError` is what a bad value raises, naming the parameter, its value, its unit
and what is allowed."""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import field
from typing import Any, ClassVar

__all__ = ["LARGEST_INTEGER", "ParameterError", "Validated", "check_field", "check_optional_types", "param"]


class ParameterError(ValueError):
    """A parameter has a value outside its allowed range or of the wrong type."""


def check_optional_types(where: str, *checks: tuple[str, Any, type]) -> None:
    """Raise :class:`ParameterError` for the first (name, value, type) whose value is neither None nor of that type."""
    for name, value, kind in checks:
        if value is not None and not isinstance(value, kind):
            raise ParameterError(f"{where}: {name} = {value!r} is not allowed: use a {kind.__name__} (or None)")


def param(
    default: Any,
    unit: str,
    source: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    choices: tuple[Any, ...] | None = None,
    integer: bool = False,
    optional: bool = False,
) -> Any:
    """A dataclass field with unit, source and allowed range recorded in its metadata."""
    meta = {
        "unit": unit,
        "source": source,
        "low": low,
        "high": high,
        "low_open": low_open,
        "high_open": high_open,
        "choices": choices,
        "integer": integer,
        "optional": optional,
    }
    return field(default=default, metadata=meta)


def _allowed(meta: dict[str, Any]) -> str:
    if meta["choices"] is not None:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta["low"], meta["high"]
    kind = "an integer" if meta["integer"] else "a number"
    parts = []
    if lo is not None:
        parts.append(("> " if meta["low_open"] else ">= ") + f"{lo:g}")
    if hi is not None:
        parts.append(("< " if meta["high_open"] else "<= ") + f"{hi:g}")
    text = kind + (" " + " and ".join(parts) if parts else "")
    if meta["optional"]:
        text += " (or None, the default: in a config file, leave the key out)"
    return text


LARGEST_INTEGER = 2**31 - 1
"""The largest integer any parameter takes (a C int: CasADi's integrator options are ints)."""


def check_field(owner: str, name: str, value: Any, meta: dict[str, Any]) -> Any:
    """Validate one field and return its normalised value."""
    label = f"{owner}.{name}"
    unit = f" {meta['unit']}" if meta["unit"] not in ("", "-", "1") else ""
    if value is None and meta["optional"]:
        return None
    if meta["choices"] is not None:
        if value not in meta["choices"]:
            raise ParameterError(f"{label} = {value!r} is not allowed: use {_allowed(meta)}")
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{label} = {value!r} is not a number: use {_allowed(meta)}")
    if isinstance(value, numbers.Integral) and abs(int(value)) > LARGEST_INTEGER:
        # beyond a C int (what CasADi's options take), and float() of hundreds of digits overflows
        shown = f"{int(value)}" if abs(int(value)) < 10**30 else f"an integer of {len(str(abs(int(value))))} digits"
        cap = "" if meta["high"] is not None and meta["high"] <= LARGEST_INTEGER else f" (at most {LARGEST_INTEGER})"
        raise ParameterError(f"{label} = {shown} is out of range: use {_allowed(meta)}{cap}")
    if not math.isfinite(value):  # before int(): int(inf) and int(nan) raise their own errors
        raise ParameterError(f"{label} = {value!r} is not finite: use {_allowed(meta)}{unit}")
    if meta["integer"]:
        if float(value) != int(value):
            raise ParameterError(f"{label} = {value!r} is not an integer: use {_allowed(meta)}")
        value = int(value)
        if abs(value) > LARGEST_INTEGER:  # a float such as 1e300 that is a whole number
            raise ParameterError(
                f"{label} = {value:g} is out of range: use {_allowed(meta)} (at most {LARGEST_INTEGER})"
            )
    else:
        value = float(value)
    lo, hi = meta["low"], meta["high"]
    bad = (lo is not None and (value < lo or (meta["low_open"] and value == lo))) or (
        hi is not None and (value > hi or (meta["high_open"] and value == hi))
    )
    if bad:
        raise ParameterError(f"{label} = {value:g}{unit} is out of range: use {_allowed(meta)}{unit}")
    return value


class Validated:
    """Mixin: validate and normalise every field from its metadata after construction."""

    error_name: ClassVar[str | None] = None
    """The name errors give this group (default: the class name)."""

    def __post_init__(self) -> None:
        owner = self.error_name or type(self).__name__
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if "unit" not in f.metadata:
                group, value = f.default_factory, getattr(self, f.name)  # a nested parameter group
                if dataclasses.is_dataclass(group) and not isinstance(value, group):
                    raise ParameterError(
                        f"{owner}.{f.name} = {value!r} is not allowed: use a {group.__name__} "
                        "(parameters_from_dict builds one from a dict)"
                    )
                continue
            value = check_field(owner, f.name, getattr(self, f.name), dict(f.metadata))
            object.__setattr__(self, f.name, value)
        self._check_relations()

    def _check_relations(self) -> None:
        """Checks that involve more than one field (overridden where needed)."""

    def replace(self, **changes: Any):
        """A copy with some fields changed (validated again)."""
        names = sorted(f.name for f in dataclasses.fields(self))  # type: ignore[arg-type]
        unknown = sorted(set(changes) - set(names))
        if unknown:
            raise ParameterError(
                f"{self.error_name or type(self).__name__}: unknown parameter(s) {', '.join(unknown)}; "
                f"allowed: {', '.join(names)}"
            )
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]
