"""Progress for long work that reports nothing by itself: a compiler run, IPOPT's iterations.

Both are shown as tqdm bars on stderr, refreshed by a thread every half second so that the
elapsed time keeps moving even while one step (a compile, one IPOPT iteration with its
sensitivity runs) takes long. As tqdm does by default, no bar is drawn when stderr is not a
terminal (a log file, a pipe); callers print a line saying what starts instead.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator, Sized

from tqdm import tqdm

__all__ = ["ipopt_iterations", "ticking"]

REFRESH = 0.5
"""Seconds between redraws of a bar."""


@contextlib.contextmanager
def _refreshed(bar: tqdm, update: Callable[[], None]) -> Iterator[tqdm]:
    stop = threading.Event()

    def loop() -> None:
        while not stop.wait(REFRESH):
            update()
            bar.refresh()

    thread = threading.Thread(target=loop, name="octo_casadi-progress", daemon=True)
    thread.start()
    try:
        yield bar
    finally:
        stop.set()
        thread.join()
        update()
        bar.close()


@contextlib.contextmanager
def ticking(desc: str, expected: float, *, disable: bool | None = None) -> Iterator[tqdm]:
    """A bar of seconds against an estimate ``expected`` [s] (it stops short of full until done)."""
    start = time.perf_counter()
    total = max(float(expected), 1.0)
    bar = tqdm(total=round(total, 1), desc=desc, unit="s", disable=disable, leave=False, bar_format=_SECONDS)

    def update() -> None:
        bar.n = round(min(time.perf_counter() - start, 0.99 * total), 1)

    with _refreshed(bar, update):
        yield bar


_SECONDS = "{desc}: {n:.0f} of about {total:.0f} s |{bar}| {elapsed}"


@contextlib.contextmanager
def ipopt_iterations(
    iterates: Sized,
    desc: str,
    max_iter: int,
    *,
    disable: bool | None = None,
    objective: Callable[[], str] | None = None,
) -> Iterator[tqdm]:
    """A bar counting IPOPT's iterations, as recorded into ``iterates`` by its iteration callback.

    ``objective`` (optional) gives a short text on the latest iterate for the bar's postfix.
    """
    bar = tqdm(total=max_iter, desc=desc, unit="iter", disable=disable, leave=False)

    def update() -> None:
        count = len(iterates)
        if count != bar.n:
            bar.n = count
            if objective is not None and count:
                bar.set_postfix_str(objective(), refresh=False)

    with _refreshed(bar, update):
        yield bar
