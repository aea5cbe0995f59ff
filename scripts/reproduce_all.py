"""Run every reproduction of Y05 part I (docs/reproduction.md): figures, JSONs, sweeps.

    python scripts/reproduce_all.py [--quick] [--workers 2] [--only fig3_drag,fig7_standard_reach,...]

Each experiment is its own script (scripts/reproduce_<name>.py); this runs them in order, in
this process, passing the common options through. Sweeps resume from out/reproduction/.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _repro  # noqa: E402

from octo_casadi.cli import run_guarded  # noqa: E402

EXPERIMENTS = (
    "fig3_drag",
    "fig4_curves",
    "fig7_standard_reach",
    "drag_balance",
    "fig10_muscle_ratios",
    "fig8_velocity_profiles",
    "fig9_drag_sensitivity",
)


def main(argv=None) -> int:
    p = _repro.parser(__doc__.splitlines()[0])
    p.add_argument("--only", default="", help="comma-separated subset of: " + ", ".join(EXPERIMENTS))
    args, _ = p.parse_known_args(argv)
    chosen = [e for e in EXPERIMENTS if not args.only or e in args.only.split(",")]
    unknown = set(filter(None, args.only.split(","))) - set(EXPERIMENTS)
    if unknown:
        print(f"unknown experiment(s) {sorted(unknown)}; choose from {', '.join(EXPERIMENTS)}", file=sys.stderr)
        return 2
    passthrough, words = [], list(argv if argv is not None else sys.argv[1:])
    while words:  # everything but "--only X" / "--only=X" goes on to each experiment
        word = words.pop(0)
        if word == "--only":
            words = words[1:]
        elif not word.startswith("--only="):
            passthrough.append(word)
    timings = {}
    for name in chosen:
        start = time.perf_counter()
        print(f"== {name}", flush=True)
        importlib.import_module(f"reproduce_{name}").main(passthrough)
        timings[name] = time.perf_counter() - start
    for name, sec in timings.items():
        print(f"{name:28s} {sec:7.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_all", main))
