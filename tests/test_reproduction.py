"""CI-sized checks of Y05 part I's qualitative claims (the scripts/reproduce_*.py experiments, smaller).

Each test states the paper's claim it checks and can fail. Paper-scale versions are marked slow.
"""

from __future__ import annotations

import importlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import drag_experiment as de
from octo_casadi.analysis import bend_point

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"
sys.path.insert(0, str(SCRIPTS))
_repro = importlib.import_module("_repro")


def _dirs(tmp_path: Path) -> list[str]:
    return [
        "--quick",
        "--no-progress",
        "--workers",
        "1",
        "--fig-dir",
        str(tmp_path / "fig"),
        "--json-dir",
        str(tmp_path / "json"),
        "--sweep-dir",
        str(tmp_path / "sweep"),
    ]


def _reach(n: int, duration: float = 1.5, model: str = "nonlinear", **wave) -> oc.Trajectory:
    return oc.simulate(_repro.arm(n, model=model), oc.TravellingWave(**wave), oc.SolverOptions(duration=duration))


# ---------------------------------------------------------------- drag coefficients (Eqs. 6-9)
def test_drag_coefficients_reproduce_the_paper_within_its_precision():
    """Y05: slopes 0.41 and 0.033, 82 mm, radii 2.5 and 7 mm -> 1.013 +/- 0.055 and 0.0256 +/- 0.0017."""
    c = de.drag_coefficients()  # mean radius, seawater
    assert c.radius == pytest.approx(4.75e-3)
    assert abs(c.c_per - 1.013) < 0.055
    assert abs(c.c_tan - 0.0256) < 0.0017
    assert c.c_per_error == pytest.approx(0.055, rel=0.1)
    assert c.c_tan_error == pytest.approx(0.0017, rel=0.1)
    assert 35 < c.c_per / c.c_tan < 50  # "nearly 50 times larger"
    # the formulas themselves
    assert c.c_per == pytest.approx(0.41 / (0.5 * 1022 * 2 * 4.75e-3 * 0.082))
    assert c.c_tan == pytest.approx(0.033 / (0.5 * 1022 * 2 * math.pi * 4.75e-3 * 0.082))


def test_radius_conventions():
    assert de.segment_radius(2.0, 4.0) == 3.0
    assert de.segment_radius(2.0, 2.0, "rms") == pytest.approx(2.0)
    assert de.segment_radius(2.5, 7.0, "rms") == pytest.approx(math.sqrt((6.25 + 17.5 + 49) / 3))
    with pytest.raises(ValueError):
        de.segment_radius(1.0, 2.0, "median")
    with pytest.raises(ValueError):
        de.segment_radius(0.0, 2.0)


def test_fit_drag_slope_recovers_a_known_slope_from_fall_data():
    """Eqs. 8-9: drag = weight in water of segment and load; the fit of drag vs v^2 returns the slope."""
    rng = np.random.default_rng(0)
    loads = np.linspace(1.688e-3, 7.26e-3, 8)
    m_se, v_se, rho_lo = 5.29e-3, 5e-6, 7850.0
    drag = 9.81 * ((m_se - 1022 * v_se) + loads * (1 - 1022 / rho_lo))
    v = np.sqrt(drag / 0.41) * (1 + 0.01 * rng.standard_normal(loads.size))
    fit = de.fit_drag_slope(v, loads, segment_mass=m_se, segment_volume=v_se, load_density=rho_lo)
    assert fit.slope == pytest.approx(0.41, rel=0.03)
    assert 0 < fit.slope_error < 0.02
    assert fit.r_squared > 0.99
    np.testing.assert_allclose(fit.drag, drag)
    free = de.fit_drag_slope(
        v, loads, segment_mass=m_se, segment_volume=v_se, load_density=rho_lo, through_origin=False
    )
    assert free.slope == pytest.approx(0.41, rel=0.1)
    assert de.drag_coefficients(fit.slope, 0.033).c_per == pytest.approx(de.drag_coefficients().c_per, rel=0.03)
    with pytest.raises(ValueError):
        de.fit_drag_slope([0.3, 0.4], [1e-3], segment_mass=m_se, segment_volume=v_se, load_density=rho_lo)
    with pytest.raises(ValueError):
        de.fit_drag_slope([0.3, 0.4], [1e-3, 2e-3], segment_mass=m_se, segment_volume=v_se)


