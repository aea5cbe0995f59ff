"""Fit the nonlinear passive curve by Y05's T_passive procedure in reverse (docs/model.md, 'Passive calibration').

Reference: the linear arm with T_passive = 2,000 N/m^2 (Y05), no activation (ac_a = 0), from the initial
posture. For each passive curve (``muscle.nonlinear.passive_curve``) the scale ``passive_scale`` is fitted
so that the unactivated nonlinear arm's shape changes match the reference's under the centre-line RMS
distance of :mod:`octo_casadi.calibration`; for the default cubic curve its exponent is also fitted with
the scale (does the passive response tell shape from scale?). Systematic checks: the cubic fit again on a
shorter horizon and on a finer arm (0.3 s; 12 segments). Size: 8 segments, 0.6 s, 20 ms output
(--quick: 6 segments, 0.3 s).
Writes docs/reproduction/passive_calibration.json.
"""

from __future__ import annotations

import sys

import _repro
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.calibration import calibrate_passive, passive_run
from octo_casadi.cli import run_guarded
from octo_casadi.integration.interrupt import kept_on_interrupt

CURVES = ("cubic", "exponential", "toe_linear")


def reference(n: int, options: oc.SolverOptions) -> oc.Trajectory:
    """The linear arm (Y05's T_passive = 2,000 N/m^2) without activation."""
    return passive_run(_repro.arm(n, model="linear"), options)


def fit(n: int, duration: float, curve: str, shape=None) -> dict:
    options = oc.SolverOptions(duration=duration, output_step=0.02)
    params = _repro.arm(n)
    params = params.replace(
        muscle=params.muscle.replace(nonlinear=params.muscle.nonlinear.replace(passive_curve=curve))
    )
    result = calibrate_passive(reference(n, options), params, options, shape=shape)
    return {"n_segments": n, "duration": duration, "passive_curve": curve, **result.to_dict()}


def main(argv=None) -> dict:
    args = _repro.parser(__doc__.splitlines()[0]).parse_args(argv)
    n, duration = (6, 0.3) if args.quick else (8, 0.6)
    jobs = [(n, duration, c, None) for c in CURVES]
    jobs.append((n, duration, "cubic", ("passive_exponent", 3.0, 2.0, 8.0)))
    if not args.quick:
        jobs += [(n, 0.3, "cubic", None), (12, duration, "cubic", None)]
    fits: list[dict] = []
    result = args.json_dir / f"passive_calibration{'_quick' if args.quick else ''}.json"
    with kept_on_interrupt(result, fits, "passive fits"):  # Ctrl-C keeps the finished fits beside the result
        for job in tqdm(jobs, disable=args.no_progress, desc="passive calibration"):
            fits.append(fit(*job))
            f = fits[-1]
            default = "failed" if f["distance_at_default"] is None else f"{f['distance_at_default']:.4f} L"
            print(
                f"{f['passive_curve']:12s} n={f['n_segments']} T={f['duration']} {f['shape']}: scale "
                f"{f['scale']:.4g} (SE {f['standard_error']:.2g}, interval {f['interval'][0]:.3g}-"
                f"{f['interval'][1]:.3g}), D = {f['distance']:.4f} L (default scale 1: {default})",
                flush=True,
            )
    data = {
        "reference": "linear muscles, T_passive = 2,000 N/m^2 (Y05), ac_a = 0, from the initial posture",
        "measure": "RMS over output times and centre-line nodes of the node distance, in units of L",
        "interval": "scales whose distance is within 10% of the best (profile over 0.45-2.2 x the fit)",
        "fits": fits,
    }
    path = _repro.write_json(args.json_dir, "passive_calibration", data, args.quick)
    print(f"wrote {path}")
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("calibrate_passive", lambda: main(sys.argv[1:])))
