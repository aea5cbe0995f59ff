"""Physical constants and shared definitions, kept in one place.

Only quantities that are not properties of the arm or of its surroundings live here;
everything a user may want to vary is a field of a parameter dataclass
(:mod:`octo_casadi.parameters`).
"""

from __future__ import annotations

STANDARD_GRAVITY = 9.81
"""Gravitational acceleration at the Earth's surface [m/s^2] (paper Eq. 2 uses g)."""

DEFAULT_STRAIGHTNESS_THRESHOLD = 0.95
"""Straightness above which the arm counts as extended (our choice, used by the reach metrics and the
optimal-control problems)."""

PLOT_KINDS = ("snapshots", "bend-path", "velocity", "activation", "muscle-lengths")
"""The figures of one run by name (:func:`octo_casadi.plotting.plot_kind`, ``octo-arm plot --kind``);
here, not in the plotting package, so that the command line knows them without importing matplotlib."""
