"""Whole-signature route of the diagnosis (bearing_model.diagnosis.signature): the GLS algebra,
the bootstrap-null fit, and the property the route is built on: a coherent model-form
departure along a known direction is not evidence, an effect along its template is."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import stats

from bearing_model.diagnosis import signature as S
from bearing_model.diagnosis.compare import Calibration, PointData
from bearing_model.parameters import BearingSpec, OperatingPoint


def test_woodbury_quadratic_form_matches_a_direct_solve():
    rng = np.random.default_rng(1)
    n, k = 60, 5
    v = rng.uniform(0.5, 2.0, n)
    U = rng.standard_normal((n, k))
    x = rng.standard_normal(n)
    C = np.diag(v) + U @ U.T
    g = S._Gls(v, U)
    assert g.q(x) == pytest.approx(float(x @ np.linalg.solve(C, x)), rel=1e-10)
    np.testing.assert_allclose(g.solve(x), np.linalg.solve(C, x), rtol=1e-9, atol=1e-12)


def test_null_fit_recovers_a_scaled_chi2_and_is_floored():
    rng = np.random.default_rng(2)
    a, nu = 7.0, 3.0
    nm = S.fit_null(a * rng.chisquare(nu, 20000))
    assert nm.a == pytest.approx(a, rel=0.05) and nm.nu == pytest.approx(nu, rel=0.05)
    # the fitted tail agrees with the true one at the Bonferroni level used by the route
    x = a * stats.chi2.isf(1e-3, nu)
    assert nm.sf(x) == pytest.approx(1e-3, rel=0.3)
    # a degenerate null (the candidate never fits a non-zero value) keeps the half-chi^2_1 moments
    nz = S.fit_null(np.zeros(24))
    assert nz.mean == 0.5 and nz.sd == pytest.approx(np.sqrt(1.25))


def _point(meas, template, form_dir, sig=1.0):
    """A synthetic point of n real cells (stationary bands of one channel) whose nominal
    prediction is 10, with one form-ensemble direction and one candidate template."""
    n = meas.size
    cells = [("friction_torque", "stationary", f"band:{i}-{i + 1}Hz") for i in range(n)]
    nom = np.full(n, 10.0 + 0j)
    p = PointData(run=None, spec=BearingSpec(), op=OperatingPoint.from_rpm(10000, 1000, 800), label="pt",
                  window=0.08, cells=cells, is_order=np.zeros(n, bool), meas=meas + 0j,
                  sig_meas=np.full(n, sig), nom=nom, J_traction=np.zeros(n, complex), sig_form=np.zeros(n),
                  J_radial=np.zeros(n, complex), sim_channels={"cage_speed": np.full(4, 400.0)},
                  form_dirs={"member": form_dir})
    p.templates["gas_drag"] = [(10.0, template + 0j)]
    p.template_ref["gas_drag"] = 10.0
    return p


def test_coherent_form_error_is_not_evidence_and_an_effect_is():
    rng = np.random.default_rng(3)
    n = 400
    k = np.arange(n)
    form = 0.4 * np.cos(2 * np.pi * k / 50.0)             # the ensemble member's departure
    tmpl = 0.25 * np.cos(2 * np.pi * k / 50.0 + 1.0)      # the candidate's template at theta 10, like it in part
    cal = Calibration()
    # model + noise + 3 x the member's departure (a form error well inside what the member
    # allows at 3 sigma): with the member as a coherent direction Delta stays chi^2-sized ...
    meas = 10.0 + 3.0 * form + rng.standard_normal(n)
    p = _point(meas, tmpl, form)
    g = S.group_test([p], cal, ["gas_drag"], roll_off=False)[0]
    assert g.delta < 10.0
    # ... while the per-cell (diagonal) statistic alone would call it a strong effect: the
    # departure's projection on the template, (1.2 cos(1) sqrt(n / 2))^2 = 84, over the
    # overdispersion the departure also causes (phi ~ 1 + 1.2^2 / 2)
    p_diag = _point(meas, tmpl, np.zeros(n))
    assert S.group_test([p_diag], cal, ["gas_drag"], roll_off=False)[0].delta > 30.0
    # an effect along the template at theta 20 is found through the part of the template the
    # member does not explain (expected Delta ~ 400 x (0.84 x 0.5)^2 / 2 = 35) and recovered
    meas_e = 10.0 + 3.0 * form + 2.0 * tmpl + rng.standard_normal(n)
    ge = S.group_test([_point(meas_e, tmpl, form)], cal, ["gas_drag"], roll_off=False)[0]
    assert ge.delta > 15.0
    assert ge.theta == pytest.approx(20.0, abs=5.0)


def test_shape_statistic_finds_a_signature_the_ladder_overstates():
    """An effect whose signature changes shape along theta (two rungs of orthogonal shapes)
    and whose recorded amplitude is 0.3 of the nominal model's at the rung it resembles: no
    theta of the ladder fits it (the best, at w = 0.65 between the rungs, still loses: Delta
    ~ 0), the shape statistic finds it at that rung with the amplitude (expected (0.3 x 800)^2
    / 800 / 1.25 = 58, the 1.25 the noise plus the 5 % form floor of 10), and without the
    effect it stays small (at most the positive part of a chi^2_2)."""
    rng = np.random.default_rng(11)
    n = 1600
    k = np.arange(n)
    a_shape = np.cos(2 * np.pi * k / 50.0)            # the rung at theta 10
    b_shape = np.sin(2 * np.pi * k / 50.0)            # the rung at theta 20, orthogonal to it
    cal = Calibration()

    def pt(meas):
        p = _point(meas, a_shape, np.zeros(n))
        p.templates["gas_drag"] = [(10.0, a_shape + 0j), (20.0, b_shape + 0j)]
        p.chaos_var = np.zeros(n)
        p.sig_form = np.zeros(n)
        return p

    g = S.group_test([pt(10.0 + 0.3 * b_shape + rng.standard_normal(n))], cal, ["gas_drag"], roll_off=False)[0]
    assert g.delta < 6.0
    assert g.shape > 30.0 and g.theta_shape == pytest.approx(20.0, abs=1.5)
    assert g.scale == pytest.approx(0.3, abs=0.08)
    assert g.stat == g.shape  # the statistic the bootstrap null calibrates (DETECT_BY_SHAPE)
    # the cells where it was detected are the shares of that statistic: they sum to it (times phi)
    assert float(np.sum(g.contrib_shape)) == pytest.approx(g.shape * g.phi, rel=1e-9)
    g0 = S.group_test([pt(10.0 + rng.standard_normal(n))], cal, ["gas_drag"], roll_off=False)[0]
    assert g0.shape < 12.0


def test_member_departures_count_once_in_the_covariance():
    """The members' systematic departures are coherent columns of U; the independent per-cell
    variance of the signature test is noise + chaos (+ the form floor), not the members'
    root-sum-square as well. Counted twice, the allowance takes the power of the test."""
    rng = np.random.default_rng(5)
    n = 1600
    k = np.arange(n)
    form = 2.0 * np.cos(2 * np.pi * k / 7.0)            # a member departing by up to 2 noise sd
    tmpl = 0.25 * np.cos(2 * np.pi * k / 50.0 + 1.0)    # a template unlike it
    cal = Calibration()
    meas = 10.0 + form + 2.0 * tmpl + rng.standard_normal(n)

    def pt(chaos):
        p = _point(meas, tmpl, form)
        p.sig_form = np.abs(form)  # what prepare_points gives the cell route: the members' RSS
        p.chaos_var = chaos
        return p

    twice = S.group_test([pt(None)], cal, ["gas_drag"], roll_off=False)[0]
    once = S.group_test([pt(np.zeros(n))], cal, ["gas_drag"], roll_off=False)[0]
    # expected Delta at theta 20: (n / 2) 0.5^2 / v. Once, v = 1 + 0.5^2 (noise + the 5 %
    # floor of 10): 160. Twice, v = 1 + 4 cos^2 and the mean of 1 / v is 1 / sqrt(5): ~90
    assert once.delta > 100.0 and once.delta > 1.4 * twice.delta
    assert once.theta == pytest.approx(20.0, abs=5.0)
    # three times the member's departure is still no evidence with the leaner diagonal
    null = _point(10.0 + 3.0 * form + rng.standard_normal(n), tmpl, form)
    null.chaos_var = np.zeros(n)
    assert S.group_test([null], cal, ["gas_drag"], roll_off=False)[0].delta < 10.0


def test_a_gain_on_the_agreed_change_is_that_of_the_shrunk_template():
    """point_gain with per-cell factors (the form members' agreement) scores the template
    with each cell's change multiplied by its factor: the same gain as a point whose
    template was shrunk beforehand, and on a recording where the template's second half is
    not there (the members disagree on it: factor 0) it gains where the whole template,
    right on one half and wrong on the other, gains about nothing."""
    rng = np.random.default_rng(21)
    n = 800
    k = np.arange(n)
    tmpl = 0.5 * np.cos(2 * np.pi * k / 40.0)
    half = (k < n // 2).astype(float)
    cal = Calibration()
    meas = 10.0 + half * tmpl + rng.standard_normal(n)

    def pt(t):
        p = _point(meas, t, np.zeros(n))
        p.chaos_var = np.zeros(n)
        p.sig_form = np.zeros(n)
        return p

    whole = S.point_gain([pt(tmpl)], cal, "gas_drag", 10.0, roll_off=False)
    agreed = S.point_gain([pt(tmpl)], cal, "gas_drag", 10.0, roll_off=False, factors={"pt": half})
    shrunk = S.point_gain([pt(half * tmpl)], cal, "gas_drag", 10.0, roll_off=False)
    assert agreed == pytest.approx(shrunk, rel=1e-12)
    # expected: whole ~ 0 (gain n/4 a^2/... on one half, the same loss on the other), agreed
    # ~ (n / 2) x 0.5^2 / 2 / 1.25 = 40 (noise 1 plus the 5 % form floor of 10 in each variance)
    assert abs(whole) < 15.0 and agreed > 25.0
    assert S.point_gain([pt(tmpl)], cal, "gas_drag", 10.0, roll_off=False,
                        factors={"pt": np.ones(n)}) == pytest.approx(whole, rel=1e-12)


def _route_with(monkeypatch, deltas: dict, null_mean, gains: dict, heldout_null: float = 0.0,
                loo_null: float = -50.0, shapes: dict | None = None, retest: dict | None = None):
    """signature_route with its engine-bound parts replaced: every candidate's observed Delta
    ``deltas``, a null of mean ``null_mean`` for all (or {id: mean}, 1 for the others),
    held-out / left-out gains ``gains`` (one value for both or a pair; the leave-one-point-out
    gain is that of the two training points), the null replicates' held-out gains spread
    about ``heldout_null`` and their leave-one-point-out gains about ``loo_null`` (sd 3 each).
    ``shapes``: every candidate's shape statistic (the detection statistic; without it the
    route detects by Delta). ``retest``: {id: (held-out p, leave-one-point-out p)} of the
    test on the change the form members agree on (form_agreed_retest; the ids it was asked
    for are appended to ``retest["asked"]``); None: its member runs cannot be made."""
    from bearing_model.diagnosis import catalogue

    class P:  # only what the route reads besides the replaced functions
        def __init__(self, label, role):
            self.label, self.role, self.templates = label, role, {}

    points = [P("a", "train"), P("b", "train"), P("c", "heldout")]
    ids = list(catalogue.EFFECT_IDS)
    cells = [("a", ("cage_orbit", "cage", k)) for k in range(10)]

    def group_test(pts, cal, eids, roll_off=True, shares=True):
        return [S.GroupTest(e, 1.0, deltas.get(e, 0.1), 1.0, 10, np.array([0.0, 1.0]), np.array([1.0, 0.0]),
                            np.linspace(1.0, 0.1, 10), cells,
                            *(() if shapes is None else (shapes.get(e, 0.1), 1.0, 0.5, np.linspace(0.1, 1.0, 10))))
                for e in eids]

    rng = np.random.default_rng(3)
    scale = null_mean if isinstance(null_mean, dict) else {}
    null = {e: scale.get(e, 1.0 if scale else null_mean) * rng.chisquare(1, 200) for e in ids}
    monkeypatch.setattr(catalogue, "compute_templates", lambda *a, **k: None)
    monkeypatch.setattr(S, "ensure_chaos", lambda *a, **k: None)
    monkeypatch.setattr(S, "group_test", group_test)
    monkeypatch.setattr(S, "null_replicates", lambda *a, **k: null)
    def point_gain(pts, cal, eid, th, roll_off=True):  # a pair: (held-out, left-out) gains
        g = gains.get(eid, -1.0)
        return g if not isinstance(g, tuple) else g[0] if pts[0].role == "heldout" else g[1]

    monkeypatch.setattr(S, "point_gain", point_gain)

    class HeldoutNull:
        def __init__(self, *a, **k):
            pass

        def gains(self, eid, theta):
            return heldout_null + 3.0 * np.random.default_rng(5).standard_normal(24)

        def loo_gains(self, eid, thetas):
            assert len(thetas) == 2  # one fold estimate per training point
            return loo_null + 3.0 * np.random.default_rng(6).standard_normal(24)

    monkeypatch.setattr(S, "HeldoutNull", HeldoutNull)

    def form_agreed_retest(pts, cal, f, phi, hnull, cache_dir=None, workers=None):
        if retest is None:
            return None
        retest.setdefault("asked", []).append(f.id)
        hp, lp = retest[f.id]
        return dataclasses.replace(f, heldout_gain=2.0, heldout_p=hp, loo_gain=3.0, loo_p=lp, oos_p=lp,
                                   nominal_validation={"heldout_gain": f.heldout_gain, "heldout_null_p": f.heldout_p,
                                                       "loo_gain": f.loo_gain, "loo_null_p": f.loo_p,
                                                       "out_of_sample_null_p": f.oos_p})

    monkeypatch.setattr(S, "form_agreed_retest", form_agreed_retest)
    return S.signature_route(points, Calibration())


def test_a_fit_that_validates_on_the_agreed_change_only_is_named_and_says_so(monkeypatch):
    """No candidate's fit validates on the nominal model's change: the leading detected
    candidate (largest Delta) is tested again on the change the form members agree on
    (form_agreed_retest). Passing there it is named, and the reason and verdict.json give
    both validations; failing there the verdict stays 'unexplained' and the reason gives the
    second test's figures. A candidate that passes on the nominal change needs no retest."""
    deltas = {"gravity": 60.0, "land_damping": 40.0}
    fails = {"gravity": -5.0, "land_damping": -5.0}
    asked = {"gravity": (0.04, 0.04), "land_damping": (0.04, 0.04)}
    v, located, _ = _route_with(monkeypatch, deltas, 1.0, fails, retest=asked)
    assert asked["asked"] == ["gravity"]
    assert v.verdict == "named" and v.effect == "gravity" and located
    g = next(f for f in v.fits if f.id == "gravity")
    assert g.passes and g.nominal_validation["heldout_gain"] == -5.0
    assert "validated on the change the form members agree on (with the nominal model's whole change: " \
           "held-out gain -5.0" in v.reason
    d = g.to_dict()
    assert d["validated_on"] == "the change the form members agree on"
    assert d["nominal_change_validation"]["loo_gain"] == -10.0  # two training points at -5.0
    failing = {"gravity": (0.2, 0.04)}
    v, _, _ = _route_with(monkeypatch, deltas, 1.0, fails, retest=failing)
    assert v.verdict == "unexplained" and failing["asked"] == ["gravity"]
    assert "gravity tested again on the change the form members agree on: held-out gain 2.0 (null p 0.2 >= 0.05)" \
        in v.reason
    assert next(f for f in v.fits if f.id == "gravity").nominal_validation is None
    v, _, _ = _route_with(monkeypatch, deltas, 1.0, fails)  # the members' runs cannot be made
    assert v.verdict == "unexplained" and "tested again" not in v.reason
    passes = {"gravity": (0.04, 0.04)}
    v, _, _ = _route_with(monkeypatch, deltas, 1.0, {"gravity": 5.0, "land_damping": -5.0}, heldout_null=-20.0,
                          retest=passes)
    assert v.verdict == "named" and "asked" not in passes and "form members agree" not in v.reason


