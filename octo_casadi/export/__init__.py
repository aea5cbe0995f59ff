"""Export the symbolic model: serialized CasADi functions, generated C and a model card.

:func:`export_model` writes, for one parameter set and one kind of activation command, a
directory others can use without octo_casadi (see docs/export.md)::

    model_card.json                     layout, units, parameters with sources, versions, hashes
    casadi/<prefix>_<function>.casadi   each function, for casadi.Function.load (Python, C++, MATLAB)
    casadi/<prefix>_integrator.casadi   the configured integrator octo_casadi.simulate uses
    c/<prefix>_dae.c, .h                the DAE right-hand side and its Jacobian (plain C, libm only)
    c/<prefix>_ode.c, .h                the eliminated-pressure ODE and its Jacobian
    c/<prefix>_functions.c, .h          every other function
    c/Makefile                          gcc -O2 -shared -fPIC, or -c for static objects

The functions (their inputs, outputs and units are listed in :data:`FUNCTION_DOCS` and in
the card):

* ``dae`` and ``ode``: the index-1 DAE (pressures as algebraic states z, for IDAS) and the
  ODE with the pressures eliminated (for CVODES), both in CasADi's integrator signature
  (t, x, z, p, u) -> (ode, alg, quad, zero), as :func:`octo_casadi.codegen.dynamics_function`;
* ``pressure``, ``acceleration``, ``activation``: (t, x, p, u) or (t, p, u) functions of the
  formulation, for the exported command;
* ``constraint`` (s(q), s(q) - s_c and G = ds/dq), ``points``, ``forces``, ``drag``,
  ``muscles``, ``energy``: functions of (q, v, a) of the arm alone, for any activation;
* ``external``: the external perturbation f_ext(t, q, v) of ``params.perturbation`` (zero
  without one), which ``dae`` and ``ode`` add to the applied force.

:func:`load_exported` rebuilds a simulator from such a directory (the ``.casadi`` files, or the
listed C compiled on demand into the cache; only files the card lists with their sha256 are
used) whose trajectories match :func:`octo_casadi.simulate`: it runs on the same integration
engine. :func:`export_from_cli` is what ``octo-arm export`` calls.

The package: :mod:`.functions` (the exported functions and :data:`FUNCTION_DOCS`), :mod:`.card`
(building, reading and checking the model card), :mod:`.ccode` (the generated C, its Makefile,
compiling), :mod:`.writer` (:func:`export_model`), :mod:`.loader` (:class:`ExportedSimulator`).
"""

from __future__ import annotations

from .card import CARD_FORMAT as CARD_FORMAT
from .card import CARD_NAME
from .card import CARD_VERSION as CARD_VERSION
from .ccode import DEFAULT_C_FLAGS as DEFAULT_C_FLAGS
from .ccode import compile_c_source
from .functions import C_LIBRARIES as C_LIBRARIES
from .functions import FUNCTION_DOCS
from .functions import build_export_functions as build_export_functions
from .functions import function_hash as function_hash
from .loader import ExportedSimulator, load_exported
from .writer import EXPORT_FORMATS, ExportResult, export_from_cli, export_model
from .writer import export as export

__all__ = [
    "CARD_NAME",
    "EXPORT_FORMATS",
    "FUNCTION_DOCS",
    "ExportResult",
    "ExportedSimulator",
    "compile_c_source",
    "export_from_cli",
    "export_model",
    "load_exported",
]
