"""Writing an export: :func:`export_model` and what ``octo-arm export`` calls."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca

from ..files import atomic_write
from ..model.activation import Activation, TravellingWave
from ..model.arm import build_arm_model
from ..parameters import ArmParameters, ParameterError, SolverOptions
from ..simulate import Simulator
from .card import CARD_NAME, build_card
from .ccode import DEFAULT_C_FLAGS, compile_c_source, makefile, write_c
from .functions import C_LIBRARIES, build_export_functions, function_hash, sha256_file

__all__ = ["EXPORT_FORMATS", "ExportResult", "export", "export_from_cli", "export_model"]

EXPORT_FORMATS = ("casadi", "c", "card")


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_model` wrote."""

    directory: Path
    formats: tuple[str, ...]
    functions: dict[str, ca.Function]
    """Live functions by short key ('dae', 'ode', 'pressure', ...); their names are '<prefix>_<key>'."""
    integrator: ca.Function
    """The configured integrator, ``(x0, z0, p, u) -> (xf, zf)`` in the model's state order
    (``Simulator.integrator.function()``: a CasADi MX function around the SUNDIALS integrator,
    which sees x[state_order])."""
    hashes: dict[str, str]
    """sha256 of each function's ``serialize()``, by function name (the card's ``functions.*.sha256``)."""
    files: dict[str, Path] = field(default_factory=dict)
    """Every file written, by path relative to ``directory``."""
    card: dict[str, Any] | None = None
    libraries: dict[str, Path] = field(default_factory=dict)
    """Compiled shared libraries (only with ``compile_c=True``), by C file key."""
    compile_time: float = 0.0
    export_time: float = 0.0

    @property
    def card_path(self) -> Path | None:
        return self.directory / CARD_NAME if self.card is not None else None

    def summary(self) -> str:
        """A few lines for the command line."""
        n = self.card["layout"]["n_segments"] if self.card else self.functions["dae"].size1_in("x") // 8
        lines = [
            f"octo-arm export: {n} segments, formats {', '.join(self.formats)}, "
            f"{len(self.files)} files in {self.directory} ({self.export_time:.2f} s)"
        ]
        groups = {"casadi": "casadi/", "c": "c/"}
        for fmt, sub in groups.items():
            if fmt in self.formats:
                names = sorted(p for p in self.files if p.startswith(sub))
                lines.append(f"  {fmt:<8} {len(names)} files: {', '.join(Path(p).name for p in names)}")
        if self.libraries:
            lines.append(
                f"  compiled {', '.join(p.name for p in self.libraries.values())} in {self.compile_time:.1f} s"
            )
        if self.card is not None:
            lines.append(f"  card     {self.card_path}")
        return "\n".join(lines)


def normalise_formats(formats: Iterable[str] | str) -> tuple[str, ...]:
    if isinstance(formats, str):
        formats = [formats]
    out: list[str] = []
    for f in formats:
        for g in EXPORT_FORMATS if f == "all" else (f,):
            if g not in EXPORT_FORMATS:
                raise ParameterError(f"export format = {g!r} is not allowed: use casadi, c, card or all")
            if g not in out:
                out.append(g)
    if not out:
        raise ParameterError("export formats are empty: use casadi, c, card or all")
    return tuple(out)