def test_a_significant_signature_that_does_not_validate_is_unexplained(monkeypatch):
    """Rejecting 'model + noise + form error' along a candidate's template locates a mismatch
    even when the fit along it makes the points it was not fitted on worse: the verdict is
    then 'unexplained' with that candidate's cells located, not 'none'; a Delta the null
    reaches often stays 'none'; one that validates is named."""
    v, located, info = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": -5.0})
    assert v.verdict == "unexplained" and v.effect is None
    assert "gravity" in v.reason and located and {d["via"] for d in located} == {"signature of gravity"}
    v, located, _ = _route_with(monkeypatch, {"gravity": 3.0}, 1.0, {"gravity": -5.0})
    assert v.verdict == "none" and not located
    v, located, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": 5.0}, heldout_null=-20.0)
    assert v.verdict == "named" and v.effect == "gravity" and located


def test_the_route_detects_by_the_shape_statistic_and_estimates_by_delta(monkeypatch):
    """A candidate whose fit with the nominal amplitude gains little (Delta 2 on a null of
    mean 1) but whose shape statistic is far out (60) is detected: 'unexplained' when its fit
    does not validate, with its cells located. Detected by Delta (DETECT_BY_SHAPE False) the
    same recording is 'none'; a large Delta with a small shape statistic is not detected."""
    v, located, info = _route_with(monkeypatch, {"misalignment": 2.0}, 1.0, {"misalignment": -5.0},
                                   shapes={"misalignment": 60.0})
    assert v.verdict == "unexplained" and "misalignment (shape p" in v.reason
    # located where it was detected: the largest shares of the shape statistic (the fake's
    # rise along the cells, its Delta's fall)
    assert [d["order"] for d in located][:3] == [9, 8, 7]
    assert info["statistic"] == "shape" and info["shape"]["misalignment"]["statistic"] == 60.0
    v, _, _ = _route_with(monkeypatch, {"misalignment": 60.0}, 1.0, {"misalignment": -5.0},
                          shapes={"misalignment": 2.0})
    assert v.verdict == "none"
    monkeypatch.setattr(S, "DETECT_BY_SHAPE", False)
    v, located, info = _route_with(monkeypatch, {"misalignment": 2.0}, 1.0, {"misalignment": -5.0},
                                   shapes={"misalignment": 60.0})
    assert v.verdict == "none" and not located and info["statistic"] == "Delta"


