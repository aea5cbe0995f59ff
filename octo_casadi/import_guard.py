"""Ctrl-C while octo_casadi is being imported (CasADi, SciPy and Matplotlib take seconds).

An interrupt that escapes the import would end the program with a traceback through the import
machinery, before the command line's own handling (``octo_casadi.cli.run_guarded``) exists.
Imported first by the package, this module installs an exception hook that turns exactly that
into one line and exit status 130; :func:`done` removes it once the package is imported, so it
never touches an interrupt of the program that imported octo_casadi.
"""

from __future__ import annotations

import os
import sys

_previous = sys.excepthook


def hook(kind, value, tb) -> None:
    if issubclass(kind, KeyboardInterrupt):
        sys.stderr.write("octo_casadi: interrupted while importing\n")
        sys.stderr.flush()
        os._exit(130)  # as a shell reports Ctrl-C; nothing was written yet
    _previous(kind, value, tb)


sys.excepthook = hook


def done() -> None:
    """Remove the hook (the package is imported)."""
    if sys.excepthook is hook:
        sys.excepthook = _previous
