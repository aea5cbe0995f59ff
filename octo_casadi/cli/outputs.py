"""The rules for every command's outputs, checked before any work (a run may take minutes).

An output's folder must exist unless ``--mkdir`` is given (:func:`check_parent`), its suffix
must name the format that is written (:func:`check_suffix`), and no output may replace an
input or another output (:func:`check_outputs`).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..integration.interrupt import partial_path
from ..parameters import ParameterError
from ..trajectory import check_output_directory, check_output_file

__all__ = ["OUTPUT_DIRECTORY_COMMANDS", "check_outputs", "check_parent", "check_suffix"]

OUTPUT_DIRECTORY_COMMANDS = ("sweep", "export")
"""Commands whose ``--out`` is a folder (created if missing, inside an existing parent)."""

OUTPUT_SUFFIXES: dict[tuple[str, str], tuple[str, ...]] = {
    ("simulate", "out"): (".npz", ".csv"),
    ("optimize", "out"): (".npz",),
    ("amplitude-curve", "out"): (".csv",),
    ("export-csv", "out"): (".csv",),
    ("view", "out"): (".html", ".htm"),
    ("cite", "out"): (".bib",),
    ("*", "json"): (".json",),
    ("*", "csv"): (".csv",),
}
"""The suffixes each command's output options accept (figures and animations are checked by their writers)."""


def check_parent(path: str, option: str, mkdir: bool) -> None:
    """Refuse an output whose folder does not exist (one line naming ``option``) unless ``mkdir``.

    Nothing is created here: with ``mkdir`` the missing folders are made when the output is
    written (:func:`~octo_casadi.trajectory.atomic_write`), so a command refused by a later
    check leaves no empty folder behind. Whether they can be made is checked with the file
    (:func:`~octo_casadi.trajectory.check_output_file`).
    """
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
    blocker = next((d for d in parent.parents if d.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise ParameterError(f"{option} = {path!r}: --mkdir cannot create {str(parent)!r}: {str(blocker)!r} is a file")


FIGURE_OUTPUTS = {("simulate", "plot"), ("plot", "out"), ("compare", "out"), ("sweep-plot", "out")}
FIGURE_OUTPUTS |= {("curves", "out"), ("amplitude-curve", "plot")}
"""The output options that write a figure: any format matplotlib writes (.png, .pdf, .svg, ...)."""


def _figure_suffixes() -> tuple[str, ...]:
    from matplotlib.backend_bases import FigureCanvasBase

    kinds = sorted(FigureCanvasBase.get_supported_filetypes(), key=lambda k: (k not in ("png", "pdf", "svg"), k))
    return tuple("." + k for k in kinds)


def check_suffix(command: str, option: str, path: str) -> None:
    """Refuse an output whose suffix is not one the command writes for ``option`` (e.g. an .npz named .csv)."""
    if (command, option) in FIGURE_OUTPUTS:
        allowed = _figure_suffixes()
        if not path.lower().endswith(allowed):
            raise ParameterError(
                f"--{option} = {path!r} does not name a figure format: end it in .png, .pdf or .svg "
                f"(or {', '.join(allowed[3:])})"
            )
        return
    allowed = OUTPUT_SUFFIXES.get((command, option)) or OUTPUT_SUFFIXES.get(("*", option))
    if allowed and not path.lower().endswith(allowed):
        raise ParameterError(
            f"--{option} = {path!r} does not name what is written here: end it in {' or '.join(allowed)}"
        )


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse output paths that cannot be written, or that would replace an input or another
    output, before any work (a run may take minutes)."""
    claimed: dict[Path, str] = {}
    for name in ("run", "config", "compare"):
        value = getattr(args, name, None)
        if value is not None:
            claimed[Path(value).resolve()] = name if name == "run" else f"--{name}"
            if name == "compare":  # the curve is read from its JSON companion
                claimed[Path(value + ".json").resolve()] = "--compare"
    suffixes: list[tuple[str, str]] = []  # checked once no output collides with another (the clearer error)
    for name in ("out", "plot", "json", "csv"):
        value = getattr(args, name, None)
        if value is None:
            continue
        other = claimed.setdefault(Path(value).resolve(), f"--{name}")
        if other != f"--{name}":
            what = "the input" if other in ("run", "--config", "--compare") else "the output"
            raise ParameterError(
                f"--{name} = {value!r} is {what} {other}: use another path, or one would overwrite the other"
            )
        check_parent(value, f"--{name}", getattr(args, "mkdir", False))
        if name == "out" and args.command in OUTPUT_DIRECTORY_COMMANDS:
            if args.command in WRITTEN_INSIDE:
                _check_inputs_outside(Path(value).resolve(), WRITTEN_INSIDE[args.command], claimed)
            check_output_directory(value, "--out")
            continue
        # an interrupted simulation writes its finished pieces beside --out (always as .npz)
        simulated = (name, args.command) == ("out", "simulate")
        partial = (partial_path(value, ".npz"),) if simulated else ()
        check_output_file(value, f"--{name}", also=partial)
        suffixes.append((name, value))
        if name == "out" and args.command == "amplitude-curve":
            companion = claimed.get(Path(value + ".json").resolve())
            if companion is not None:
                raise ParameterError(
                    f"--out = {value!r} writes {value + '.json'!r}, which is {companion}: use another path"
                )
            check_output_file(value + ".json", "--out")  # the curve's JSON companion
    for name, value in suffixes:
        check_suffix(args.command, name, value)


WRITTEN_INSIDE = {
    "export": ("model_card.json", "casadi", "c"),
    "sweep": ("sweep.json", "summary.csv", "runs", ".sweep.lock"),
}
"""What the commands with an output directory write in it (files, or folders of files)."""


def _check_inputs_outside(directory: Path, written: tuple[str, ...], claimed: dict[Path, str]) -> None:
    """Refuse an output directory in which the command would write over one of its inputs."""
    for path, flag in claimed.items():
        if path.is_relative_to(directory) and path != directory and path.relative_to(directory).parts[0] in written:
            raise ParameterError(
                f"--out = {os.fspath(directory)!r} would write over the input {flag} = {os.fspath(path)!r}: "
                "use another output directory"
            )
