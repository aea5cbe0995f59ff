"""Before/after of ``octo-arm optimize`` and ``amplitude-curve``, whole processes, in one run.

Runs the same command with two source trees (``--before DIR``, e.g. ``git archive <commit> | tar -x -C DIR``,
and this checkout), alternating, each ``--repeats`` times, and prints wall and CPU seconds (the process
and its children) and the after/before ratios of the medians. Ratios, because the machine may be shared:
both sides see the same load. Warm: with the ``OCTO_CASADI_CACHE`` given (fill it first); ``--cold``: each
run with a fresh, empty cache.

    python scripts/compare_optimize.py --before /tmp/old [--cold] [--repeats 3] [-- optimize --target-time 0.8]
    python scripts/compare_optimize.py --before /tmp/old -- amplitude-curve --from 0.6 --to 1.4 --points 4 \
        --no-progress --out {run}/curve.csv
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def run(tree: Path, command: list[str], cache: str) -> tuple[float, float, int]:
    """(wall s, CPU s of the child, exit status) of ``python -m octo_casadi.cli COMMAND`` from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OCTO_CASADI_CACHE": cache}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    # -P and cwd: the tree's own package, never one in the directory this is started from
    cmd = [sys.executable, "-P", "-m", "octo_casadi.cli", *command]
    done = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode not in (0, 3):
        print(done.stdout[-2000:], done.stderr[-2000:], file=sys.stderr)
    return wall, cpu, done.returncode


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="the source tree to compare with")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cold", action="store_true", help="a fresh, empty cache for every run")
    parser.add_argument("command", nargs="*", default=["optimize", "--target-time", "0.8"])
    args = parser.parse_args()
    command = [c for c in args.command if c != "--"] or ["optimize", "--target-time", "0.8"]
    trees = {"before": args.before.resolve(), "after": HERE}
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in trees}
    with tempfile.TemporaryDirectory() as scratch:
        for i in range(args.repeats):
            for label, tree in trees.items():
                cache = tempfile.mkdtemp(dir=scratch) if args.cold else os.environ.get("OCTO_CASADI_CACHE", scratch)
                fresh = tempfile.mkdtemp(dir=scratch)  # {run}: a folder of this run's own (e.g. for --out)
                out = [c.replace("{run}", fresh) for c in command]
                wall, cpu, status = run(tree, out, cache)
                times[label].append((wall, cpu))
                print(f"{label:6} run {i + 1}: wall {wall:6.1f} s, CPU {cpu:6.1f} s, exit {status}", flush=True)
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
    for k, (w, c) in med.items():
        print(f"{k:6} median: wall {w:.1f} s, CPU {c:.1f} s")
    print(
        f"after/before: wall {med['after'][0] / med['before'][0]:.2f}, CPU {med['after'][1] / med['before'][1]:.2f} "
        f"({' '.join(command)}{', cold' if args.cold else ', warm'})"
    )
    return 0


if __name__ == "__main__":
    from octo_casadi.cli import run_guarded

    raise SystemExit(run_guarded("compare_optimize", main))
