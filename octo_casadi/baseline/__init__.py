"""Independent numeric re-implementations of the arm model (test oracles, benchmark baselines).

:mod:`octo_casadi.baseline.numpy_model` writes the equations of ``docs/model.md`` again in
plain, vectorized NumPy, without any of the symbolic physics of :mod:`octo_casadi.model` or
:mod:`octo_casadi.formulation`; it shares only the numeric inputs (the parameter dataclasses,
:func:`octo_casadi.geometry.build_geometry` and :func:`octo_casadi.geometry.initial_points`).
"""

from __future__ import annotations

from .numpy_model import NumpyArm, segment_activation, wave_activation

__all__ = ["NumpyArm", "segment_activation", "wave_activation"]
