"""Tests of the Gupta solid-lubricant traction law (paper Eq. 1, Eq. 2, Table 1).

Reference values are written out here, not taken from the module: Table 1 as printed in the
paper, Eq. (1) re-implemented, the per-coefficient regression errors of physics.md section 2.
"""

import json
import math
import time

import numpy as np
import pytest

from bearing_model import traction as tr

# Table 1 of the paper, as printed: load N, A, B, C, D.
TABLE1 = [
    (70.0, -0.0299, 0.0982, 5.1642, 0.0299),
    (140.0, -0.0238, 0.0787, 4.2853, 0.0239),
    (230.0, -0.0215, 0.0315, 6.0399, 0.0215),
    (390.0, -0.0176, 0.0520, 3.3555, 0.0178),
]


def gupta(u, A, B, C, D):
    """Eq. (1), written independently of the module."""
    return [(A + B * x) * math.exp(-C * x) + D for x in u]


def table1_errors(law, u):
    """Max relative error of law against each Table 1 curve on speeds u (independent)."""
    out = []
    for load, A, B, C, D in TABLE1:
        ref = np.array(gupta(u, A, B, C, D))
        fit = np.array([law.mu(x, load) for x in u])
        out.append(float(np.max(np.abs(fit - ref) / ref)))
    return out


ERROR_SPEEDS = sorted(set(np.linspace(0.16, 4.0, 400).tolist()) | {0.16, 0.32, 0.48, 0.64, 0.8, 1.6, 4.0})


@pytest.fixture(scope="module")
def law():
    return tr.default_traction_law()


# ---------------------------------------------------------------------------------- Eq. (1)


def test_eq1_at_zero_slip_is_A_plus_D():
    assert tr.eq1_mu(0.0, -0.03, 0.1, 5.0, 0.0312) == pytest.approx(-0.03 + 0.0312, abs=1e-17)
    assert tr.mu_from_coeffs(0.0, -0.03, 0.1, 5.0, 0.0312) == pytest.approx(0.0012, abs=1e-17)
    for load, A, B, C, D in TABLE1:
        row = next(r for r in tr.load_table1() if r.load_N == load)
        assert row.mu(0.0) == pytest.approx(A + D, abs=1e-17)


def test_eq1_is_even_in_sliding_speed():
    u = np.linspace(0.0, 4.0, 17)
    args = (-0.0299, 0.0982, 5.1642, 0.0299)
    np.testing.assert_array_equal(tr.eq1_mu(-u, *args), tr.eq1_mu(u, *args))


def test_table1_coefficients_reproduce():
    rows = tr.load_table1()
    assert [(r.load_N, r.A, r.B, r.C, r.D) for r in rows] == TABLE1
    u = [0.16, 0.8, 4.0]
    for r, (load, A, B, C, D) in zip(rows, TABLE1):
        np.testing.assert_allclose(r.mu(u), gupta(u, A, B, C, D), rtol=1e-15)
    # the paper's description: mu rises then falls slightly, falls with load
    peaks = [max(gupta(np.linspace(0, 4, 401), *row[1:])) for row in TABLE1]
    assert peaks == sorted(peaks, reverse=True)


# ------------------------------------------------------------------- per-load Eq. (1) fit


@pytest.mark.parametrize("sampling", ["dense", "test_speeds"])
def test_eq1_fit_recovers_table1_curves(sampling):
    speeds = None if sampling == "dense" else tr.TEST_SPEEDS_M_S
    fits = tr.fit_eq1_per_load(tr.table1_curves(speeds))
    assert [f.load_N for f in fits] == [row[0] for row in TABLE1]
    for fit, (load, A, B, C, D) in zip(fits, TABLE1):
        ref = np.array(gupta(ERROR_SPEEDS, A, B, C, D))
        np.testing.assert_allclose(fit.mu(ERROR_SPEEDS), ref, rtol=1e-6)
        np.testing.assert_allclose(fit.as_tuple(), (A, B, C, D), rtol=1e-5)


def test_eq1_fit_with_noise_and_a_far_start():
    rng = np.random.default_rng(7)
    u = np.linspace(0.0, 4.0, 25)
    true = (-0.02, 0.5, 20.0, 0.02)  # sharp peak at 0.05 m/s, far from Table 1's shapes
    m = np.array(gupta(u, *true)) * (1.0 + 0.002 * rng.standard_normal(u.size))
    fit = tr.fit_eq1(u, m, 100.0)
    assert fit.C == pytest.approx(20.0, rel=0.05)
    ref = np.array(gupta(ERROR_SPEEDS, *true))
    assert np.max(np.abs(fit.mu(ERROR_SPEEDS) / ref - 1)) < 0.01