def test_the_signature_route_names_by_the_information_criterion_among_the_passing(monkeypatch):
    """Two candidates pass: ball_diameter_variation with Delta 340 on a null of mean 5, and
    thermal_contraction with Delta 170 on a null of mean 1 (so its p is the smaller: 170 / 1
    against 340 / 5 null means out). The route detects by p and selects by Delta chi^2, as the
    cell route selects by Delta BIC: ball_diameter_variation is named (standard set
    2026-12-23: ball_diameter_variation_1013, Delta 338 against 174, was named
    thermal_contraction by the smaller p). Within 6 of each other they are ambiguous."""
    nulls = {"ball_diameter_variation": 5.0, "thermal_contraction": 1.0}
    deltas = {"ball_diameter_variation": 340.0, "thermal_contraction": 170.0}
    ok = {"ball_diameter_variation": 5.0, "thermal_contraction": 5.0}
    v, _, info = _route_with(monkeypatch, deltas, nulls, ok, heldout_null=-20.0)
    fits = {f.id: f for f in v.fits}
    assert fits["thermal_contraction"].passes and fits["ball_diameter_variation"].passes
    assert fits["thermal_contraction"].signature_p < fits["ball_diameter_variation"].signature_p
    assert v.verdict == "named" and v.effect == "ball_diameter_variation"
    assert "next passing thermal_contraction" in v.reason
    from bearing_model.diagnosis import catalogue

    monkeypatch.setattr(catalogue, "_separating", lambda *a: "the measurement that separates them")
    v, _, info = _route_with(monkeypatch, {"ball_diameter_variation": 174.0, "thermal_contraction": 170.0},
                             nulls, ok, heldout_null=-20.0)
    assert v.verdict == "ambiguous" and set(info["tied"]) == {"ball_diameter_variation", "thermal_contraction"}


