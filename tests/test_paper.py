"""Section 5 reproduction: study definitions, trend verdicts on synthetic numbers, --quick end to end."""
from __future__ import annotations

import json
import math

import pytest

from bearing_model import paper
from bearing_model.paper import STUDIES, TRENDS, PaperStudy, PointRow, StudyTable, Trend, evaluate_trend
from bearing_model.studies import build_case

DEC = Trend("d", "s", "sigma_v", "decreasing", "falls", "test")
INC = Trend("i", "s", "sigma_v", "increasing", "rises", "test")
MIN06 = Trend("m", "s", "sigma_v", "minimum_at", "lowest at 0.06 mm", "test", at=0.06e-3)
FLAT = Trend("f", "s", "max_land_force", "flat", "independent", "test")
X6 = [50.0, 75.0, 100.0, 200.0, 300.0, 400.0]
PD = [0.03e-3, 0.045e-3, 0.06e-3, 0.075e-3, 0.09e-3, 0.12e-3]


# --------------------------------------------------------------------------- definitions
def test_five_studies_as_in_section_5():
    keys = [s.key for s in STUDIES]
    assert keys == ["axial_load", "radial_load", "radial_clearance", "gap_ratio_pocket", "gap_ratio_guide"]
    ax, rad, cl, gp, gg = STUDIES
    assert ax.values == (50.0, 75.0, 100.0, 200.0, 300.0, 400.0) and ax.base["operating.radial_load"] == 0.0
    assert rad.values == (0.0, 400.0, 800.0, 1200.0, 1600.0, 2000.0) and rad.base["operating.axial_load"] == 2000.0
    assert min(cl.values) <= 0.03e-3 and max(cl.values) >= 0.12e-3 and 0.06e-3 in cl.values
    for s in STUDIES:
        assert s.base["operating.shaft_speed_rpm"] == 20000.0
    for s in (cl, gp, gg):
        assert s.base["operating.axial_load"] == 2000.0 and s.base["operating.radial_load"] == 800.0
    assert [s.orbit_figure for s in STUDIES] == [12, 14, 16, 18, 20]
    assert [s.trend_figure for s in STUDIES] == [13, 15, 17, 19, 21]
    assert {t.study for t in TRENDS} <= set(keys)


def test_gap_ratio_studies_set_the_gaps_as_the_paper():
    gp, gg = paper.study_by_key("gap_ratio_pocket"), paper.study_by_key("gap_ratio_guide")
    c = build_case({**gp.base, gp.parameter: 0.6})
    assert c.spec.cage.pocket_clearance == pytest.approx(0.24e-3)
    assert c.spec.cage.guide_clearance == pytest.approx(0.24e-3 / 0.6)
    c = build_case({**gg.base, gg.parameter: 0.6})
    assert c.spec.cage.guide_clearance == pytest.approx(0.40e-3)
    assert c.spec.cage.pocket_clearance == pytest.approx(0.40e-3 * 0.6)
    # ratio 0.2 with pocket 0.24 mm needs a 1.2 mm guide gap: impossible in this cage geometry
    with pytest.raises(ValueError, match="cage.guide_clearance"):
        build_case({**gp.base, gp.parameter: 0.2})


def test_unknown_study_key():
    with pytest.raises(ValueError, match="unknown study 'nope'"):
        paper.study_by_key("nope")


# --------------------------------------------------------------------------- verdicts
def test_decreasing_series_recognised():
    r = evaluate_trend(DEC, X6, [0.9, 0.7, 0.6, 0.4, 0.35, 0.3])
    assert r["verdict"] == "reproduced" and r["spearman_rho"] == pytest.approx(-1.0)
    # the same series against "increasing" is not reproduced
    assert evaluate_trend(INC, X6, [0.9, 0.7, 0.6, 0.4, 0.35, 0.3])["verdict"] == "not reproduced"


