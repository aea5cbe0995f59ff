"""The local process pool of a sweep: spawn workers that ignore Ctrl-C, a dead worker failing
only its own point, and a new pool for the rest."""

from __future__ import annotations

import multiprocessing
import signal
import threading
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from typing import Any

from tqdm import tqdm

from .worker import run_point

CRASHED = "crashed"
"""Status of a point whose worker process died (or raised) while running it: it is in the summary
with the reason but not recorded as finished, so the next call computes it again."""

POOL_BROKE = (
    "the worker process pool broke while this point ran (a worker process died: killed, e.g. by the "
    "out-of-memory killer, or crashed in native code, or failed to start: a script that runs a sweep must "
    'do so under `if __name__ == "__main__":`); it is not recorded as finished: run the sweep again to '
    "compute it"
)


def run_on_pool(n: int, args: dict[str, tuple], finish, crash) -> None:
    """Run ``args`` (by key) on a process pool of ``n`` workers, at most ``n`` at a time.

    A point whose future raises is passed to ``crash`` with the reason. A worker that dies breaks
    the pool: the points then in flight are passed to ``crash`` and a new pool takes the rest, so a
    dead worker never leaves a point awaited for ever. With at most ``n`` points submitted, those in
    flight are the ones running (or starting), not a queue behind them.
    """
    pending = list(args)
    while pending:
        with WorkerPool(n) as pool:
            flying: dict[Future, str] = {}
            broken = False
            while (pending and not broken) or flying:
                while pending and not broken and len(flying) < n:
                    try:
                        flying[pool.submit(_run_point_args, args[pending[0]])] = pending[0]
                    except BrokenProcessPool:  # a worker died since the last look: this point waits for the next pool
                        broken = True
                    else:
                        pending.pop(0)
                ready, _ = wait(flying, timeout=0.2, return_when=FIRST_COMPLETED)  # short: Ctrl-C stays prompt
                for fut in ready:
                    key = flying.pop(fut)
                    try:
                        finish(fut.result())
                    except BrokenProcessPool:
                        broken = True
                        crash(key, POOL_BROKE)
                    except Exception as exc:  # the point's own error, raised in its worker
                        crash(key, f"its worker raised {type(exc).__name__}: {exc}")


def _start_worker(initializer=None, initargs: tuple = ()) -> None:
    """Initializer of a pool worker: Ctrl-C ignored (the driver handles it), and a thread lock for
    tqdm instead of the process-shared one it would create, a named semaphore that a worker killed
    on Ctrl-C could not unlink (Python's "leaked semaphore" warning at exit); then ``initializer``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    tqdm.set_lock(threading.RLock())
    if initializer is not None:
        initializer(*initargs)


class WorkerPool:
    """A spawn process pool whose workers ignore Ctrl-C from their first instruction on, and are
    killed when the block is left by an exception (Ctrl-C), so an interrupted sweep stops at once.
    ``initializer(*initargs)`` runs in each worker after that (e.g. to receive a progress queue).

    The initializer alone leaves a window: a Ctrl-C to the process group while a worker is still
    starting (importing) ends it with a traceback. The pool starts its workers in ``submit``, so
    the driver blocks SIGINT there: a worker inherits the blocked signal across the exec and holds
    any Ctrl-C pending until its initializer ignores it, while the driver receives its own as soon
    as ``submit`` returns (blocked, not ignored: a Ctrl-C in that instant is not lost). Where
    signals cannot be blocked (not POSIX), the driver ignores SIGINT in ``submit`` instead.
    """

    def __init__(self, n: int, initializer=None, initargs: tuple = ()) -> None:
        self._before = {p.pid for p in multiprocessing.active_children()}
        self._executor = ProcessPoolExecutor(
            n, mp_context=get_context("spawn"), initializer=_start_worker, initargs=(initializer, initargs)
        )

    def __enter__(self) -> WorkerPool:
        return self

    def submit(self, fn, *args) -> Future:
        if threading.current_thread() is not threading.main_thread():
            return self._executor.submit(fn, *args)
        if hasattr(signal, "pthread_sigmask"):
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                return self._executor.submit(fn, *args)
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            return self._executor.submit(fn, *args)
        finally:
            # None: a handler installed from C, which Python cannot reinstall; the default is the nearest
            signal.signal(signal.SIGINT, previous if previous is not None else signal.default_int_handler)

    def __exit__(self, kind, exc, tb) -> None:
        if kind is not None:
            for child in multiprocessing.active_children():  # this pool's workers: started after it
                if child.pid not in self._before:
                    child.kill()
        self._executor.shutdown(wait=True, cancel_futures=True)


def _run_point_args(args: tuple) -> dict[str, Any]:
    return run_point(*args)