def test_the_held_out_gain_is_judged_against_the_null_replicates(monkeypatch):
    """A fit along a template changes the held-out points' chi^2 without any effect (the rungs
    carry a chaotic realisation; a template that is not there costs its norm), so the held-out
    gain is compared with the same gain on the null replicates: a gain below zero that no
    null replicate reaches validates; a gain above zero that the null reaches as often does
    not."""
    v, _, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": (-5.0, 4.0)}, heldout_null=-50.0)
    assert v.verdict == "named" and v.effect == "gravity"
    f = next(f for f in v.fits if f.id == "gravity")
    assert f.heldout_gain < 0 and f.heldout_p == pytest.approx(1 / 25) and f.passes
    assert "null p 0.04 < 0.05" in v.reason
    # verdict.json keeps what the two p-values were taken against: the folds (one per training
    # point, summing to the leave-one-point-out gain) and the 24 replicates' gains
    d = f.to_dict()
    assert [x["left_out"] for x in d["loo_folds"]] == ["a", "b"]
    assert sum(x["gain"] for x in d["loo_folds"]) == pytest.approx(f.loo_gain)
    assert len(d["null_gains"]["heldout"]) == len(d["null_gains"]["loo"]) == 24
    assert S.heldout_pvalue(f.heldout_gain, np.array(d["null_gains"]["heldout"])) == d["heldout_null_p"]
    assert S.heldout_pvalue(f.loo_gain, np.array(d["null_gains"]["loo"])) == d["loo_null_p"]
    assert "null_gains" not in next(g for g in v.fits if g.signature_p >= g.signature_threshold).to_dict()
    v, _, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": (5.0, 4.0)}, heldout_null=20.0)
    assert v.verdict == "unexplained"
    f = next(f for f in v.fits if f.id == "gravity")
    assert f.heldout_gain > 0 and f.heldout_p == 1.0 and not f.passes
    # the leave-one-point-out gain is judged the same way: a loss that no null replicate's
    # folds reach validates, a gain they reach as often does not
    v, _, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": (5.0, -2.0)}, heldout_null=-50.0,
                          loo_null=-60.0)
    f = next(f for f in v.fits if f.id == "gravity")
    assert v.verdict == "named" and f.loo_gain < 0 and f.loo_p == pytest.approx(1 / 25) and f.passes
    assert f"leave-one-point-out gain {f.loo_gain:.1f} (null p 0.04 < 0.05)" in v.reason
    v, _, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": (5.0, 2.0)}, heldout_null=-50.0,
                          loo_null=20.0)
    f = next(f for f in v.fits if f.id == "gravity")
    assert v.verdict == "unexplained" and f.loo_gain > 0 and f.loo_p == 1.0 and not f.passes
    assert f.to_dict()["loo_null_p"] == 1.0
    # a gain that one of the 24 replicates reaches (p 2/25) does not validate, on the held-out
    # points or in leave-one-point-out: the fit must beat every replicate
    top = np.sort(-50.0 + 3.0 * np.random.default_rng(5).standard_normal(24))[-2:]
    v, _, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": (float(top.mean()), 5.0)},
                          heldout_null=-50.0)
    f = next(f for f in v.fits if f.id == "gravity")
    assert f.heldout_p == pytest.approx(2 / 25) and f.loo_p == pytest.approx(1 / 25)
    assert v.verdict == "unexplained" and not f.passes and "null p 0.08 >= 0.05" in v.reason
    top = np.sort(-60.0 + 3.0 * np.random.default_rng(6).standard_normal(24))[-2:]
    v, _, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": (5.0, float(top.mean()) / 2)},
                          heldout_null=-50.0, loo_null=-60.0)
    f = next(f for f in v.fits if f.id == "gravity")
    assert f.heldout_p == pytest.approx(1 / 25) and f.loo_p == pytest.approx(2 / 25)
    # ... which now validates through the out-of-sample gain, the held-out points' lead (5
    # against about -50) carrying the total past every replicate's while the folds beat
    # their median (test_folds_that_some_replicates_reach_validate_with_the_out_of_sample_gain)
    assert f.oos_p == pytest.approx(1 / 25) and v.verdict == "named" and f.passes
    # the p-value: (1 + #{G_k >= G}) / (1 + n)
    assert S.heldout_pvalue(0.0, np.array([-1.0, -2.0, 1.0, 3.0])) == pytest.approx(3 / 5)
    assert S.heldout_pvalue(0.0, np.array([])) is None


