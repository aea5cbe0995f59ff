"""Measure the lateral ringing the integrator has to follow, and write docs/lateral_ringing.json.

For the standard reach at several resolutions, with and without the opt-in shear viscosity:
the frequency and damping ratio of the least damped fast mode of the extended arm
(``octo_casadi.analysis.modes``), and the amplitude of the lateral (y) motion of the masses
in a band around that frequency (0.6-1.5 times it; 4th-order Butterworth, forward and
backward) in an rtol 1e-10 reference sampled every 0.2 ms, after the first 50 ms.

Usage: python scripts/lateral_ringing.py [--segments 10 20 40] [--out FILE.json]

The default resolutions write docs/lateral_ringing.json (the committed result); other
resolutions write lateral_ringing_<segments>.json in the current directory unless --out says
otherwise, so a reduced run never replaces the committed one.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.analysis.modes import lightly_damped_modes
from octo_casadi.cli import run_guarded
from octo_casadi.integration.interrupt import kept_on_interrupt
from octo_casadi.trajectory import atomic_write, check_output_file

ROOT = Path(__file__).resolve().parents[1]
SHEAR = (0.0, 9.0)
"""Shear viscosities alpha_s [N s/m^2] compared (0: the paper's model)."""
OUTPUT_STEP = 2e-4
DEFAULT_SEGMENTS = [10, 20, 40]
"""Sampling of the references [s]: 5 kHz resolves the 650 Hz mode of 80 segments."""


def band_amplitude(traj: oc.Trajectory, frequency: float, start: float = 0.05) -> tuple[float, float]:
    """Largest and rms lateral displacement [m] of the masses in the band 0.6-1.5 x ``frequency`` [Hz]."""
    y = np.concatenate([traj.ventral[..., 1], traj.dorsal[..., 1]], axis=1)
    sos = butter(4, [0.6 * frequency, 1.5 * frequency], btype="band", fs=1.0 / (traj.t[1] - traj.t[0]), output="sos")
    band = sosfiltfilt(sos, y, axis=0)[traj.t > start]
    return float(np.abs(band).max()), float(np.sqrt(np.mean(band**2)))


def _rows(n: int, wave: oc.TravellingWave, options: oc.SolverOptions, rows: list[dict]) -> None:
    """Append to ``rows``, one as each run finishes, the faithful and the shear-viscous arm of
    ``n`` segments: mode and band amplitude of each."""
    base = oc.ArmParameters()
    base = base.replace(geometry=base.geometry.replace(n_segments=n))
    frequency = None
    for alpha_s in SHEAR:
        params = base.replace(muscle=base.muscle.replace(shear_viscosity=alpha_s))
        traj = oc.simulate(params, wave, options)
        mode = lightly_damped_modes(traj, wave.wave.ac_a, count=1)[0]
        frequency = frequency or mode.frequency_Hz  # the faithful model's mode sets the band
        largest, rms = band_amplitude(traj, frequency)
        rows.append(
            {
                "n_segments": n,
                "shear_viscosity": alpha_s,
                "mode_frequency_Hz": mode.frequency_Hz,
                "mode_damping_ratio": mode.damping_ratio,
                "band_Hz": [0.6 * frequency, 1.5 * frequency],
                "largest_m": largest,
                "rms_m": rms,
                "length_m": params.geometry.length,
            }
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, nargs="+", default=DEFAULT_SEGMENTS)
    parser.add_argument("--out", type=Path, help="output JSON (default: see above)")
    args = parser.parse_args()
    if args.out is None:
        reduced = args.segments != DEFAULT_SEGMENTS
        name = "lateral_ringing_" + "_".join(map(str, args.segments)) + ".json"
        args.out = Path(name) if reduced else ROOT / "docs" / "lateral_ringing.json"
    check_output_file(args.out, "--out")
    wave = oc.TravellingWave()
    options = oc.SolverOptions(rtol=1e-10, atol=1e-12, output_step=OUTPUT_STEP, backend="compiled")
    rows = []
    with kept_on_interrupt(args.out, rows, "runs' rows"):
        for n in tqdm(args.segments, desc="resolutions", unit="arm"):
            _rows(n, wave, options, rows)
    atomic_write(args.out, lambda tmp: Path(tmp).write_text(json.dumps({"rows": rows}, indent=2)))
    print("| segments | alpha_s [N s/m^2] | mode [Hz] | damping ratio | band [Hz] | largest [m] | rms [m] |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        lo, hi = r["band_Hz"]
        print(
            f"| {r['n_segments']} | {r['shear_viscosity']:g} | {r['mode_frequency_Hz']:.0f} | "
            f"{r['mode_damping_ratio']:.4f} | {lo:.0f}-{hi:.0f} | {r['largest_m']:.1e} | {r['rms_m']:.1e} |"
        )


if __name__ == "__main__":
    sys.exit(run_guarded("lateral_ringing", main))
