"""Ctrl-C: finished results are kept beside the result file, which is only ever written complete."""

from __future__ import annotations

import json

import numpy as np
import pytest

from octo_casadi.integration.interrupt import kept_on_interrupt


def test_an_interrupted_run_keeps_its_finished_rows_beside_the_untouched_result(tmp_path) -> None:
    out = tmp_path / "result.json"
    out.write_text('{"rows": ["the committed, complete result"]}')
    rows = [{"n_segments": 10, "value": np.float64(1.5), "bad": float("nan")}]
    with pytest.raises(KeyboardInterrupt, match=r"result\.partial-.*\.json; .*result\.json is unchanged"):
        with kept_on_interrupt(out, rows, "rows"):
            raise KeyboardInterrupt
    (partial,) = tmp_path.glob("result.partial-*.json")
    assert json.loads(partial.read_text()) == [{"n_segments": 10, "value": 1.5, "bad": None}]
    assert out.read_text() == '{"rows": ["the committed, complete result"]}'


@pytest.mark.parametrize("finished", [[], {"rows": [], "other": []}, {}])
def test_nothing_finished_writes_nothing(tmp_path, finished) -> None:
    with pytest.raises(KeyboardInterrupt):
        with kept_on_interrupt(tmp_path / "r.json", finished, "rows"):
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_a_second_interruption_keeps_the_first_partial(tmp_path, monkeypatch) -> None:
    import datetime

    times = iter(["20261213T100000Z", "20261213T100001Z"])

    class Clock(datetime.datetime):
        @classmethod
        def now(cls, tz=None):
            return datetime.datetime.strptime(next(times), "%Y%m%dT%H%M%SZ").replace(tzinfo=tz)

    monkeypatch.setattr(datetime, "datetime", Clock)
    for rows in ([1, 2, 3], [1]):
        with pytest.raises(KeyboardInterrupt), kept_on_interrupt(tmp_path / "r.json", rows, "rows"):
            raise KeyboardInterrupt
    kept = sorted(json.loads(p.read_text()) for p in tmp_path.glob("r.partial-*.json"))
    assert kept == [[1], [1, 2, 3]]


def test_other_errors_pass_through_and_write_nothing(tmp_path) -> None:
    with pytest.raises(ZeroDivisionError), kept_on_interrupt(tmp_path / "r.json", [1], "rows"):
        raise ZeroDivisionError
    assert list(tmp_path.iterdir()) == []