def test_noisy_and_weak_trends():
    # one swap in six: rho = 1 - 6*2/(6*35) = 0.943 -> still reproduced
    r = evaluate_trend(INC, X6, [0.1, 0.3, 0.2, 0.4, 0.5, 0.6])
    assert r["spearman_rho"] == pytest.approx(1 - 12 / 210) and r["verdict"] == "reproduced"
    # weak: rho = 0.6 -> partly
    r = evaluate_trend(INC, X6, [0.3, 0.1, 0.5, 0.2, 0.6, 0.4])
    assert 0.4 <= r["spearman_rho"] < 0.8 and r["verdict"] == "partly"


def test_constant_output_does_not_reproduce_a_monotone_trend():
    r = evaluate_trend(DEC, X6, [0.0] * 6)
    assert r["verdict"] == "not reproduced" and "constant" in r["evidence"]


def test_too_few_points_not_testable():
    r = evaluate_trend(DEC, X6, [0.5, None, None, None, None, 0.2], all_x=X6)
    assert r["verdict"] == "not testable" and r["n"] == 2
    assert "not usable (invalid/failed/diverged): 75, 100, 200, 300" in r["evidence"]
    assert r["missing_x"] == [75.0, 100.0, 200.0, 300.0]


def test_minimum_at_006_recognised():
    y = [0.8, 0.6, 0.3, 0.5, 0.7, 0.9]
    r = evaluate_trend(MIN06, PD, y, x_factor=1e3, x_unit="mm")
    assert r["verdict"] == "reproduced" and r["argmin_x"] == pytest.approx(0.06e-3)
    assert "0.06 mm" in r["evidence"]
    # minimum elsewhere, 0.06 second lowest within 10 %: partly; far above: not reproduced
    assert evaluate_trend(MIN06, PD, [0.8, 0.31, 0.33, 0.5, 0.7, 0.9])["verdict"] == "partly"
    assert evaluate_trend(MIN06, PD, [0.8, 0.2, 0.5, 0.6, 0.7, 0.9])["verdict"] == "not reproduced"
    # 0.06 highest although all values within 10 %: not reproduced
    assert evaluate_trend(MIN06, PD, [0.50, 0.51, 0.54, 0.52, 0.51, 0.50])["verdict"] == "not reproduced"


def test_minimum_at_edge_and_fallback_for_an_impossible_point():
    tr = Trend("r", "s", "sigma_v", "minimum_at", "best at 0.2", "test", at=0.2, at_fallback=True)
    xs = [0.25, 0.4, 0.6, 0.8, 1.0, 1.2]
    r = evaluate_trend(tr, xs, [0.2, 0.3, 0.35, 0.4, 0.5, 0.6], all_x=[0.2] + xs, invalid_x=[0.2])
    assert r["verdict"] == "reproduced" and r["judged_at"] == 0.25 and "impossible" in r["evidence"]
    # without the fallback the missing 0.2 point makes it untestable
    tr2 = Trend("r", "s", "sigma_v", "minimum_at", "best at 0.2", "test", at=0.2)
    assert evaluate_trend(tr2, xs, [0.2, 0.3, 0.35, 0.4, 0.5, 0.6], all_x=[0.2] + xs,
                          invalid_x=[0.2])["verdict"] == "not testable"
    # a 0.2 point that ran but failed is not replaced by the fallback
    assert evaluate_trend(tr, xs, [0.2, 0.3, 0.35, 0.4, 0.5, 0.6], all_x=[0.2] + xs)["verdict"] == "not testable"


def test_flat_trend():
    assert evaluate_trend(FLAT, PD, [40, 42, 39, 41, 43, 40])["verdict"] == "reproduced"
    assert evaluate_trend(FLAT, PD, [40, 50, 45, 60, 55, 50])["verdict"] == "partly"
    r = evaluate_trend(FLAT, PD, [15, 25, 40, 55, 60, 70])
    assert r["verdict"] == "not reproduced" and r["relative_spread"] > 1.0


def test_spearman_ties_and_degenerate():
    assert paper.spearman([1, 2, 3], [5, 5, 5]) is None
    assert paper.spearman([1, 2], [1, 2]) is None
    assert paper.spearman([1, 2, 3, 4], [1, 2, 2, 3]) == pytest.approx(0.9486832980505138)


def _table(study: PaperStudy, rows):
    return StudyTable(study=study, rows=rows, out_dir=None, duration=0.1, output_interval=1e-4)


