"""The argument parser (octo_casadi.cli.parser): ``octo-arm --version``."""

from __future__ import annotations

import pytest

import octo_casadi as oc
from octo_casadi.cli import main


def test_version_from_the_package_metadata(capsys) -> None:
    from importlib.metadata import version

    assert oc.__version__ == version("octo_casadi")
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.startswith(f"octo-arm {oc.__version__} (CasADi ")
