"""The ``octo-arm`` commands that work on saved results, and the rules for every command's outputs.

* ``octo-arm export-csv RUN.npz --out RUN.csv [--long]``: a trajectory as a CSV table (see
  :mod:`octo_casadi.tabular`), for R, Excel or pandas.

Output rules (checked for every command before any work, see :func:`check_parent` and
:func:`check_suffix`): an output's folder must exist unless ``--mkdir`` is given, and its suffix
must name the format that is written.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path

from .parameters import ParameterError

__all__ = ["MORE_HANDLERS", "OUTPUT_DIRECTORY_COMMANDS", "add_commands", "check_parent", "check_suffix", "version_text"]

OUTPUT_DIRECTORY_COMMANDS = ("sweep", "export")
"""Commands whose ``--out`` is a folder (created if missing, inside an existing parent)."""

OUTPUT_SUFFIXES: dict[tuple[str, str], tuple[str, ...]] = {
    ("simulate", "out"): (".npz", ".csv"),
    ("optimize", "out"): (".npz",),
    ("amplitude-curve", "out"): (".csv",),
    ("export-csv", "out"): (".csv",),
    ("view", "out"): (".html", ".htm"),
    ("*", "json"): (".json",),
    ("*", "csv"): (".csv",),
}
"""The suffixes each command's output options accept (figures and animations are checked by their writers)."""


def version_text() -> str:
    """``octo-arm --version``: this package's version and CasADi's."""
    import casadi

    from .trajectory import package_version

    return f"octo-arm {package_version()} (CasADi {casadi.__version__}, Python {sys.version.split()[0]})"


def check_parent(path: str, option: str, mkdir: bool) -> None:
    """Refuse an output whose folder does not exist (one line naming ``option``), or create it with ``mkdir``."""
    parent = Path(os.path.abspath(path)).parent
    if parent.is_dir():
        return
    if parent.exists():
        raise ParameterError(f"{option} = {path!r} cannot be written: {str(parent)!r} is not a folder")
    if not mkdir:
        raise ParameterError(
            f"{option} = {path!r} cannot be written: the folder {str(parent)!r} does not exist "
            "(create it, or add --mkdir)"
        )
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"{option} = {path!r}: --mkdir could not create {str(parent)!r}: {exc.strerror}") from None


def check_suffix(command: str, option: str, path: str) -> None:
    """Refuse an output whose suffix is not one the command writes for ``option`` (e.g. an .npz named .csv)."""
    allowed = OUTPUT_SUFFIXES.get((command, option)) or OUTPUT_SUFFIXES.get(("*", option))
    if allowed and not path.lower().endswith(allowed):
        raise ParameterError(
            f"--{option} = {path!r} does not name what is written here: end it in {' or '.join(allowed)}"
        )


# --- export-csv ------------------------------------------------------------------------------------


def _export_csv(args: argparse.Namespace) -> int:
    from .trajectory import Trajectory

    traj = Trajectory.load(args.run)
    layout = "long" if args.long else "wide"
    path = traj.to_csv(args.out, layout)
    print(f"octo-arm export-csv: wrote {path} ({layout}, {len(traj.t)} times, {traj.n_segments} segments)")
    return 0


def add_commands(sub) -> None:
    """Add this module's commands to the ``octo-arm`` sub-command parser ``sub``."""
    csv_ = sub.add_parser("export-csv", help="write a saved run as a CSV table (tip, bend point, every mass)")
    csv_.add_argument("run", metavar="RUN.npz", help="trajectory written by 'octo-arm simulate --out'")
    csv_.add_argument("--out", required=True, metavar="RUN.csv", help="write the table here")
    csv_.add_argument(
        "--long", action="store_true", help="tidy layout: one row per time and point (default: one row per time)"
    )


MORE_HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {"export-csv": _export_csv}
