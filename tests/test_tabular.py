"""A trajectory as a CSV table (octo_casadi.tabular): every number comes back, the units are in the header."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from octo_casadi.analysis import bend_point, straightness
from octo_casadi.parameters import ParameterError
from octo_casadi.tabular import trajectory_rows, write_csv
from tests.problems import quick_reach


def _floats(cells: list[str]) -> np.ndarray:
    return np.array([float(c) if c else np.nan for c in cells])


def test_wide_rows_hold_the_positions_tip_bend_and_activation() -> None:
    tr = quick_reach()
    header, rows = trajectory_rows(tr, "wide")
    n1 = tr.ventral.shape[1]
    assert len(header) == 8 + 4 * n1 + (n1 - 1) and all(len(row) == len(header) for row in rows)
    assert len(rows) == len(tr.t)
    table = np.array([_floats(row) for row in rows])
    col = {name: k for k, name in enumerate(header)}
    np.testing.assert_array_equal(table[:, col["t_s"]], tr.t)
    np.testing.assert_array_equal(table[:, col[f"dorsal_{n1 - 1}_y_m"]], tr.dorsal[:, -1, 1])
    np.testing.assert_array_equal(table[:, col["ventral_0_x_m"]], tr.ventral[:, 0, 0])
    tip = 0.5 * (tr.ventral[:, -1] + tr.dorsal[:, -1])
    np.testing.assert_allclose(table[:, [col["tip_x_m"], col["tip_y_m"]]], tip, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(table[:, col["straightness"]], straightness(tr))
    np.testing.assert_array_equal(table[:, col["activation_1"] :], tr.activation)
    bend = bend_point(tr)
    present = table[:, col["bend_present"]] == 1
    np.testing.assert_array_equal(present, bend.present)
    assert present.any() and not present.all()  # the reach bends, then straightens
    assert np.isnan(table[~present, col["bend_x_m"]]).all()  # empty cells while there is no bend
    np.testing.assert_array_equal(table[present, col["bend_x_m"]], bend.position[present, 0])


def test_long_rows_are_one_per_point_and_time() -> None:
    tr = quick_reach()
    header, rows = trajectory_rows(tr, "long")
    assert header == ["t_s", "point", "index", "x_m", "y_m", "vx_m_s", "vy_m_s"]
    n1 = tr.ventral.shape[1]
    bend = bend_point(tr)
    assert len(rows) == len(tr.t) * (2 * n1 + 1) + int(bend.present.sum())
    last = [row for row in rows if float(row[0]) == tr.t[-1]]
    dorsal = np.array([_floats(row[3:]) for row in last if row[1] == "dorsal"])
    np.testing.assert_array_equal(dorsal[:, :2], tr.dorsal[-1])
    np.testing.assert_array_equal(dorsal[:, 2:], tr.dorsal_velocity[-1])
    bends = [row for row in rows if row[1] == "bend"]
    assert len(bends) == bend.present.sum() and all(row[5:] == ["", ""] for row in bends)


def test_written_file_is_the_rows(tmp_path) -> None:
    tr = quick_reach()
    for layout in ("wide", "long"):
        path = write_csv(tr, tmp_path / f"{layout}.csv", layout)
        with open(path, newline="") as fh:
            read = list(csv.reader(fh))
        header, rows = trajectory_rows(tr, layout)
        assert read == [header, *rows]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.csv", "wide.csv"]  # no temporary left


def test_an_unknown_layout_is_named() -> None:
    with pytest.raises(ParameterError, match="layout = 'tall'.*wide, long"):
        trajectory_rows(quick_reach(), "tall")