# ------------------------------------------------------------------------------- Eq. (2) fit


def test_eq2_direct_fit_within_5_percent_per_load(law):
    errors = table1_errors(law, ERROR_SPEEDS)
    assert max(errors) < 0.05, errors
    # and the module's own report agrees with this independent evaluation
    report = {r["load_N"]: r["max_rel_error"] for r in tr.fit_report(law)["per_load"]}
    for (load, *_), e in zip(TABLE1, errors):
        assert report[load] == pytest.approx(e, rel=1e-9)


def test_direct_fit_beats_per_coefficient_regression(law):
    regression = tr.fit_eq2_regression(tr.load_table1())
    direct = max(table1_errors(law, ERROR_SPEEDS))
    regressed = max(table1_errors(regression, ERROR_SPEEDS))
    assert direct < regressed
    # free eight-constant fit too
    free = tr.fit_eq2_direct(tr.table1_curves(), zero_at_rest=False)
    assert max(table1_errors(free, ERROR_SPEEDS)) < regressed


def test_regression_matches_physics_notes():
    """physics.md section 2: per-coefficient regression gives 1.2 / 2.6 / 7.1 / 5.8 % max
    relative error at 70 / 140 / 230 / 390 N (that grid starts near 0.01 m/s)."""
    regression = tr.fit_eq2_regression(tr.load_table1())
    errors = table1_errors(regression, np.linspace(0.01, 4.0, 2000))
    np.testing.assert_allclose(np.array(errors) * 100, [1.2, 2.6, 7.1, 5.8], atol=0.06)
    # A and D exponents ~ -0.30
    assert regression.A1 == pytest.approx(-0.30, abs=0.02)
    assert regression.D1 == pytest.approx(-0.30, abs=0.02)


def test_default_law_zero_at_rest_and_load_trend(law):
    assert law.A0 == -law.D0 and law.A1 == law.D1
    for W in (5.0, 15.0, 70.0, 230.0, 600.0, 2000.0):
        assert law.mu(0.0, W) == 0.0
    # traction falls with load (paper Section 2) in the calibrated range
    mus = [law.mu(1.0, W) for W in (70.0, 140.0, 230.0, 390.0)]
    assert mus == sorted(mus, reverse=True)


def test_geometry_choice_does_not_change_mu():
    """The tribometer radius changes only X0 and Wbar, never mu(dU, W)."""
    s_ball = tr.tribometer_wbar_scale(radius="ball")
    assert s_ball == pytest.approx(4.0 * tr.DEFAULT_WBAR_SCALE_N, rel=1e-14)
    a = tr.default_traction_law()
    b = tr.fit_eq2_direct(tr.table1_curves(), wbar_scale_N=s_ball)
    u, W = np.meshgrid(np.linspace(0.0, 4.0, 41), [15.0, 70.0, 200.0, 390.0, 600.0])
    np.testing.assert_allclose(b.mu(u, W), a.mu(u, W), rtol=1e-5, atol=1e-9)
    for x in "ABCD":
        assert getattr(b, x + "1") == pytest.approx(getattr(a, x + "1"), abs=1e-4)


def test_wbar_scale_value():
    e_star = 1.0 / (2 * (1 - 0.28**2) / 200e9)
    assert e_star == pytest.approx(108.5e9, rel=1e-3)
    assert tr.DEFAULT_WBAR_SCALE_N == pytest.approx(e_star * (7.938e-3 / 4) ** 2, rel=1e-14)
    law = tr.default_traction_law()
    assert law.wbar_scale_N == tr.DEFAULT_WBAR_SCALE_N
    assert law.load_range_N == pytest.approx((70.0, 390.0), rel=1e-14)


def test_eq2_fit_needs_two_loads():
    c = tr.table1_curves()
    one = tr.CurveSet(c.loads_N[:1], c.sliding_speed_m_s[:1], c.traction_coefficient[:1])
    with pytest.raises(ValueError, match=">= 2 different loads"):
        tr.fit_eq2_direct(one)


def test_default_law_fit_is_fast():
    tr.default_traction_law.cache_clear()
    t0 = time.perf_counter()
    tr.default_traction_law()
    assert time.perf_counter() - t0 < 0.5
    assert tr.default_traction_law() is tr.default_traction_law()


# ----------------------------------------------------------------------------- CSV round trip