def test_evaluate_trends_on_tables_leaves_out_failed_and_resting_points():
    ax = paper.study_by_key("axial_load")
    rows = [PointRow(v, "done", result_status="ok", sigma_v=s, max_land_force=f, mean_whirl_speed=w)
            for v, s, f, w in zip(ax.values, [3.0, 0.8, 0.6, 0.5, 0.4, 0.3], [50, 40, 30, 20, 10, 5],
                                  [1e-9, 0.01, 0.01, 0.01, 0.01, 0.01])]
    rows[3] = PointRow(200.0, "done", result_status="diverged at t=0.01 s: penetration", sigma_v=9.0,
                       max_land_force=500.0, mean_whirl_speed=0.01)
    out = {r["key"]: r for r in paper.evaluate_trends({"axial_load": _table(ax, rows)})}
    s = out["sigma_v_vs_axial"]
    assert s["x"] == [75.0, 100.0, 300.0, 400.0]  # 50 N at rest, 200 N diverged
    assert s["at_rest_x"] == [50.0] and s["missing_x"] == [200.0]
    assert s["verdict"] == "reproduced"
    f = out["land_force_vs_axial"]
    assert f["x"] == [50.0, 75.0, 100.0, 300.0, 400.0] and f["verdict"] == "reproduced"
    assert out["sigma_v_vs_radial"]["verdict"] == "not testable"  # study not run
    md = paper.trends_markdown(list(out.values()), {"axial_load": _table(ax, rows)})
    assert "| sigma_v decreases with axial load (Fr = 0) |" in md and "**reproduced**" in md
    assert "cage at rest" in md and "diverged" in md


# --------------------------------------------------------------------------- end to end
def test_quick_end_to_end(tmp_path):
    from bearing_model.cli import main

    out = tmp_path / "paper"
    code = main(["paper", "--quick", "--out", str(out), "--no-progress", "--workers", "2"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["command"] == "paper" and summary["quick"] is True
    assert {t["key"] for t in summary["trends"]} == {t.key for t in TRENDS}
    assert all(t["verdict"] in ("reproduced", "partly", "not reproduced", "not testable") for t in summary["trends"])
    trends = json.loads((out / "trends.json").read_text())
    assert len(trends["trends"]) == len(TRENDS)
    md = (out / "trends.md").read_text()
    assert "| trend (paper) | source | verdict | evidence | orbit classes along the sweep |" in md
    for st in STUDIES:
        d = out / st.key
        assert (d / f"fig{st.orbit_figure:02d}_orbits.png").stat().st_size > 5000
        assert (d / f"fig{st.trend_figure:02d}_sigma_v_force.png").stat().st_size > 5000
        lines = (d / "table.csv").read_text().splitlines()
        assert len(lines) == 1 + 3
    # the impossible point (ratio 0.2, pocket 0.24 mm) is recorded, the rest ran
    rows = trends["studies"]["gap_ratio_pocket"]["points"]
    assert rows[0]["value"] == 0.2 and rows[0]["status"] == "invalid"
    assert "cage.guide_clearance" in rows[0]["error"]
    assert all(r["status"] == "done" for r in rows[1:])
    for key in ("radial_load", "radial_clearance", "gap_ratio_guide"):
        for r in trends["studies"][key]["points"]:
            assert r["status"] == "done"
            assert r["sigma_v"] is None or math.isfinite(r["sigma_v"])


def test_block_error_says_whether_the_minimum_is_significant():
    y = [0.8, 0.6, 0.3, 0.5, 0.7, 0.9]
    r = evaluate_trend(MIN06, PD, y, y_err=[0.01] * 6)
    assert r["verdict"] == "reproduced" and r["margin"] == pytest.approx(0.2) and r["margin_significant"]
    r = evaluate_trend(MIN06, PD, y, y_err=[0.2] * 6)
    assert r["verdict"] == "reproduced" and not r["margin_significant"] and "NOT significant" in r["evidence"]
    r = evaluate_trend(DEC, X6, [0.9, 0.7, 0.6, 0.4, 0.35, 0.3], y_err=[0.01, 0.02, 0.03, 0.04, 0.05, 0.06])
    assert r["median_error"] == pytest.approx(0.035)
