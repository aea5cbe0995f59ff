"""The saved run the command tests read."""

from __future__ import annotations

import pytest

from tests.problems import quick_reach


@pytest.fixture(scope="package")
def saved_run(tmp_path_factory):
    """A short 6-segment reach saved as .npz (analysed, drawn and exported by the commands' tests)."""
    traj = quick_reach()
    return traj.save(tmp_path_factory.mktemp("run") / "run.npz")
