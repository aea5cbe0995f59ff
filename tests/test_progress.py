"""octo_casadi.progress: the bars follow the work they watch, and end with it."""

from __future__ import annotations

import threading
import time

from octo_casadi import progress


def test_ipopt_bar_counts_the_recorded_iterates_while_they_arrive(monkeypatch) -> None:
    monkeypatch.setattr(progress, "REFRESH", 0.01)
    iterates: list[tuple[float, list[float]]] = []
    seen: list[int] = []
    with progress.ipopt_iterations(iterates, "IPOPT", 50, disable=False, objective=lambda: "x") as bar:
        for k in range(5):
            iterates.append((float(k), [0.1 * k]))
            time.sleep(0.05)  # one "iteration"; the refresh thread redraws meanwhile
            seen.append(bar.n)
    assert bar.n == 5 and seen[-1] >= 4 and seen == sorted(seen)
    assert not [t for t in threading.enumerate() if t.name == "octo_casadi-progress"]  # the thread ended


def test_seconds_bar_moves_with_time_and_stops_short_of_the_estimate(monkeypatch) -> None:
    monkeypatch.setattr(progress, "REFRESH", 0.01)
    with progress.ticking("compiling", 0.1, disable=False) as bar:
        time.sleep(0.3)  # longer than estimated: the bar does not claim it is done
        late = bar.n
    assert 0 < late < bar.total
    assert not [t for t in threading.enumerate() if t.name == "octo_casadi-progress"]
