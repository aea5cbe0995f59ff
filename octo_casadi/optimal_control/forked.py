"""A second process for independent CasADi evaluations: a forked copy that evaluates its share.

CasADi's ``map(P, 'thread', 2)`` ran its evaluations one after the other here (CasADi 3.8.2 on
the project's 2-core machine: the wall time of 8 chained-interval gradients was that of a serial
map, with the CPU time equal to it) and, with two threads, made single shooting's Hessian depend on
their timing (up to 1e-3 relative, measured). A forked process, which holds its own copy of the
built Functions (copy-on-write; nothing is serialised), evaluates half of the columns while this
process evaluates the other half, each serially, so the result does not depend on the timing.

:class:`ForkedColumns` is used by :class:`~.shooting_hessian.SingleShootingHessian`; where
``fork`` is not available (Windows, macOS's default), or the helper cannot be started, every
column is evaluated here.
"""

from __future__ import annotations

import multiprocessing
import signal
import weakref
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["ForkedColumns"]


def _serve(conn: Any, fn: ca.Function) -> None:
    """The helper's loop: (P, args) -> fn mapped serially over P columns; None or EOF ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    maps: dict[int, ca.Function] = {}
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            break
        if msg is None:
            break
        P, args = msg
        try:
            if P not in maps:
                maps[P] = fn.map(P)
            conn.send(("ok", np.asarray(maps[P](*args))))
        except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
    conn.close()


def _stop(conn: Any, proc: Any) -> None:
    try:
        conn.send(None)
        conn.close()
    except (OSError, ValueError):
        pass
    proc.join(timeout=5)
    if proc.is_alive():
        proc.terminate()
        proc.join(timeout=5)


class ForkedColumns:
    """``fn`` (inputs with P columns each, one evaluation per column; outputs likewise) evaluated
    over P columns, the last ``share`` of them in a forked helper process at the same time.

    ``evaluate(P, args, share)``: args are ``fn``'s inputs for all P columns; the helper takes the
    last ``share`` columns of every input (``widths_in[i]``: the width of one column of input i;
    ``width_out``: of the output's).
    ``close()`` ends the helper (also when this object is collected).
    """

    def __init__(self, fn: ca.Function, widths_in: list[int], width_out: int, helper: bool = True) -> None:
        self.fn, self.widths_in, self.width_out = fn, widths_in, width_out
        self._maps: dict[int, ca.Function] = {}
        self._conn = self._proc = None
        self.helper_started = False
        if helper and "fork" in multiprocessing.get_all_start_methods():
            try:
                ctx = multiprocessing.get_context("fork")
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_serve, args=(child, fn), daemon=True)
                proc.start()
                child.close()
                self._conn, self._proc = parent, proc
                self.helper_started = True
                self._finalizer = weakref.finalize(self, _stop, parent, proc)
            except OSError:
                self._conn = self._proc = None

    @property
    def parallel(self) -> bool:
        """Whether the helper process is running (else every column is evaluated here)."""
        return self._conn is not None

    def _local(self, P: int) -> ca.Function:
        if P not in self._maps:
            self._maps[P] = self.fn.map(P)
        return self._maps[P]

    def evaluate(self, P: int, args: list[np.ndarray], share: int) -> np.ndarray:
        """All P columns' outputs (rows, P * width_out), the last ``share`` columns by the helper."""
        if self._conn is None or share <= 0 or share >= P:
            return np.asarray(self._local(P)(*args))
        mine = P - share
        here = [a[:, : mine * w] for a, w in zip(args, self.widths_in, strict=True)]
        there = [np.ascontiguousarray(a[:, mine * w :]) for a, w in zip(args, self.widths_in, strict=True)]
        try:
            self._conn.send((share, there))
        except (OSError, ValueError):  # the helper is gone: every column here
            self.close()
            return np.asarray(self._local(P)(*args))
        ours = np.asarray(self._local(mine)(*here))
        try:
            status, theirs = self._conn.recv()
        except (EOFError, OSError):
            self.close()
            theirs_fn = self._local(share)
            status, theirs = "ok", np.asarray(theirs_fn(*there))
        if status != "ok":
            raise RuntimeError(f"the forked evaluation failed: {theirs}")
        return np.hstack([ours, theirs])

    def close(self) -> None:
        """End the helper process (idempotent)."""
        if self._conn is not None:
            self._finalizer()
            self._conn = self._proc = None
