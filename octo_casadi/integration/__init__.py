"""Integration: from a formulation's equations to a Trajectory on the output grid.

* :mod:`.ordering`: the order in which the integrator sees the state;
* :mod:`.interrupt`: Ctrl-C during long runs (the finished work is kept);
* :mod:`.diagnostics`: impossible states (non-finite numbers, folded compartments) in a run.
"""