def test_fig3_script_writes_json_and_figure(tmp_path):
    data = importlib.import_module("reproduce_fig3_drag").main(_dirs(tmp_path))
    saved = json.loads((tmp_path / "json" / "fig3_drag_quick.json").read_text())
    assert saved["ours"]["c_per"] == pytest.approx(data["ours"]["c_per"])
    assert saved["round_trip"]["slope_per"] == pytest.approx(0.41)
    assert (tmp_path / "fig" / "fig3_drag_quick.png").stat().st_size > 0


# ---------------------------------------------------------------- Fig. 4
def test_fig4_curve_landmarks(tmp_path):
    """Y05 Fig. 4: F_a peaks at l0; inactive muscle resists pulling only beyond the relaxed length 0.8 l0."""
    data = importlib.import_module("reproduce_fig4_curves").main(_dirs(tmp_path))
    ours = data["ours"]
    assert ours["F_a_peak_length"] == pytest.approx(1.0, abs=1e-3)
    assert ours["F_p_onset"] == pytest.approx(0.8, abs=1e-3)
    assert ours["F_v"]["-1.0"] == 0.0 and ours["F_v"]["0.0"] == 1.0


# ---------------------------------------------------------------- Figs. 6-7 and the drag balance
@pytest.fixture(scope="module")
def standard_reach():
    return _reach(20)


def test_standard_reach_bend_path_is_almost_straight(standard_reach):
    """Y05 Fig. 7B: the bend point's path is almost straight."""
    bend = bend_point(standard_reach)
    assert bend.path_deviation() < 0.15
    assert bend.start_fraction < 0.3 and bend.end_fraction > 0.9  # from near the base to the tip


def test_standard_reach_velocity_profile_has_three_phases(standard_reach):
    """Y05 Fig. 7C: a decrease, a monotonic increase, then a plateau with a small decrease (not a collapse)."""
    ph = _repro.velocity_phases(bend_point(standard_reach))
    assert ph["phase1_decrease"] > 0
    assert ph["phase1_end_time"] < ph["peak_time"]
    assert ph["phase2_rise"] > 0.2 * ph["peak_velocity"]
    assert ph["phase2_monotonic_fraction"] >= 0.8
    assert 0.6 < ph["phase3_mean_ratio"] < 1.0  # plateau-ish, below the peak
    assert ph["phase3_duration"] > 2 * (ph["peak_time"] - ph["phase1_end_time"])


def test_drag_balance_same_order(standard_reach):
    """Y05: integrated tangential and perpendicular drag have 'almost the same magnitude' (here: within 2x)."""
    result, _ = importlib.import_module("reproduce_drag_balance").balance(standard_reach)
    assert 0.5 < result["run"]["force_integral_ratio_tan_over_per"] < 2.0
    assert 0.5 < result["run"]["work_ratio_tan_over_per"] < 2.0


def test_muscle_models_similar_reach(standard_reach):
    """Y05 Fig. 6C-D: both muscle models give similar reaches (extension within 15%, peak within 25%)."""
    linear = _reach(20, model="linear")
    assert oc.extension_time(linear) == pytest.approx(oc.extension_time(standard_reach), rel=0.15)
    assert bend_point(linear).peak_velocity == pytest.approx(bend_point(standard_reach).peak_velocity, rel=0.25)


# ---------------------------------------------------------------- Fig. 8
def test_40_segment_peak_velocity_within_15_percent_of_20():
    """Y05 Fig. 8C-D: 20 and 40 segments have almost identical maximal velocities (standard reach, 1.3 s).

    Not on smaller arms: with 8-12 segments the peak is the initial posture settling (at 0.1 s),
    37 percent above the 20-segment arm's at 10 segments (docs/reproduction.md).
    """
    bends = [bend_point(_reach(n, 1.3)) for n in (20, 40)]
    assert bends[1].peak_velocity == pytest.approx(bends[0].peak_velocity, rel=0.15)
    assert bends[1].disappear_time > bends[0].disappear_time  # the 40-segment profile is shifted right


@pytest.mark.slow
@pytest.mark.parametrize("ac_t", [0.6, 0.8, 1.2])
def test_40_segment_peak_velocity_within_15_percent_of_20_over_ac_t(ac_t):
    """Y05 Fig. 8C-D over the travel times."""
    peaks = [bend_point(_reach(n, ac_t + 0.5, ac_t=ac_t)).peak_velocity for n in (20, 40)]
    assert peaks[1] == pytest.approx(peaks[0], rel=0.15)


