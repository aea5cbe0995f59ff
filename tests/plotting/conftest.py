"""Fixtures of the figure tests: one saved run, and the figures the CLI writes."""

from __future__ import annotations

import pytest

from octo_casadi import plotting
from tests.problems import quick_reach


@pytest.fixture(scope="package")
def run(tmp_path_factory):
    """A 6-segment reach that straightens within its 0.5 s, saved as .npz."""
    traj = quick_reach()
    return traj, traj.save(tmp_path_factory.mktemp("run") / "run.npz")


@pytest.fixture
def written_figures(monkeypatch):
    """The matplotlib Figures the CLI saves, captured before they are closed."""
    seen: list = []
    real = plotting.save_figure

    def capture(fig, path, *dpi):
        seen.append((str(path), fig))
        for ax in fig.axes:  # keep what the test inspects (save_figure closes the figure)
            ax._test_labels = (ax.get_xlabel(), ax.get_ylabel())
        real(fig, path, *dpi)

    monkeypatch.setattr(plotting, "save_figure", capture)
    return seen
