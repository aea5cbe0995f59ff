"""What the command tests share."""

from __future__ import annotations


def one_line_error(capsys) -> str:
    """The error a refused command printed, checked to be one line without a traceback."""
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err
