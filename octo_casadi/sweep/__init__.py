"""Parameter sweeps: many simulations, in parallel, resumable, with a summary table.

A sweep is a base run configuration plus a list of points, each a set of overrides with
dotted names (``"activation.ac_t"``, ``"drag.c_per"``, ``"muscle.longitudinal_to_transverse"``,
``"solver.rtol"``, ...). Points come from a grid (the Cartesian product of value lists) and/or
an explicit list. Each point runs once: its summary (``runs/<key>.json``) and, if asked, its
trajectory (``runs/<key>.npz``) are written atomically the moment it finishes, so an
interrupted sweep loses nothing and the next call resumes with the points not yet done. The
summary of all points goes to ``summary.csv``. ``<key>`` hashes the point's whole resolved
configuration (base and overrides), so a run is only ever taken for a point with exactly its
parameters; a sweep holds an exclusive lock on its output directory while it runs
(``.sweep.lock``), so two sweeps never write into one directory at once.

Workers reuse one built :class:`~octo_casadi.simulate.Simulator` for every point that shares
the arm, the command's structure and the solver options (e.g. a sweep over ac_a and ac_t
builds one integrator per worker). Points run on the compiled model when it is cached and
otherwise on CasADi's virtual machine while it compiles in the background (backend 'auto',
:attr:`SweepSpec.backend`); the backend is an execution choice like the worker count, not part
of a point's identity: it changes results only by the integrator's rounding, and a sweep
directory resumes whichever backend its runs used. Points run on a local process pool (all cores by
default) or on a Dask cluster (``client=`` a ``dask.distributed.Client`` or a scheduler
address; needs the ``dask`` extra).

Sweep file (TOML)::

    [base.geometry]          # any table of a run config, under [base]
    n_segments = 20
    [base.solver]
    duration = 1.5

    [grid]                   # Cartesian product
    "activation.ac_t" = [0.6, 0.8, 1.0]
    "activation.ac_a" = [0.5, 0.625]

    [[points]]               # and/or explicit points
    "drag.c_tan" = 0.0

    [output]
    dir = "sweep_out"
    save_trajectories = true

The package: :mod:`~octo_casadi.sweep.spec` (points, sweep files, the result),
:mod:`~octo_casadi.sweep.keys` (run keys), :mod:`~octo_casadi.sweep.directory` (the output
directory: lock, manifest, finished runs, summary.csv), :mod:`~octo_casadi.sweep.worker` (one
point in a worker), :mod:`~octo_casadi.sweep.pool` (the local process pool) and
:mod:`~octo_casadi.sweep.run` (run_sweep).
"""

from __future__ import annotations

from .directory import KEYS_WITH_BACKEND, LOCK_NAME, MANIFEST_KEYS
from .keys import run_key
from .pool import CRASHED, POOL_BROKE
from .run import SCHEDULER_TIMEOUT, run_sweep
from .spec import (
    MAX_POINTS,
    SUMMARY_FIELDS,
    SWEEP_SECTIONS,
    SweepPoint,
    SweepResult,
    SweepSpec,
    apply_overrides,
    grid_points,
    load_sweep,
    rows_as_array,
)
from .worker import run_point, summarize

__all__ = [
    "SweepPoint",
    "SweepSpec",
    "SweepResult",
    "apply_overrides",
    "load_sweep",
    "run_key",
    "run_sweep",
    "summarize",
    "CRASHED",
    "KEYS_WITH_BACKEND",
    "LOCK_NAME",
    "MANIFEST_KEYS",
    "MAX_POINTS",
    "POOL_BROKE",
    "SCHEDULER_TIMEOUT",
    "SUMMARY_FIELDS",
    "SWEEP_SECTIONS",
    "grid_points",
    "rows_as_array",
    "run_point",
]
