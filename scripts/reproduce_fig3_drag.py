"""Y05 Fig. 3 and the drag coefficients (Eqs. 6-9): c_per and c_tan recomputed from the published slopes.

Writes docs/reproduction/fig3_drag.json and docs/figures/reproduction/fig3_drag.png.

Y05 publishes the slopes, the segment's dimensions and the load ranges, not the falls. The figure
shows the lines of the published slopes and, as a check of ``fit_drag_slope``, the points those
lines imply at the paper's load ranges (8 horizontal loads 1.688-7.26 g, 13 vertical ones
0.145-0.947 g; metal taken as steel, 7,850 kg/m^3: our assumption) refitted with the Eqs. 8-9
force balance. They are not measured data.
"""

from __future__ import annotations

import sys

import _repro
import matplotlib.pyplot as plt
import numpy as np

from octo_casadi import drag_experiment as de
from octo_casadi.cli import run_guarded

PAPER = {"c_per": 1.013, "c_per_error": 0.055, "c_tan": 0.0256, "c_tan_error": 0.0017}
SEGMENT_MASS = 5.29e-3  # kg, Y05 (with the 0.2 g rod)
SEGMENT_VOLUME = 5e-6  # m^3, Y05: 5 ml
LOAD_DENSITY = 7850.0  # our assumption: steel


def conventions() -> list[dict]:
    rows = []
    for radius in ("mean", "rms"):
        for rho in (1000.0, de.SEAWATER_DENSITY):
            c = de.drag_coefficients(radius=radius, water_density=rho)
            rows.append(
                {
                    "radius_convention": radius,
                    "radius_mm": 1e3 * c.radius,
                    "water_density": rho,
                    "c_per": c.c_per,
                    "c_per_error": c.c_per_error,
                    "c_tan": c.c_tan,
                    "c_tan_error": c.c_tan_error,
                    "c_per_vs_paper_percent": 100 * (c.c_per / PAPER["c_per"] - 1),
                    "c_tan_vs_paper_percent": 100 * (c.c_tan / PAPER["c_tan"] - 1),
                }
            )
    return rows


def implied_falls(slope: float, loads_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Terminal velocities the published slope implies for these loads (Eqs. 8-9), and the drag."""
    m = loads_g * 1e-3
    d = de.fall_drag_force(m, m / LOAD_DENSITY, SEGMENT_MASS, SEGMENT_VOLUME)
    return np.sqrt(d / slope), d


def main(argv=None) -> dict:
    args = _repro.parser(__doc__.splitlines()[0]).parse_args(argv)
    coeffs = de.drag_coefficients()
    # round trip: points on the published lines -> fitted slope -> coefficients
    horiz = np.linspace(1.688, 7.26, 8)
    vert = np.linspace(0.145, 0.947, 13)
    v_per, d_per = implied_falls(de.PAPER_SLOPE_PER, horiz)
    v_tan, d_tan = implied_falls(de.PAPER_SLOPE_TAN, vert)
    common = {"segment_mass": SEGMENT_MASS, "segment_volume": SEGMENT_VOLUME, "load_density": LOAD_DENSITY}
    fit_per = de.fit_drag_slope(v_per, horiz * 1e-3, **common)
    fit_tan = de.fit_drag_slope(v_tan, vert * 1e-3, **common)
    refit = de.drag_coefficients(fit_per.slope, fit_tan.slope)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for ax, v, d, fit, title in (
        (axes[0], v_per, d_per, fit_per, "A: horizontal fall (perpendicular drag)"),
        (axes[1], v_tan, d_tan, fit_tan, "B: vertical fall (tangential drag)"),
    ):
        x = np.linspace(0, 1.1 * (v**2).max(), 50)
        ax.plot(v**2, 1e3 * d, "o", mfc="none", label="implied by the published slope (not data)")
        ax.plot(x, 1e3 * fit.slope * x, "k-", label=f"fit: slope {fit.slope:.3f} kg/m")
        ax.set(xlabel="$v^2$ [m$^2$/s$^2$]", ylabel="drag [mN]", title=title)
        ax.legend(fontsize=8)
    fig.suptitle(
        f"c_per = {coeffs.c_per:.3f} +/- {coeffs.c_per_error:.3f}, c_tan = {coeffs.c_tan:.4f} +/- "
        f"{coeffs.c_tan_error:.4f} (mean radius, seawater); Y05: 1.013 +/- 0.055, 0.0256 +/- 0.0017",
        fontsize=9,
    )
    figure = _repro.save(fig, args.fig_dir, "fig3_drag", args.quick)
    data = {
        "paper": PAPER,
        "ours": {**coeffs.as_dict(), "radius_convention": "mean"},
        "ratio_c_per_c_tan": coeffs.c_per / coeffs.c_tan,
        "paper_ratio": PAPER["c_per"] / PAPER["c_tan"],
        "conventions": conventions(),
        "implied_slope_ratio_of_paper_coefficients": PAPER["c_per"] / PAPER["c_tan"] / np.pi,
        "published_slope_ratio": de.PAPER_SLOPE_PER / de.PAPER_SLOPE_TAN,
        "round_trip": {
            "slope_per": fit_per.slope,
            "slope_tan": fit_tan.slope,
            "c_per": refit.c_per,
            "c_tan": refit.c_tan,
            "terminal_velocity_per_range": [float(v_per.min()), float(v_per.max())],
            "terminal_velocity_tan_range": [float(v_tan.min()), float(v_tan.max())],
            "load_density_assumed": LOAD_DENSITY,
        },
        "figure": figure,
    }
    path = _repro.write_json(args.json_dir, "fig3_drag", data, args.quick)
    print(
        f"c_per = {coeffs.c_per:.4f} +/- {coeffs.c_per_error:.4f}, c_tan = {coeffs.c_tan:.5f} +/- "
        f"{coeffs.c_tan_error:.5f} (mean radius {1e3 * coeffs.radius:.2f} mm) -> {path}"
    )
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_fig3_drag", lambda: main(sys.argv[1:])))
