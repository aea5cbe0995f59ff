"""The benchmark behind docs/performance.md, one module per section of that document; its command
is ``python scripts/benchmark.py`` (see there).

common (the machine, the arms, the error against a reference, the RK23 baseline, the JSON),
runner (the full run and the timed simulations the sections share), markdown (the document),
and the sections: targets, standard (Standard reach), matched (At matched accuracy),
resolution (Cost against arm resolution, with paper_method for ``--baseline-segments`` and
instructions for ``--instructions``), process (``--process``), compile_time (``--compile``),
levers (What each choice buys), steps (Where the steps go), shear (Opt-in: shear viscosity),
hand_written (the hand-written sections, on ``octo-arm animate`` and the startup work, kept when
the document is rewritten).
"""