def synthetic_curves(truth, noise, seed=0):
    loads = (50.0, 100.0, 200.0, 400.0)
    u = np.union1d(tr.TEST_SPEEDS_M_S, [0.08, 0.24, 1.0, 2.4, 3.2])
    rng = np.random.default_rng(seed)
    mus = tuple(
        np.maximum(truth.mu(u, W) * (1.0 + noise * rng.standard_normal(u.size)), 0.0)
        for W in loads
    )
    return tr.CurveSet(loads, tuple(u for _ in loads), mus, "synthetic")


def test_csv_round_trip_exact(tmp_path, law):
    path = tr.write_ball_disc_csv(tmp_path / "exact.csv", synthetic_curves(law, 0.0))
    back = tr.fit_eq2_direct(tr.read_ball_disc_csv(path))
    for name, value in law.constants.items():
        assert getattr(back, name) == pytest.approx(value, rel=1e-6), name
    assert back.load_range_N == pytest.approx((50.0, 400.0))


@pytest.mark.parametrize("seed", [0, 3, 7])
def test_csv_round_trip_with_noise(tmp_path, law, seed):
    """0.5 % multiplicative noise: curves recovered within 1.5 % on [0.16, 4] m/s at every
    load, the A/D exponent within 0.02 (B and C trade off, so their constants are looser)."""
    path = tr.write_ball_disc_csv(tmp_path / "noisy.csv", synthetic_curves(law, 0.005, seed))
    curves = tr.read_ball_disc_csv(path)
    back = tr.fit_eq2_direct(curves)
    u = np.array(ERROR_SPEEDS)
    for W in curves.loads_N:
        assert np.max(np.abs(back.mu(u, W) / law.mu(u, W) - 1)) < 0.015
    assert back.D1 == pytest.approx(law.D1, abs=0.02)
    report = tr.fit_report(curves=curves)
    assert report["worst_max_rel_error"] < 0.03  # against the noisy data themselves
    json.dumps(report)


def test_csv_comments_blank_lines_extra_columns_any_order(tmp_path):
    text = "# a comment\n\nrun,traction_coefficient,load_N,sliding_speed_m_s\n"
    for i, u in enumerate([0.0, 0.5, 1.0, 2.0]):
        text += f"r{i},{0.02 * (1 - math.exp(-3 * u)):.6f},100,{u}\n"
        text += f"s{i},{0.015 * (1 - math.exp(-3 * u)):.6f},300,{u}\n"
    path = tmp_path / "ok.csv"
    path.write_text(text)
    c = tr.read_ball_disc_csv(path)
    assert c.loads_N == (100.0, 300.0)
    np.testing.assert_array_equal(c.sliding_speed_m_s[0], [0.0, 0.5, 1.0, 2.0])


# ----------------------------------------------------------------------------- malformed CSV

GOOD_ROWS = ["100,0.0,0.0", "100,0.5,0.02", "100,1.0,0.021", "100,2.0,0.02"]
HEADER = "load_N,sliding_speed_m_s,traction_coefficient"


@pytest.mark.parametrize(
    "lines, pattern",
    [
        (["load_N,sliding_speed_m_s,mu"] + GOOD_ROWS, r"line 1: missing column\(s\) 'traction_coefficient'"),
        ([HEADER, "100,0.0,0.0", "100,abc,0.02"] + GOOD_ROWS[2:], r"line 3, column 'sliding_speed_m_s': 'abc' is not a number"),
        ([HEADER, "100,0.0,"] + GOOD_ROWS[1:], r"line 2, column 'traction_coefficient': empty cell"),
        ([HEADER] + GOOD_ROWS[:3] + ["-100,2.0,0.02"], r"line 5, column 'load_N': negative load"),
        ([HEADER] + GOOD_ROWS[:3] + ["0,2.0,0.02"], r"line 5, column 'load_N': zero load"),
        ([HEADER, "100,-0.5,0.02"] + GOOD_ROWS[1:], r"line 2, column 'sliding_speed_m_s': negative speed"),
        ([HEADER] + GOOD_ROWS[:3] + ["100,2.0,2.5"], r"line 5, column 'traction_coefficient': 2.5 is outside \[0, 1\)"),
        ([HEADER] + GOOD_ROWS[:3] + ["100,2.0,nan"], r"line 5, column 'traction_coefficient': 'nan' is not finite"),
        ([HEADER] + GOOD_ROWS[:3], r"load 100 N \(line\(s\) 2, 3, 4\) has 3 point\(s\).*expected >= 4"),
        ([HEADER] + GOOD_ROWS[:3] + ["100,1.0,0.02"], r"4 point\(s\) at 3 distinct sliding speed\(s\)"),
        ([HEADER] + GOOD_ROWS[:3] + ["100,2.0"], r"line 5: expected 3 comma-separated fields"),
        ([HEADER], r"header on line 1 but no data rows"),
        (["# only a comment"], r"no header found"),
        ([HEADER + ",load_N"] + [r + ",1" for r in GOOD_ROWS], r"line 1: column 'load_N' appears twice"),
    ],
    ids=[
        "missing-column", "non-numeric", "empty-cell", "negative-load", "zero-load",
        "negative-speed", "percent", "nan", "too-few-points", "too-few-speeds",
        "short-row", "no-rows", "no-header", "duplicate-column",
    ],
)
def test_malformed_csv_names_file_line_column(tmp_path, lines, pattern):
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=pattern) as err:
        tr.read_ball_disc_csv(path)
    assert str(path) in str(err.value)


