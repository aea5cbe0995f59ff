"""The guard around every command: exit codes, and what the user sees when a command stops.

Errors in the input print one line naming the parameter and exit with status 2; a solver
failure prints its diagnosis and exits with status 1. Ctrl-C keeps what is finished and exits
with status 130; SIGTERM does the same with status 143. Scripts wrap their ``main`` in
:func:`run_guarded` to behave the same way.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

from ..analysis import AnalysisError
from ..codegen import CompilerError
from ..integration.interrupt import terminate_as_interrupt, terminated
from ..optimal_control.curve import CurveFileError
from ..parameters import ParameterError
from ..trajectory import TrajectoryFileError

__all__ = [
    "EXIT_INPUT_ERROR",
    "EXIT_INTERRUPTED",
    "EXIT_SOLVER_FAILURE",
    "EXIT_TERMINATED",
    "INPUT_ERRORS",
    "interrupted_status",
    "run_guarded",
]

EXIT_INPUT_ERROR = 2
EXIT_SOLVER_FAILURE = 1
EXIT_INTERRUPTED = 130
"""Ctrl-C, as a shell reports a process killed by SIGINT."""
EXIT_TERMINATED = 143
"""SIGTERM (handled as Ctrl-C is: finished work kept), as a shell reports a process killed by it."""

INPUT_ERRORS = (ParameterError, TrajectoryFileError, CompilerError, AnalysisError, CurveFileError)
"""Errors in what the user gave: one line on stderr and status 2, no traceback."""


def run_guarded(prog: str, body: Callable[[], object]) -> int:
    """Run ``body`` (a command, or a script's main) and return its exit status.

    Input errors (:data:`INPUT_ERRORS` and OSError, e.g. an unwritable output) print one line
    prefixed with ``prog`` and return 2; Ctrl-C prints the interrupt's message (what was kept
    and how to resume, when the code that stopped says so) and returns 130. Any other
    exception is a bug and keeps its traceback. Anything but an int from ``body`` means success.
    With the environment variable ``OCTO_CASADI_TRACEBACK=1`` every error keeps its traceback
    (for a bug that surfaces as an input error, e.g. inside a script).
    """
    with terminate_as_interrupt():  # SIGTERM stops as Ctrl-C does (status 143)
        return _run_guarded(prog, body)


def interrupted_status() -> int:
    """130 after Ctrl-C, 143 after SIGTERM (as a shell reports a process killed by either)."""
    return EXIT_TERMINATED if terminated() else EXIT_INTERRUPTED


def _run_guarded(prog: str, body: Callable[[], object]) -> int:
    if os.environ.get("OCTO_CASADI_TRACEBACK") == "1":
        status = body()
        return status if isinstance(status, int) else 0
    try:
        status = body()
    except INPUT_ERRORS as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT_ERROR
    except OSError as exc:
        print(f"{prog}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return EXIT_INPUT_ERROR
    except KeyboardInterrupt as exc:
        how = "interrupted (SIGTERM)" if terminated() else "interrupted"
        print(f"{prog}: {how}" + (f": {exc}" if str(exc) else ""), file=sys.stderr)
        return interrupted_status()
    return status if isinstance(status, int) else 0