def _race_defect_points(tmp_path, monkeypatch):
    """Points of a synthetic race-defect recording on the fake engine, with the race_defect
    templates computed: (points, engine-run cache folder)."""
    from bearing_model.diagnosis import catalogue, compare, simcache
    from bearing_model.diagnosis.recording import read_recording_set
    from tests.support.synthetic_bearing import fake_engine, write_recording

    engine = fake_engine(lambda spec, op: spec.imperfections.outer_defect_depth / 1e-6)
    for mod in (compare, catalogue, simcache):
        monkeypatch.setattr(mod, "simulate_channels", engine)
    spec = BearingSpec().replace(**{"imperfections.outer_defect_depth": 1e-6})
    write_recording(tmp_path / "rec", engine, spec, 8000.0, np.random.default_rng(3))
    cache = tmp_path / "cache"
    points, _ = compare.prepare_points(read_recording_set(tmp_path / "rec"), cache_dir=cache)
    compare.choose_roles(points)
    catalogue.compute_templates(points, "race_defect", cache_dir=cache)
    return points, cache


def test_the_null_is_recomputed_when_a_candidates_bounds_change(tmp_path, monkeypatch):
    """The bootstrap null is cached by what it depends on; each candidate's profile grid spans
    its catalogue bounds, so an edit of the bounds must not reuse a null computed before it."""
    import dataclasses

    from bearing_model.diagnosis import catalogue
    from bearing_model.diagnosis.signature import null_replicates

    points, cache = _race_defect_points(tmp_path, monkeypatch)
    a = null_replicates(points, ["race_defect"], n=2, cache_dir=cache)
    assert len(a["race_defect"]) == 2 and len(list(cache.glob("null-*.json"))) == 1
    b = null_replicates(points, ["race_defect"], n=2, cache_dir=cache)  # read back
    np.testing.assert_array_equal(a["race_defect"], b["race_defect"])
    assert len(list(cache.glob("null-*.json"))) == 1
    e = catalogue.effect("race_defect")
    monkeypatch.setitem(catalogue._BY_ID, "race_defect", dataclasses.replace(e, bounds=(0.0, 0.5 * e.bounds[1])))
    null_replicates(points, ["race_defect"], n=2, cache_dir=cache)
    assert len(list(cache.glob("null-*.json"))) == 2