def test_malformed_csv_line_numbers_count_comments(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("# header comment\n" + HEADER + "\n\n100,0.0,0.0\n100,x,0.02\n")
    with pytest.raises(ValueError, match=r"line 5, column 'sliding_speed_m_s'"):
        tr.read_ball_disc_csv(path)


# ------------------------------------------------------------------------------ extrapolation


def test_clamp_holds_the_calibrated_ends(law):
    clamp = law.replace(extrapolation="clamp")
    u = np.linspace(0.0, 4.0, 41)
    for W, end in ((15.0, 70.0), (1.0, 70.0), (600.0, 390.0), (5000.0, 390.0)):
        np.testing.assert_array_equal(clamp.mu(u, W), clamp.mu(u, end))
    for W in (70.0, 100.0, 390.0):  # inside: both modes agree
        np.testing.assert_array_equal(clamp.mu(u, W), law.mu(u, W))


def test_power_law_continues_eq2(law):
    assert law.extrapolation == "power"
    for W in (15.0, 600.0):
        wbar = W / law.wbar_scale_N
        A, B, C, D = law.coefficients(W)
        assert A == pytest.approx(law.A0 * wbar**law.A1, rel=1e-14)
        assert B == pytest.approx(law.B0 * wbar**law.B1, rel=1e-14)
        assert C == pytest.approx(law.C0 * wbar**law.C1, rel=1e-14)
        assert D == pytest.approx(law.D0 * wbar**law.D1, rel=1e-14)
    # light load: more traction than at 70 N (mu ~ W^-0.29); heavy load: less than at 390 N
    assert law.mu(4.0, 15.0) > law.mu(4.0, 70.0) * (70 / 15) ** 0.25
    assert law.mu(4.0, 600.0) < law.mu(4.0, 390.0)


@pytest.mark.parametrize("mode", ["power", "clamp"])
def test_no_contact_load_is_finite(law, mode):
    m = law.replace(extrapolation=mode)
    assert m.coefficients(0.0) == m.coefficients(70.0)
    assert m.coefficients(-3.0) == m.coefficients(70.0)
    assert math.isnan(m.mu(1.0, math.nan))


def test_scale_multiplies_mu(law):
    half = law.replace(scale=0.5)
    u, W = np.linspace(0, 4, 9), np.array([[20.0], [200.0]])
    np.testing.assert_allclose(half.mu(u, W), 0.5 * law.mu(u, W), rtol=1e-15)
    A, B, C, D = half.coefficients(200.0)
    assert C == law.coefficients(200.0)[2]
    assert tr.eq1_mu(1.3, A, B, C, D) == pytest.approx(half.mu(1.3, 200.0), rel=1e-15)


# ------------------------------------------------------------------------- law & kernels


def test_law_validation(law):
    with pytest.raises(ValueError, match="B1 must be finite"):
        law.replace(B1=math.nan)
    with pytest.raises(ValueError, match="wbar_scale_N must be > 0"):
        law.replace(wbar_scale_N=0.0)
    with pytest.raises(ValueError, match="wbar_min <= wbar_max"):
        law.replace(wbar_min=law.wbar_max * 2)
    with pytest.raises(ValueError, match="C0 must be > 0"):
        law.replace(C0=-1.0)
    with pytest.raises(ValueError, match="extrapolation must be one of"):
        law.replace(extrapolation="linear")
    with pytest.raises(ValueError, match="scale must be >= 0"):
        law.replace(scale=-0.1)
    with pytest.raises(TypeError):
        law.replace(A0="0.1")
    with pytest.raises(dataclasses_frozen_error()):
        law.A0 = 1.0


def dataclasses_frozen_error():
    import dataclasses

    return dataclasses.FrozenInstanceError


def test_to_array_layout(law):
    a = law.to_array()
    assert a.dtype == np.float64 and a.shape == (tr.LAW_ARRAY_LENGTH,) == (13,)
    np.testing.assert_array_equal(a[:8], [law.constants[n] for n in tr.EQ2_CONSTANT_NAMES])
    assert tuple(a[8:11]) == (law.wbar_scale_N, law.wbar_min, law.wbar_max)
    assert a[11] == 1.0 and law.replace(extrapolation="clamp").to_array()[11] == 0.0
    assert a[12] == 1.0
    assert tr.TractionLaw.from_array(a) == law
    with pytest.raises(ValueError, match="flag must be 0 or 1"):
        tr.TractionLaw.from_array(np.r_[a[:11], 2.0, 1.0])


@pytest.mark.parametrize("mode, scale", [("power", 1.0), ("clamp", 1.0), ("power", 0.7)])
def test_kernels_agree_with_numpy(law, mode, scale):
    m = law.replace(extrapolation=mode, scale=scale)
    arr = m.to_array()
    rng = np.random.default_rng(1)
    dU = np.r_[0.0, -0.3, rng.uniform(-1.0, 5.0, 300)]
    W = np.r_[0.0, 70.0, rng.uniform(-5.0, 900.0, 300), 390.0]
    for w in W:
        ref = m.coefficients(w)
        got = tr.coeffs_kernel(w, arr)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=0.0)
        mus_np = m.mu(dU, w)
        mus_k = np.array([tr.mu_kernel(u, w, arr) for u in dU])
        np.testing.assert_allclose(mus_k, mus_np, rtol=1e-12, atol=1e-15)
        mus_c = np.array([tr.mu_from_coeffs(u, *got) for u in dU])
        np.testing.assert_allclose(mus_c, mus_np, rtol=1e-12, atol=1e-15)
        # a bearing contact with its own E* R^2 (inner race, ~993 kN)
        s_c = 993e3
        np.testing.assert_allclose(
            tr.coeffs_kernel_wbar(w / s_c, arr), m.coefficients(w, wbar_scale_N=s_c),
            rtol=1e-12, atol=0.0,
        )


