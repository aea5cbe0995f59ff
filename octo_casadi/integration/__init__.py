"""Integration: from a formulation's equations to a Trajectory on the output grid.

* :mod:`.options`: the SUNDIALS options (the perturbation step rule included), the linear
  solver, the output times and the integration grid, the pieces of a run, the statistics'
  names and the advice after a failure;
* :mod:`.engine`: :class:`~.engine.GridIntegrator`, the one integrator over a grid that runs,
  runs in pieces, recovers, fails with advice and assembles the Trajectory (used by
  ``Simulator`` and the export loader);
* :mod:`.ordering`: the order in which the integrator sees the state;
* :mod:`.interrupt`: Ctrl-C during long runs (the finished work is kept);
* :mod:`.diagnostics`: impossible states (non-finite numbers, folded compartments) in a run.
"""