def test_null_replicates_hands_its_sets_to_the_held_out_null(tmp_path, monkeypatch):
    """The replicate sets null_replicates builds are the ones the held-out test needs: handed
    over, they are not built again, and the held-out gains equal those of sets built anew."""
    points, cache = _race_defect_points(tmp_path, monkeypatch)
    fresh = S.HeldoutNull(points, n=2, cache_dir=cache).gains("race_defect", 2e-6)
    assert fresh.size == 2 and np.all(np.isfinite(fresh))
    kept = S.HeldoutNull(points, n=2, cache_dir=cache)
    S.null_replicates(points, ["race_defect"], n=2, cache_dir=cache, keep=kept)

    def no_build(*a, **k):
        raise AssertionError("replicate set built again")

    monkeypatch.setattr(S, "replicate_set", no_build)
    np.testing.assert_array_equal(kept.gains("race_defect", 2e-6), fresh)
    with pytest.raises(ValueError, match="keep must be a HeldoutNull of the same points"):
        S.null_replicates(points, ["race_defect"], n=3, cache_dir=cache, keep=S.HeldoutNull(points, n=2))


def test_null_replicates_run_the_engine_at_the_null_tolerance(tmp_path, monkeypatch):
    """A null replicate stands for a recording, of an exact process: its engine runs are at
    NULL_RTOL, tighter than the nominal prediction's default rtol, and the cached null is
    keyed by it (a change of NULL_RTOL computes a new null)."""
    from bearing_model.diagnosis import simcache
    from bearing_model.simulate import SimulationSettings

    points, cache = _race_defect_points(tmp_path, monkeypatch)
    assert S.NULL_RTOL < SimulationSettings().rtol
    inner = simcache.simulate_channels
    seen = []

    def engine(spec, op, window, startup=0.0, settings=None, cache_dir=None):
        seen.append(None if settings is None else settings.rtol)
        return inner(spec, op, window, startup, settings, cache_dir)

    monkeypatch.setattr(simcache, "simulate_channels", engine)
    reps = S.replicate_set(points, 0, cache)
    assert reps is not None and len(reps) == len(points)
    assert seen == [S.NULL_RTOL] * len(points)
    S.null_replicates(points, ["race_defect"], n=2, cache_dir=cache)
    monkeypatch.setattr(S, "NULL_RTOL", 0.5 * S.NULL_RTOL)
    S.null_replicates(points, ["race_defect"], n=2, cache_dir=cache)
    assert len(list(cache.glob("null-*.json"))) == 2
    assert seen[-1] == S.NULL_RTOL