def export_model(
    params: ArmParameters | None = None,
    activation: Activation | None = None,
    out_dir: str | os.PathLike = "octo_arm_export",
    formats: Iterable[str] | str = EXPORT_FORMATS,
    *,
    options: SolverOptions | None = None,
    prefix: str = "octo_arm",
    compile_c: bool = False,
    flags: Sequence[str] = DEFAULT_C_FLAGS,
) -> ExportResult:
    """Export the model of ``params`` driven by ``activation`` into ``out_dir``.

    Parameters
    ----------
    params : the arm; default: the paper's (20 segments, nonlinear muscles).
    activation : the kind of command compiled into the time-dependent functions; its numeric
        parameters (ac_a, ac_t of a travelling wave: the functions' and the integrator's ``p``)
        and controls are only defaults, recorded in the card. Default: the standard wave.
    out_dir : directory to write (created; files of an earlier export are replaced).
    formats : any of 'casadi' (``.casadi`` files of every function and of the configured
        integrator), 'c' (generated C with headers and a Makefile), 'card' (model_card.json);
        'all' for all three.
    options : solver options of the exported integrator and of the card's output grid;
        default ``SolverOptions()`` (IDAS, rtol 1e-6, 1.5 s).
    prefix : prefix of every function name (and so of every C symbol).
    compile_c : also compile the C files into shared libraries in ``out_dir/c`` (seconds to
        tens of seconds for 20 segments); :func:`load_exported` otherwise compiles on demand.
    flags : compiler flags for ``compile_c``.
    """
    start = time.perf_counter()
    fmts = normalise_formats(formats)
    if not prefix.isidentifier():
        raise ParameterError(f"prefix = {prefix!r} is not allowed: use a C identifier, e.g. 'octo_arm'")
    options = (options or SolverOptions()).replace(backend="vm")
    activation = activation or TravellingWave()
    model = build_arm_model(params)
    sim = Simulator(activation=activation, options=options, model=model)
    fns = build_export_functions(model, activation, prefix)
    integrator = sim.integrator.function()
    hashes = {fn.name(): function_hash(fn) for fn in fns.values()}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}

    if "casadi" in fmts:
        for fn in fns.values():
            files[f"casadi/{fn.name()}.casadi"] = atomic_write(out / "casadi" / f"{fn.name()}.casadi", fn.save)
        files[f"casadi/{prefix}_integrator.casadi"] = atomic_write(
            out / "casadi" / f"{prefix}_integrator.casadi", integrator.save
        )

    libraries: dict[str, Path] = {}
    compile_time = 0.0
    if "c" in fmts:
        for key in C_LIBRARIES:  # libraries and objects of an earlier export would not match the new sources
            for ext in (".so", ".o"):
                (out / "c" / f"{prefix}_{key}{ext}").unlink(missing_ok=True)
        for key, members in C_LIBRARIES.items():
            functions = [fns[m] for m in members]
            if key in ("dae", "ode"):
                functions.append(fns[key].jacobian())
            for path in write_c(out / "c", f"{prefix}_{key}", functions):
                files[f"c/{path.name}"] = path

        def write_makefile(tmp: str) -> None:
            Path(tmp).write_text(makefile(prefix))

        files["c/Makefile"] = atomic_write(out / "c" / "Makefile", write_makefile)
        if compile_c:
            for key in C_LIBRARIES:
                lib, seconds, _ = compile_c_source(
                    out / "c" / f"{prefix}_{key}.c", out / "c" / f"{prefix}_{key}.so", flags=flags
                )
                libraries[key] = lib
                files[f"c/{lib.name}"] = lib
                compile_time += seconds

    card = None
    if "card" in fmts:
        card = build_card(model, activation, options, sim, fns, integrator, hashes, prefix)
        card["files"] = {name: sha256_file(path) for name, path in sorted(files.items())}
        card["integrator"]["sha256"] = card["files"].get(card["integrator"]["file"])

        def write_card(tmp: str) -> None:
            Path(tmp).write_text(json.dumps(card, indent=1, allow_nan=False) + "\n")

        files[CARD_NAME] = atomic_write(out / CARD_NAME, write_card)
    return ExportResult(
        directory=out,
        formats=fmts,
        functions=fns,
        integrator=integrator,
        hashes=hashes,
        files=dict(sorted(files.items())),
        card=card,
        libraries=libraries,
        compile_time=compile_time,
        export_time=time.perf_counter() - start,
    )


export = export_model


def export_from_cli(
    config, formats: Sequence[str] | str, out_dir: str | os.PathLike, *, compile_c: bool = False
) -> ExportResult:
    """What ``octo-arm export`` runs: export the arm, wave and solver of a :class:`octo_casadi.config.RunConfig`.

    ``formats`` are any of 'casadi', 'c', 'card', 'all' (as given on the command line).
    Raises :class:`ParameterError` for a bad format and :class:`CompilerError` when
    ``compile_c`` finds no compiler.
    """
    return export_model(
        config.arm, TravellingWave(config.wave), out_dir, formats, options=config.solver, compile_c=compile_c
    )