def test_peak_velocity_falls_with_travel_time():
    """Y05 Fig. 8C: ac_t 0.6 s gives the top curve, 1.2 s the bottom one."""
    peaks = [bend_point(_reach(20, 1.5, ac_t=t)).peak_velocity for t in (0.6, 1.2)]
    assert peaks[0] > 1.3 * peaks[1]


def test_bell_front_peaks_higher_and_later():
    """Y05 Fig. 8E: a bell-shaped front gives higher and later peaks than the constant one."""
    const = bend_point(_reach(20, 1.4, ac_t=0.8))
    bell = bend_point(_reach(20, 1.4, ac_t=0.8, profile="bell"))
    assert bell.peak_velocity > 1.1 * const.peak_velocity
    assert bell.peak_velocity_time > const.peak_velocity_time + 0.1


def test_early_termination_makes_a_larger_third_phase_decrease():
    """Y05 Fig. 8F: early termination -> a large decrease in the third phase; no termination -> a plateau."""
    early = _repro.velocity_phases(bend_point(_reach(20, 1.2, ac_t=0.58, termination_position=0.5)))
    full = _repro.velocity_phases(bend_point(_reach(20, 1.2, ac_t=0.58)))
    assert early["phase3_mean_ratio"] < full["phase3_mean_ratio"] - 0.2


@pytest.mark.slow
def test_fig8_script_quick(tmp_path):
    """The script runs its four families through run_sweep and writes the figure."""
    mod = importlib.import_module("reproduce_fig8_velocity_profiles")
    args = _dirs(tmp_path)
    data = mod.main(args)
    assert len(data["ours"]["C"]) == len(mod.QUICK_AC_T)
    assert all(r["status"] == "success" for k in "CDEF" for r in data["ours"][k])
    assert (tmp_path / "fig" / "fig8_velocity_profiles_quick.png").is_file()