def test_contact_scale_reads_eq2_by_wbar(law):
    """mu(dU, W, wbar_scale_N=S_c) is the tribometer's mu at the load of equal Wbar."""
    s_c = 2.2e6  # an outer-race contact's E* R^2
    for Q in (30.0, 300.0, 1500.0):
        W_equivalent = Q * law.wbar_scale_N / s_c
        assert law.mu(0.7, Q, wbar_scale_N=s_c) == pytest.approx(law.mu(0.7, W_equivalent), rel=1e-14)
        assert law.coefficients(Q, s_c) == pytest.approx(law.coefficients_at_wbar(Q / s_c), rel=1e-15)


def test_numpy_mu_vectorises(law):
    u = np.linspace(0, 4, 7)
    W = np.array([[30.0], [100.0], [500.0]])
    grid = law.mu(u, W)
    assert grid.shape == (3, 7)
    for i in range(3):
        for j in range(7):
            assert grid[i, j] == law.mu(u[j], W[i, 0])
    assert isinstance(law.mu(0.5, 100.0), float)


# ------------------------------------------------------------------------------ the report


def test_fit_report(law):
    r = tr.fit_report()
    json.dumps(r)
    assert set(r["eq2_constants"]) == set(tr.EQ2_CONSTANT_NAMES)
    assert r["eq2_constants"] == law.constants
    assert r["wbar_scale_N"] == tr.DEFAULT_WBAR_SCALE_N
    assert [p["load_N"] for p in r["per_load"]] == [row[0] for row in TABLE1]
    for p in r["per_load"]:
        assert {"load_N", "max_rel_error", "rms_rel_error", "wbar"} <= set(p)
        assert 0 < p["rms_rel_error"] <= p["max_rel_error"] < 0.05
    assert r["worst_max_rel_error"] == max(p["max_rel_error"] for p in r["per_load"])
    assert "0.16" in r["error_definition"]
    assert r["extrapolation"]["mode"] == "power" and r["extrapolation"]["flag"] == 1
    assert r["extrapolation"]["calibrated_load_N"] == pytest.approx([70.0, 390.0])
    assert len(r["eq1_refit"]) == 4
    assert max(e["max_rel_error"] for e in r["eq1_refit"]) < 1e-6
    assert r["regression_baseline"]["worst_max_rel_error"] > r["worst_max_rel_error"]
