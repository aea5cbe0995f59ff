"""The terminal as the user sees it: the solvers' own messages kept out of it on Ctrl-C.

SUNDIALS and CasADi report an interrupted integration in their own words ("res failed:
KeyboardInterrupt", "At t = 0.238, the residual function failed unrecoverably", the latter
with the time inside the current piece, which contradicts our own message). CasADi writes
these through Python's ``sys.stderr``, so :func:`solver_noise_held` wraps it: lines that look
like a solver's report are held back, and written only if the block ends without Ctrl-C (a
genuine failure keeps them); everything else (progress bars, warnings) passes at once.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO

__all__ = ["SOLVER_NOISE", "output_to_a_closed_pipe_dropped", "solver_noise_held"]

SOLVER_NOISE = re.compile(
    r"^(?!octo-arm).*(\bfailed\b|KeyboardInterrupt|\[(IDAS|CVODES|KINSOL|IDA|CVODE) (ERROR|WARNING)\])"
)
"""Lines of the integrators' own reports (SUNDIALS words them many ways: "res failed: ...", "The residual
function failed unrecoverably", "The linesearch algorithm failed ..."): held back, dropped on Ctrl-C.
Our own lines start with "octo-arm" and always pass."""


class _HoldingStream:
    """A text stream over ``target`` that holds back the solvers' report lines."""

    def __init__(self, target: TextIO) -> None:
        self.target = target
        self.pending = ""
        self.held: list[str] = []

    def write(self, text: str) -> int:
        if "\r" in text and not self.pending:  # a progress bar redrawing itself: pass it on
            self.target.write(text)
            return len(text)
        self.pending += text
        while "\n" in self.pending:
            line, self.pending = self.pending.split("\n", 1)
            if SOLVER_NOISE.search(line.strip()):
                self.held.append(line + "\n")
            else:
                self.target.write(line + "\n")
        if self.pending and "\r" in self.pending:
            self.target.write(self.pending)
            self.pending = ""
        return len(text)

    def flush(self) -> None:
        self.target.flush()

    def __getattr__(self, name: str):
        return getattr(self.target, name)


@contextmanager
def solver_noise_held() -> Iterator[None]:
    """Within the block, hold back the solvers' report lines on ``sys.stderr``: dropped if the
    block ends with Ctrl-C (KeyboardInterrupt) or the solver reported one (a command that caught
    it itself), written at the end otherwise."""
    real = sys.stderr
    stream = _HoldingStream(real)
    sys.stderr = stream
    interrupted = False
    try:
        yield
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        sys.stderr = real
        if not interrupted and not any("KeyboardInterrupt" in line for line in stream.held):
            for line in stream.held:
                real.write(line)
            if stream.pending:
                real.write(stream.pending)


class _PipeSafeStream:
    """A text stream over ``target`` that drops what is written once the reader has gone (``| head``)."""

    def __init__(self, target: TextIO) -> None:
        self.target = target
        self.gone = False

    def _closed(self) -> None:
        self.gone = True
        try:  # the interpreter's last flush of the real stream then finds nothing to complain about
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self.target.fileno())
            os.close(devnull)
        except (OSError, ValueError):
            pass

    def write(self, text: str) -> int:
        if not self.gone:
            try:
                self.target.write(text)
                self.target.flush()  # the reader may leave at any line: find out now, not at exit
            except BrokenPipeError:
                self._closed()
        return len(text)

    def flush(self) -> None:
        if not self.gone:
            try:
                self.target.flush()
            except BrokenPipeError:
                self._closed()

    def __getattr__(self, name: str):
        return getattr(self.target, name)


@contextmanager
def output_to_a_closed_pipe_dropped() -> Iterator[None]:
    """Within the block, a reader of ``sys.stdout`` that leaves early (``octo-arm compare ... | head``)
    costs only the lines it did not read: the command goes on and writes its files (Python would
    raise BrokenPipeError at the next print and lose them). Only the process's own standard output
    is wrapped (not a test's capture)."""
    real = sys.stdout
    if real is None or real is not sys.__stdout__:
        yield
        return
    sys.stdout = _PipeSafeStream(real)
    try:
        yield
    finally:
        sys.stdout = real