def test_folds_that_some_replicates_reach_validate_with_the_out_of_sample_gain(monkeypatch):
    """Signature route (catalogue.Fit.loo_validates): a leave-one-point-out gain that some
    null replicates reach validates when the out-of-sample gain (held-out + folds, each
    replicate's two gains summed) beats every replicate's and the folds' gain beats the
    replicates' median; not when the folds do worse than most replicates, however far the
    held-out points lead, nor without the held-out test passing."""
    # replicates' folds about 0 (sd 3): a fold gain of 2 x 1.5 = 3 is reached by some of them
    v, _, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": (5.0, 1.5)}, heldout_null=-50.0,
                          loo_null=0.0)
    f = next(f for f in v.fits if f.id == "gravity")
    assert 0.05 <= f.loo_p < 0.5 and f.oos_p == pytest.approx(1 / 25) and f.loo_validates and f.passes
    assert v.verdict == "named" and v.effect == "gravity"
    assert f"out-of-sample gain (with the held-out points) {f.loo_gain + f.heldout_gain:.1f} (null p 0.04 < 0.05, " \
           "the folds' p < 0.5)" in v.reason
    assert f.to_dict()["out_of_sample_null_p"] == pytest.approx(1 / 25)
    # the total is reproduced from the recorded replicate gains
    d = f.to_dict()
    tot = np.array(d["null_gains"]["heldout"]) + np.array(d["null_gains"]["loo"])
    assert S.heldout_pvalue(f.loo_gain + f.heldout_gain, tot) == d["out_of_sample_null_p"]
    # folds below the replicates' median: the held-out lead (total p 0.04) does not carry them
    v, _, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": (5.0, -1.5)}, heldout_null=-50.0,
                          loo_null=0.0)
    f = next(f for f in v.fits if f.id == "gravity")
    assert f.loo_p >= 0.5 and f.oos_p == pytest.approx(1 / 25) and not f.passes and v.verdict == "unexplained"
    # the held-out test still has to pass on its own
    v, _, _ = _route_with(monkeypatch, {"gravity": 60.0}, 1.0, {"gravity": (5.0, 1.5)}, heldout_null=20.0,
                          loo_null=-60.0)
    f = next(f for f in v.fits if f.id == "gravity")
    assert f.loo_p == pytest.approx(1 / 25) and f.heldout_p == 1.0 and not f.passes


def test_the_reports_signature_cells_stand_under_the_candidate_that_located_them():
    """An "unexplained" verdict of the whole-signature route locates cells for every detected
    candidate, and one cell can be among the largest shares of several: the report's table
    names the candidate of each row, so a repeated cell is not read as a duplicate."""
    from bearing_model.diagnosis.report import signature_cells_table

    cell = {"channel": "cage_y", "frame": "stationary", "order": "band:20-500Hz", "operating_point": "10000rpm/1200N",
            "role": "train", "p": 1.8e-8}
    located = [dict(cell, via="signature of cage_imbalance", share_of_delta=0.36),
               dict(cell, via="signature of gravity", share_of_delta=0.32),
               dict(cell, channel="cage_z", via=None, share_of_delta=0.5)]  # a cell-route discovery: not listed
    rows = [r for r in signature_cells_table(located) if r.startswith("| ") and not r.startswith("| candidate")]
    assert rows == ["| cage_imbalance | cage_y | stationary | band:20-500Hz | 10000rpm/1200N | 36 % |",
                    "| gravity | cage_y | stationary | band:20-500Hz | 10000rpm/1200N | 32 % |"]
    assert "| candidate | channel | frame | order/band | point | share |" in signature_cells_table(located)