# ---------------------------------------------------------------- Fig. 10
@pytest.fixture(scope="module")
def fig10(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fig10")
    return importlib.import_module("reproduce_fig10_muscle_ratios").main(_dirs(tmp))["ours"]


def test_fig10a_length_range(fig10):
    """Y05 Fig. 10A: final length 90-110 percent of the 1:1 length over ratios 0.5-2 (measured 89.5-111.7:
    the ends overshoot the paper's range slightly)."""
    lo, hi = fig10["length_percent_range"]
    assert 87 <= lo <= 92 and 108 <= hi <= 113


def test_fig10a_stronger_longitudinal_shorter(fig10):
    """Y05: larger longitudinal muscle forces -> shorter (and thicker) arms."""
    rows = fig10["longitudinal_to_transverse"]
    lengths = [r["final_length"] for r in rows]
    widths = [r["final_mean_width"] for r in rows]
    assert np.all(np.diff(lengths) < 0)
    assert np.all(np.diff(widths) > 0)


def test_fig10b_dorsal_stronger_curves_dorsally_up(fig10):
    """Y05 Fig. 10B: stronger dorsal muscles -> the arm curves upward (dorsally); stronger ventral -> downward."""
    rows = {r["ratio"]: r for r in fig10["dorsal_to_ventral"]}
    assert rows[2.0]["final_dorsal_turning_rad"] > 0.2
    assert rows[0.5]["final_dorsal_turning_rad"] < -0.2
    assert rows[2.0]["tip_height_above_base"] > 0 > rows[0.5]["tip_height_above_base"]
    assert abs(rows[1.0]["final_dorsal_turning_rad"]) < 0.1


# ---------------------------------------------------------------- Fig. 9
@pytest.mark.slow
def test_fig9_quick_surface(tmp_path):
    """Y05 Fig. 9 (3 x 3): both coefficients zero -> overshoot and the largest difference."""
    data = importlib.import_module("reproduce_fig9_drag_sensitivity").main(_dirs(tmp_path))["ours"]
    combos = data["combinations"]
    assert combos["standard"]["psi"] == 0.0
    zero = combos["c_per=0, c_tan=0"]
    assert zero["psi"] == max(c["psi"] for c in combos.values())
    assert zero["overshoot_deg"] > 10 * combos["standard"]["overshoot_deg"]


def test_drag_fit_refuses_ambiguous_or_empty_data() -> None:
    """Two ways to give the loads' volume that disagree, all-zero velocities, a negative slope."""
    data = {"segment_mass": 0.01, "segment_volume": 9e-6}
    with pytest.raises(ValueError, match="not both"):
        de.fit_drag_slope([0.1, 0.2], [0.01, 0.02], load_volume=[1e-6, 2e-6], load_density=8000.0, **data)
    with pytest.raises(ValueError, match="not all zero"):
        de.fit_drag_slope([0.0, 0.0], [0.01, 0.02], load_density=8000.0, **data)
    with pytest.raises(ValueError, match="slope_per = -0.41"):
        de.drag_coefficients(-0.41)


# ------------------------------------------------------------ curve sensitivity

ROOT = SCRIPTS.parent


def test_curve_sensitivity_json_holds_every_variant_for_every_claim():
    """docs/reproduction/curve_sensitivity.json: all 3 x 3 F_a x F_p combinations, each claim of
    docs/reproduction.md with a value and a boolean verdict for each, the default among them; the table in
    docs/reproduction.md is the JSON's."""
    sens = importlib.import_module("reproduce_curve_sensitivity")
    data = json.loads((ROOT / "docs" / "reproduction" / "curve_sensitivity.json").read_text())
    fields = oc.NonlinearMuscleParameters.__dataclass_fields__
    expected = {
        f"{a}+{p}"
        for a in fields["active_curve"].metadata["choices"]
        for p in fields["passive_curve"].metadata["choices"]
    }
    assert set(data["variants"]) == expected and len(data["variants"]) == 9
    assert data["default_variant"] in expected
    assert [c["claim"] for c in data["claims"]] == list(sens.CLAIMS)
    for claim in data["claims"]:
        assert set(claim["results"]) == expected, claim["claim"]
        for result in claim["results"].values():
            assert isinstance(result["holds"], bool) and result["value"] is not None, claim["claim"]
    assert data["table"] == sens.table(data["claims"], data["variants"])
    assert data["table"] in (ROOT / "docs" / "reproduction.md").read_text()


@pytest.mark.slow
def test_curve_sensitivity_quick_run(tmp_path):
    """The script at its quick size (3 variants, 10 segments, some 100 s) writes every claim for each variant."""
    sens = importlib.import_module("reproduce_curve_sensitivity")
    data = sens.main(_dirs(tmp_path))
    assert len(data["variants"]) == 3
    for claim in data["claims"]:
        assert set(claim["results"]) == set(data["variants"])


# ------------------------------------------------------------ Ctrl-C keeps finished results


def test_calibrate_passive_keeps_its_finished_fits_on_ctrl_c(tmp_path, monkeypatch):
    """An interrupted calibration writes the fits it finished beside its result, which it leaves alone."""
    script = importlib.import_module("calibrate_passive")
    calls = []

    def fit(n, duration, curve, shape=None):
        calls.append(curve)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return {
            "n_segments": n,
            "duration": duration,
            "passive_curve": curve,
            "shape": shape,
            "scale": 1.5,
            "standard_error": 0.1,
            "interval": [1.0, 2.0],
            "distance": 0.07,
            "distance_at_default": 0.1,
        }

    monkeypatch.setattr(script, "fit", fit)
    out = tmp_path / "json"
    out.mkdir()
    (out / "passive_calibration_quick.json").write_text('{"fits": "the committed result"}')
    with pytest.raises(KeyboardInterrupt, match="passive_calibration_quick.partial-"):
        script.main(_dirs(tmp_path))
    (partial,) = out.glob("passive_calibration_quick.partial-*.json")
    assert [f["passive_curve"] for f in json.loads(partial.read_text())] == ["cubic"]
    assert (out / "passive_calibration_quick.json").read_text() == '{"fits": "the committed result"}'


def test_model_effects_keeps_its_finished_sections_on_ctrl_c(tmp_path, monkeypatch):
    """Ctrl-C in the second section keeps the first (the recoil runs) beside the untouched result."""
    script = importlib.import_module("model_effects")
    tiny = oc.simulate(
        oc.ArmParameters(geometry=oc.GeometryParameters(n_segments=3)),
        oc.TravellingWave(ac_a=0.0),
        oc.SolverOptions(duration=0.04, output_step=0.02),
    )
    calls = []

    def simulate(params, wave=None, options=None):
        calls.append(params)
        if len(calls) > 3:  # the recoil section's three runs, then rest_shape's first
            raise KeyboardInterrupt
        return tiny

    monkeypatch.setattr(script.oc, "simulate", simulate)
    out = tmp_path / "json"
    with pytest.raises(KeyboardInterrupt, match="model_effects_quick.partial-"):
        script.main(_dirs(tmp_path))
    (partial,) = out.glob("model_effects_quick.partial-*.json")
    kept = json.loads(partial.read_text())
    assert set(kept) <= {"recoil", "rest_shape"} and not kept.get("rest_shape")  # the one begun holds nothing
    assert set(kept["recoil"]) == {"nonlinear", "linear", "nonlinear_rest_initial"}
    assert not (out / "model_effects_quick.json").exists()


def _agrees(text: str, value: float) -> bool:
    """A number as written in the docs is the JSON's value rounded to the digits it shows."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(float(text) - value) <= 0.5 * 10.0**-decimals * (1 + 1e-9)


def test_passive_calibration_table_in_docs_is_its_json():
    """docs/model.md's calibration table (scale, standard error, 10% interval, D at the fit and at scale 1) shows
    docs/reproduction/passive_calibration.json's numbers, rounded, row by row in the JSON's order."""
    import re

    fits = json.loads((ROOT / "docs" / "reproduction" / "passive_calibration.json").read_text())["fits"]
    text = (ROOT / "docs" / "model.md").read_text()
    start = text.index("| passive curve | fitted scale |")
    rows = [line for line in text[start:].splitlines()[2:] if line.strip().startswith("|")][: len(fits)]
    assert len(rows) == len(fits)
    number = r"[0-9]+(?:\.[0-9]+)?"
    for row, fit in zip(rows, fits, strict=True):
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        assert fit["passive_curve"] in cells[0], (row, fit["passive_curve"])
        scale = re.match(number, cells[1]).group(0)
        low, high = re.fullmatch(rf"({number})-({number})", cells[3]).groups()
        checks = [
            (scale, fit["scale"]),
            (cells[2], fit["standard_error"]),
            (low, fit["interval"][0]),
            (high, fit["interval"][1]),
            (cells[4].removesuffix(" L"), fit["distance"]),
            (cells[5].removesuffix(" L"), fit["distance_at_default"]),
        ]
        for shown, value in checks:
            assert _agrees(shown, value), (row, shown, value)


def test_model_effect_tables_in_docs_are_their_json():
    """docs/model.md's passive-recoil table (tip x, y [L] and straightness by time) and its table of each default
    against the literal Eq. 10 model show docs/reproduction/model_effects.json's numbers, rounded."""
    import re

    effects = json.loads((ROOT / "docs" / "reproduction" / "model_effects.json").read_text())
    text = (ROOT / "docs" / "model.md").read_text()

    def table(header: str) -> list[list[str]]:
        start = text.index(header)
        lines = text[start:].splitlines()
        body = []
        for line in lines[2:]:
            if not line.startswith("|"):
                break
            body.append([c.strip() for c in line.strip().strip("|").split("|")])
        return body

    recoil_rows = table("| run | 0 s | 0.2 s |")
    names = {
        "nonlinear (default)": "nonlinear",
        "linear": "linear",
        "nonlinear, rest_shape = initial": "nonlinear_rest_initial",
    }
    times = ["0", "0.2", "0.4", "0.6", "0.8", "1", "1.5"]
    assert [r[0] for r in recoil_rows] == list(names)
    for row in recoil_rows:
        by_time = effects["recoil"][names[row[0]]]["by_time"]
        for t, cell in zip(times, row[1:], strict=True):
            x, y, s = re.fullmatch(r"\(([-+0-9.]+), ([-+0-9.]+)\) ([0-9.]+)", cell).groups()
            got = by_time[t]
            shown = (x, got["tip_x"]), (y, got["tip_y"]), (s, got["straightness"])
            assert all(_agrees(a, b) for a, b in shown), (row[0], t, cell)

    defaults = effects["defaults_vs_literal_eq10"]["effects"]
    rows = table("| against the literal Eq. 10 model |")
    assert {r[0] for r in rows} == set(defaults)
    for name, whole, mid in rows:
        assert _agrees(whole.removesuffix(" L"), defaults[name]["max"]), name
        assert _agrees(mid.removesuffix(" L"), defaults[name]["at_0.44"]), name
