"""The named effect's parameter: sensor roll-off profiled with it (:mod:`bearing_model.diagnosis.bandwidth`)
and its model-form allowance (:mod:`bearing_model.diagnosis.formerror`).

The engine is replaced by a synthetic bearing whose outer-ring acceleration is a known
function of the race-defect depth: carriers at 1.5-9 kHz, amplitude-modulated at the
ball-pass order, scaled by (radial clearance / its default)^2. A recording made through a
first-order low-pass at 8 kHz then has a known attenuation per cell, independent of the
code under test: the fit without the roll-off is low by it, the profiled fit recovers the
depth and the cut-off. The radial-clearance member of the form ensemble (+10 %) scales the
template by 1.1^2, so the refit on its template shifts theta by 1.1^-2 - 1 = -17.4 %; the
other members leave it.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

import pytest

from bearing_model.diagnosis import catalogue, compare, formerror
from bearing_model.diagnosis.bandwidth import profile_cutoff, stated_bandwidth
from bearing_model.diagnosis.formerror import member_shifts, widen_for_form
from bearing_model.parameters import BearingSpec
from bearing_model.diagnosis.recording import read_recording_set

from tests.support.synthetic_bearing import CARRIERS, fake_engine, write_recording

TRUE_DEPTH = 2e-6
RADIAL0 = BearingSpec().geometry.radial_clearance


def _depth_um(spec, op):
    """The acceleration's amplitude: linear in the defect depth, x (radial clearance / default)^2."""
    return spec.imperfections.outer_defect_depth / 1e-6 * (spec.geometry.radial_clearance / RADIAL0) ** 2


_fake_channels = fake_engine(_depth_um)


def _recording(folder, cutoff_hz):
    spec = BearingSpec().replace(**{"imperfections.outer_defect_depth": TRUE_DEPTH})
    write_recording(folder, _fake_channels, spec, cutoff_hz, np.random.default_rng(7))


def _fit(tmp_path, monkeypatch, cutoff_hz):
    monkeypatch.setattr(compare, "simulate_channels", _fake_channels)
    monkeypatch.setattr(catalogue, "simulate_channels", _fake_channels)
    monkeypatch.setattr(formerror, "simulate_channels", _fake_channels)
    _recording(tmp_path / "rec", cutoff_hz)
    points, _ = compare.prepare_points(read_recording_set(tmp_path / "rec"), cache_dir=tmp_path / "cache")
    compare.choose_roles(points)
    cal = compare.calibrate(points)
    catalogue.compute_templates(points, "race_defect", cache_dir=tmp_path / "cache")
    plain = catalogue.fit_candidate(points, cal, "race_defect")
    profiled, extra = profile_cutoff(points, cal, plain, cache_dir=tmp_path / "cache")
    return plain, profiled, extra, points, cal


def _attenuation_of_the_carriers(fc):
    """RMS attenuation of the carriers' power in the envelope band (2-10 kHz) by a first-order low-pass."""
    num = sum(a * a / (1.0 + (f / fc) ** 2) for f, a in CARRIERS if 2000.0 <= f <= 10000.0)
    return math.sqrt(num / sum(a * a for f, a in CARRIERS if 2000.0 <= f <= 10000.0))


def test_profiled_cutoff_interval_holds_the_jackknife_of_the_whole_estimator(tmp_path, monkeypatch):
    """The depth and the cut-off are profiled again without each training point; on the
    synthetic bearing (exact up to noise) every such estimate is within 10 % of the truth, and
    the interval reaches theta -/+ 1.645 x their jackknife standard error (Efron & Stein 1981)."""
    plain, fit, _, points, _ = _fit(tmp_path, monkeypatch, 8000.0)
    loo = np.array(fit.sensor_cutoff_loo_theta)
    assert loo.size == sum(p.role == "train" for p in points) >= 2
    assert np.all(np.abs(loo / TRUE_DEPTH - 1.0) < 0.10)
    sj = math.sqrt((loo.size - 1) / loo.size * float(np.sum((loo - loo.mean()) ** 2)))
    assert fit.interval[0] <= fit.theta - 1.645 * sj + 1e-18 and fit.interval[1] >= fit.theta + 1.645 * sj - 1e-18
    assert fit.to_dict()["sensor_roll_off"]["theta_reprofiled_without_each_training_point"] == pytest.approx(list(loo))


def test_profiled_cutoff_recovers_the_depth_and_the_cutoff(tmp_path, monkeypatch):
    plain, fit, extra, points, _ = _fit(tmp_path, monkeypatch, 8000.0)
    # without the roll-off the depth comes out low, by about the carriers' attenuation (0.75)
    att = _attenuation_of_the_carriers(8000.0)
    assert plain.theta / TRUE_DEPTH < 0.85
    assert abs(plain.theta / TRUE_DEPTH - att) < 0.12
    # with it profiled: the depth within 5 % (3 x closer), the cut-off within 20 %; the
    # interval carries the cut-off's uncertainty (no narrower than at a known bandwidth)
    assert abs(fit.theta / TRUE_DEPTH - 1.0) < 0.05
    assert abs(fit.theta / TRUE_DEPTH - 1.0) < abs(plain.theta / TRUE_DEPTH - 1.0) / 3.0
    assert 0.8 * 8000.0 < fit.sensor_cutoff_hz < 1.2 * 8000.0
    assert fit.interval[0] < fit.theta < fit.interval[1]
    assert fit.interval[1] - fit.interval[0] >= plain.interval[1] - plain.interval[0]
    assert fit.delta_bic == plain.delta_bic  # the selection's scores are kept
    # the fitted model's cells (effect and roll-off) match the recording better than the effect alone
    for p in points:
        m = compare.measured(p)
        sel = np.array([c[0] == "outer_ring_accel_y" and c[2] != "DC" for c in p.cells])
        e_plain = np.sum((m - compare.predict(p, compare.Calibration(), catalogue.change(p, "race_defect", plain.theta)))[sel] ** 2)
        e_fit = np.sum((m - compare.predict(p, compare.Calibration(), extra[p.label]))[sel] ** 2)
        assert e_fit < e_plain


def test_no_roll_off_leaves_the_estimate(tmp_path, monkeypatch):
    plain, fit, _, points, cal = _fit(tmp_path, monkeypatch, 1e12)
    assert abs(plain.theta / TRUE_DEPTH - 1.0) < 0.05
    # the profile may pick a cut-off far above the carriers, which then changes nothing
    assert fit.sensor_cutoff_hz > 40000.0
    assert abs(fit.theta / plain.theta - 1.0) < 0.03

    # the form allowance: the radial member scales the template by 1.1^2, the others (the fake
    # engine's defect term depends on the radial clearance alone) not at all
    shifts = member_shifts(points, cal, "race_defect", fit.theta, cache_dir=tmp_path / "cache")
    others = ("strips3", "pocket+10%", "guide+10%", "inner_K+2%", "outer_K+2%")
    assert set(shifts) == {"radial+10%", *others}
    assert shifts["radial+10%"] == pytest.approx(1.1 ** -2 - 1.0, abs=0.02)
    assert all(abs(shifts[n]) < 0.01 for n in others)


def test_form_allowance_widens_each_end_in_quadrature_in_log():
    f = catalogue.Fit("race_defect", 2e-6, (1.9e-6, 2.3e-6), 0.0, 0.0, 1, 10.0, 1.0, 1.0)
    shifts = {"a": 0.03, "b": -0.04}
    L = math.hypot(math.log(1.03), math.log(0.96))
    w = widen_for_form(f, shifts)
    assert w.form_log_sd == pytest.approx(L)
    assert w.interval[0] == pytest.approx(2e-6 * math.exp(-math.hypot(math.log(2.0 / 1.9), 1.645 * L)))
    assert w.interval[1] == pytest.approx(2e-6 * math.exp(math.hypot(math.log(2.3 / 2.0), 1.645 * L)))
    assert w.interval[0] < f.interval[0] and w.interval[1] > f.interval[1]
    assert w.theta == f.theta and w.delta_bic == f.delta_bic
    assert widen_for_form(f, {}) is f
    # a negative parameter: the same in |theta|, the interval never crosses 0
    g = catalogue.Fit("traction_change", -0.5, (-0.6, -0.45), 0.0, 0.0, 1, 10.0, 1.0, 1.0)
    wg = widen_for_form(g, {"a": 0.6, "b": -0.5})
    lo_b, hi_b = catalogue.effect("traction_change").bounds
    assert lo_b <= wg.interval[0] < -0.6 and -0.45 < wg.interval[1] < 0.0
    # a member that flips the sign counts as a decade; an end already across 0 stays
    h = catalogue.Fit("race_defect", 2e-6, (-1e-7, 2.3e-6), 0.0, 0.0, 1, 10.0, 1.0, 1.0)
    wh = widen_for_form(h, {"a": -1.5})
    assert wh.form_log_sd == pytest.approx(math.log(10.0))
    assert wh.interval[0] == max(-1e-7, catalogue.effect("race_defect").bounds[0])
    d = w.to_dict()["form_allowance"]
    assert d["log_sd"] == pytest.approx(L) and d["member_relative_shifts"] == shifts


def test_interval_ends_where_no_form_members_bearing_is_valid_cold():
    """thermal_contraction: the cage's contraction closes the cage-guide clearance at -175 C.
    Closed form (thermal.py, lengths x (1 + alpha dT)): the clearance is 0 at
    theta* = c_hot(0) / ((L + c) |dT|), L the inner land diameter, c the guide clearance.
    The edge is bisected to it; the interval's upper end moves to the widest form member's
    edge (guide +10 %), with a note; an effect without such a limit keeps its interval."""
    from types import SimpleNamespace

    from bearing_model.diagnosis.formerror import admissible_edge, clip_to_admissible

    def theta_star(s):
        g, c, m = s.geometry, s.cage, s.materials
        dT = s.environment.temperature - 293.15
        hot0 = ((g.inner_land_diameter + c.guide_clearance) * (1 + m.cage.expansion_coefficient * dT)
                - g.inner_land_diameter * (1 + m.rings.expansion_coefficient * dT))
        return hot0 / ((g.inner_land_diameter + c.guide_clearance) * -dT)

    s = BearingSpec()
    assert admissible_edge("thermal_contraction", [s], 6e-5, 1.5e-4) == pytest.approx(theta_star(s), rel=1e-9)
    assert admissible_edge("thermal_contraction", [s], 6e-5, 0.0) == 0.0
    wide = s.replace(**{"cage.guide_clearance": 1.1 * s.cage.guide_clearance})
    pts = [SimpleNamespace(spec=s), SimpleNamespace(spec=s.replace(**{"environment.temperature": 120.0}))]
    f = catalogue.Fit("thermal_contraction", 6e-5, (2e-5, 1.5e-4), 0.0, 0.0, 1, 10.0, 1.0, 1.0)
    g, notes = clip_to_admissible(f, pts)
    # the 98 K point binds (the 120 K one contracts less); the guide +10 % member is the widest
    assert g.interval[0] == 2e-5
    assert g.interval[1] == pytest.approx(theta_star(wide), rel=1e-9)
    assert theta_star(s) < g.interval[1] < 1.5e-4
    assert len(notes) == 1 and "no form member" in notes[0]
    assert "guide+10%" in notes[0] and "cage.guide_clearance" in notes[0]
    h = catalogue.Fit("gas_drag", 10.0, (2.0, 40.0), 0.0, 0.0, 1, 10.0, 1.0, 1.0)
    assert clip_to_admissible(h, pts) == (h, [])
    # an estimate past every member's edge (an extrapolation of the ladder, seen on
    # thermal_contraction_62005 of the benchmark) is said to be so; its ends stay
    beyond = 1.01 * theta_star(wide)
    k = catalogue.Fit("thermal_contraction", beyond, (2e-5, 1.5e-4), 0.0, 0.0, 1, 10.0, 1.0, 1.0)
    g, notes = clip_to_admissible(k, pts)
    assert g.interval == (2e-5, 1.5e-4) and len(notes) == 1
    assert f"the estimate {beyond:.4g} 1/K of thermal_contraction lies where no form member's bearing" in notes[0]


def test_a_form_member_refused_at_the_operating_temperature_is_left_out():
    """formerror._member_specs: with the effect at a value whose cage contraction closes the
    guide clearance of the nominal bearing but not of the guide +10 % member, the nominal's
    member is left out (its runs would raise; thermal_contraction_62005 of the benchmark
    failed in the study runner) and the wider one is kept."""
    from types import SimpleNamespace

    from bearing_model.diagnosis.formerror import _member_specs
    from bearing_model.diagnosis.formerror import admissible_edge

    s = BearingSpec()
    edge = admissible_edge("thermal_contraction", [s], 6e-5, 1.5e-4)
    p = SimpleNamespace(spec=s)
    theta = 1.02 * edge
    assert _member_specs(p, "thermal_contraction", theta, {}) is None
    base, spec1 = _member_specs(p, "thermal_contraction", theta, {"cage.guide_clearance": ("x", 1.10)})
    assert base.cage.guide_clearance == pytest.approx(1.1 * s.cage.guide_clearance)
    assert spec1.materials.cage.expansion_coefficient == pytest.approx(s.materials.cage.expansion_coefficient + theta)
    assert _member_specs(p, "thermal_contraction", 0.98 * edge, {}) is not None


POCKET0 = BearingSpec().cage.pocket_clearance


def _fake_with_a_form_dependent_cage_term(spec, op, window, startup=0.0, settings=None, cache_dir=None):
    """``_fake_channels`` plus a 2x-cage term in cage_y, linear in the defect depth, whose size
    triples at the pocket+10 % member (1 + 20 (pocket / default - 1)): the form members then
    disagree on that cell by twice its nominal change."""
    ch = _fake_channels(spec, op, window)
    wc = float(np.mean(ch["cage_speed"]))
    depth_um = _depth_um(spec, op)
    s = 1.0 + 20.0 * (spec.cage.pocket_clearance / POCKET0 - 1.0)
    ch["cage_y"] = ch["cage_y"] + 2e-6 * depth_um * s * np.cos(2.0 * wc * ch["t"])
    return ch


def test_after_change_keeps_what_the_form_members_agree_on(tmp_path, monkeypatch):
    from bearing_model.diagnosis.formerror import after_change, form_member_points

    for mod in (compare, catalogue, formerror):
        monkeypatch.setattr(mod, "simulate_channels", _fake_with_a_form_dependent_cage_term)
    _recording(tmp_path / "rec", 1e12)
    points, _ = compare.prepare_points(read_recording_set(tmp_path / "rec"), cache_dir=tmp_path / "cache")
    members = form_member_points(points, "race_defect", TRUE_DEPTH, cache_dir=tmp_path / "cache")
    assert set(members) == {"nominal", "strips3", "pocket+10%", "guide+10%", "radial+10%", "inner_K+2%", "outer_K+2%"}
    extra, counts = after_change(points, "race_defect", members)
    # independent expectation: the accelerometer cells' magnitudes are linear in the depth
    # from 0 (all but the envelope lines, which the recording's noise compresses nonlinearly,
    # features.rician_mean), so d_m / d_0 is 1.1^2 for the radial member and 1 for the others; the factor is
    # 1 - (1.21 - 1)^2. The cage_y 2x cell: d_m / d_0 is 3 (pocket) and 1.21 (radial), so
    # U = (4 + 0.0441) d_0^2 > d_0^2 and the factor is 0.
    f_acc = 1.0 - (1.1 ** 2 - 1.0) ** 2
    n_acc = 0
    for p, q0 in zip(points, members["nominal"]):
        t0 = q0.templates["race_defect"][0][1]
        d0 = compare.cell_values(q0.nom + t0, p.is_order) - compare.cell_values(q0.nom, p.is_order)
        for i, c in enumerate(p.cells):
            if (c[0] == "outer_ring_accel_y" and c[2] != "DC" and not str(c[2]).startswith("env")
                    and abs(d0[i]) > 0.05 * np.max(np.abs(d0))):
                assert extra[p.label][i] == pytest.approx(f_acc * t0[i], rel=1e-6, abs=1e-12)
                n_acc += 1
        i2 = p.cells.index(("cage_y", "cage", 2))
        assert abs(d0[i2]) > 1e-7  # the cage term is there on the nominal form
        assert extra[p.label][i2] == 0.0
    assert n_acc >= len(points)
    assert counts["zeroed"] >= len(points) and counts["kept"] >= n_acc
    assert counts["cells"] == counts["kept"] + counts["zeroed"]
    assert counts["median_factor_kept"] == pytest.approx(f_acc, abs=0.05)


def test_cutoff_is_profiled_only_when_the_template_can_identify_it():
    """attenuable_chi2 against its formula on two synthetic cells: an accelerometer band at
    8 kHz (a 5 kHz first-order roll-off removes 1 - 1/sqrt(1 + 1.6^2) = 47 % of it) and the
    torque DC (untouched). A DC-only template is returned unprofiled, without engine runs."""
    from bearing_model.diagnosis.bandwidth import MIN_CUTOFF_HZ, attenuable_chi2
    from bearing_model.diagnosis.compare import Calibration, PointData
    from bearing_model.parameters import OperatingPoint

    cells = [("outer_ring_accel_y", "stationary", "band:7000-9000Hz"), ("friction_torque", "stationary", "DC")]

    def point(template):
        p = PointData(run=None, spec=BearingSpec(), op=OperatingPoint.from_rpm(10000, 1000, 800), label="pt",
                      window=0.08, cells=cells, is_order=np.zeros(2, bool), meas=np.array([1.0, 0.01], complex),
                      sig_meas=np.array([0.1, 1e-4]), nom=np.array([1.0, 0.01], complex),
                      J_traction=np.zeros(2, complex), sig_form=np.array([0.0, 0.0]),
                      sim_channels={"cage_speed": np.full(4, 400.0)})
        p.templates["race_defect"] = [(1e-6, np.asarray(template, complex))]
        p.template_ref["race_defect"] = 1e-6
        return p

    a = 1.0 - 1.0 / math.sqrt(1.0 + (8000.0 / MIN_CUTOFF_HZ) ** 2)
    both = point([0.5, 2e-4])
    assert attenuable_chi2([both], "race_defect", 1e-6) == pytest.approx((a * 0.5 / 0.1) ** 2, rel=1e-9)
    assert attenuable_chi2([both], "race_defect", 2e-6) == pytest.approx((a * 1.0 / 0.1) ** 2, rel=1e-9)
    dc = point([0.0, 5e-4])  # a 5-sigma torque change, nothing a roll-off can touch
    assert attenuable_chi2([dc], "race_defect", 1e-6) == 0.0
    fit = catalogue.Fit("race_defect", 1e-6, (0.8e-6, 1.2e-6), 0.0, 0.0, 2, 25.0, 1.0, 1.0)
    same, extra = profile_cutoff([dc], Calibration(), fit)
    assert same is fit and same.sensor_cutoff_hz is None
    assert extra["pt"] == pytest.approx(np.array([0.0, 5e-4], complex))


def _chaotic_gas_drag_points(theta_true, n_order=300, seed=3):
    """Four synthetic training points of a gas-drag-like effect and the exact template runs.

    The effect lowers the mean cage speed and raises the mean torque linearly in theta (the
    two DC cells of gas drag's signature), known exactly. The other cells are whirl orders
    that the effect does not change: every run of them, the recording's, the nominal's and
    each template rung's, is an independent realisation (complex noise of the same size),
    as in a chaotic cage whirl. Returns (points, template_run(p, theta))."""
    from bearing_model.diagnosis.compare import PointData
    from bearing_model.parameters import OperatingPoint

    rng = np.random.default_rng(seed)
    cells = [("cage_speed", "stationary", "DC"), ("friction_torque", "stationary", "DC")] + \
        [("cage_y", "cage", k) for k in range(1, n_order + 1)]
    n = len(cells)
    is_order = np.array([c[1] == "cage" for c in cells])
    amp = 1e-6 * (1.0 + rng.random(n_order))          # whirl-order amplitudes [m]
    chaos = 0.3e-6                                    # size of a realisation's departure [m]
    slope = np.array([-0.02, 2e-5])                   # d(cage speed, torque)/d theta [rad/s, N m]
    dc_sigma = np.array([0.05, 5e-6])                 # their noise levels
    points, realise = [], {}
    for k in range(4):
        lab = f"pt{k}"
        real = lambda: amp * np.exp(2j * np.pi * rng.random(n_order)) + chaos * (  # noqa: E731
            rng.standard_normal(n_order) + 1j * rng.standard_normal(n_order))
        dc0 = np.array([400.0 + 10 * k, 0.01 + 0.001 * k])
        nom = np.concatenate([dc0, real()]).astype(complex)
        meas = np.concatenate([dc0 + slope * theta_true, real()]).astype(complex)
        sig = np.concatenate([dc_sigma, np.full(n_order, 0.05e-6)])
        p = PointData(run=None, spec=BearingSpec(), op=OperatingPoint.from_rpm(10000 + 2000 * k, 1000, 800),
                      label=lab, window=0.08, cells=cells, is_order=is_order, meas=meas, sig_meas=sig, nom=nom,
                      J_traction=np.zeros(n, complex), sig_form=np.concatenate([[0.0, 0.0], np.full(n_order, chaos)]))
        realise[lab] = (real, nom)
        points.append(p)

    def template_run(p, eid, theta, cache_dir=None, cutoff_hz=None):
        real, nom = realise[p.label]
        return np.concatenate([slope * theta, real() - nom[2:]]).astype(complex)  # c(theta) - c_nom

    for p in points:
        p.templates["gas_drag"] = [(th, template_run(p, "gas_drag", th)) for th in (5.0, 10.0, 20.0)]
        p.template_ref["gas_drag"] = 20.0
    return points, template_run


def test_named_parameter_is_estimated_on_the_signature_cells(monkeypatch):
    """refit_on_signature: a gas-drag-like effect (two DC cells per point, linear in theta)
    among 300 whirl orders per point that each run realises anew. The fit over every cell
    is pulled away by the rungs' realisations; the fit on the signature cells recovers
    theta (noise-free DC cells: exactly, through the linear ladder and one secant rung at
    the estimate) and keeps the selection's scores."""
    from bearing_model.diagnosis.compare import Calibration

    theta_true = 7.5
    points, template_run = _chaotic_gas_drag_points(theta_true)
    monkeypatch.setattr(catalogue, "_template_run", template_run)
    cal = Calibration()
    sig = catalogue.signature_cells(points, "gas_drag")
    assert sig == {(p.label, c) for p in points for c in p.cells[:2]}
    every = catalogue.fit_candidate(points, cal, "gas_drag")
    assert abs(every.theta / theta_true - 1.0) > 0.15  # the old estimate: the whirl's realisations decide it
    fit = catalogue.refit_on_signature(points, cal, every)
    assert fit.theta == pytest.approx(theta_true, rel=0.02)
    assert fit.interval[0] < theta_true < fit.interval[1]
    assert fit.estimate_cells == 8 and fit.to_dict()["estimated_on_signature_cells"] == 8
    assert (fit.delta_bic, fit.loo_gain, fit.heldout_gain) == (every.delta_bic, every.loo_gain, every.heldout_gain)
    assert any(abs(r[0] - fit.theta) <= 0.1 * fit.theta for r in points[0].templates["gas_drag"])  # the secant rung
    # an effect whose signature is every cell is left as it was
    for p in points:
        p.templates["thermal_contraction"] = p.templates["gas_drag"]
    th = dataclasses.replace(every, id="thermal_contraction")
    assert catalogue.refit_on_signature(points, cal, th) is th


def test_a_form_members_bearing_carries_the_effect_as_the_nominal_does():
    """formerror._member_specs: the effect acts on the member's bearing. Pocket wear adds
    theta to the pocket gap of the pocket +10 % member's bearing (1.1 c + theta, not
    (c + theta) x 1.1), so the member's template is the same wear as the nominal's; the
    specs are those whose validity clip_to_admissible checks (_refusal: member first, then
    the effect). Effects on parameters no member scales are unchanged by the order."""
    from types import SimpleNamespace

    from bearing_model.diagnosis.formerror import FORM_MEMBERS, _member_specs

    s = BearingSpec()
    p = SimpleNamespace(spec=s)
    members = dict(FORM_MEMBERS)
    theta = 80e-6
    base, worn = _member_specs(p, "pocket_wear", theta, members["pocket+10%"])
    assert base.cage.pocket_clearance == pytest.approx(1.1 * s.cage.pocket_clearance, rel=1e-12)
    assert worn.cage.pocket_clearance - base.cage.pocket_clearance == pytest.approx(theta, rel=1e-9)
    # the nominal member: the catalogue's own spec
    b0, w0 = _member_specs(p, "pocket_wear", theta, {})
    assert b0 == s and w0 == catalogue.effect("pocket_wear").spec_at(s, theta)
    # an effect on another parameter commutes with the member's change
    b, m = _member_specs(p, "misalignment", 4e-4, members["pocket+10%"])
    assert m == compare.resolve(catalogue.effect("misalignment").spec_at(s, 4e-4), members["pocket+10%"])


def test_after_prediction_drops_the_groups_the_training_points_contradict():
    """formerror.drop_contradicted on synthetic points with known squared errors. Five real
    cells: the torque's DC and 2-8 kHz band (the group friction_torque|stationary), an
    accelerometer band (outer_ring_accel_y|stationary), the y probe's DC (its offset is
    calibrated) and its 20-500 Hz band (cage_y|stationary). Measured 1.0 everywhere, nominal
    0.9. On both training points the change moves the accelerometer band to 1.0 (error 0.01 ->
    0 per point: kept), the torque DC to 1.2 while its band goes to 0.95 (0.01 + 0.01 -> 0.04 +
    0.0025 per point: larger, so the whole group gets no change, at the held-out point too) and
    the probe's band to 1.4 (0.01 -> 0.16: dropped). The held-out point's changes, which
    contradict its own measurement, do not decide anything; the probe's DC is neither judged
    nor changed, though its group is dropped."""
    from bearing_model.diagnosis.compare import Calibration, PointData
    from bearing_model.diagnosis.formerror import drop_contradicted
    from bearing_model.parameters import OperatingPoint

    cells = [("friction_torque", "stationary", "DC"), ("friction_torque", "stationary", "band:2000-8000Hz"),
             ("outer_ring_accel_y", "stationary", "band:2000-8000Hz"), ("cage_y", "stationary", "DC"),
             ("cage_y", "stationary", "band:20-500Hz")]

    def point(label, role):
        n = len(cells)
        return PointData(run=None, spec=BearingSpec(), op=OperatingPoint.from_rpm(10000, 1000, 800), label=label,
                         window=0.08, cells=cells, is_order=np.zeros(n, bool), meas=np.ones(n, complex),
                         sig_meas=np.full(n, 0.01), nom=np.full(n, 0.9, complex), J_traction=np.zeros(n, complex),
                         sig_form=np.zeros(n), role=role)

    points = [point("a", "train"), point("b", "train"), point("h", "heldout")]
    change = np.array([0.3, 0.05, 0.1, 0.5, 0.5], complex)
    extra = {"a": change, "b": change, "h": np.array([0.3, 0.05, -0.5, 0.5, 0.5], complex)}
    out, dropped = drop_contradicted(points, Calibration(), extra)
    # largest increase first: the probe's band (0.30 over both points), then the torque (0.065)
    assert [(d["channel"], d["frame"]) for d in dropped] == [("cage_y", "stationary"), ("friction_torque", "stationary")]
    assert dropped[0]["train_sse_nominal"] == pytest.approx(2 * 0.01)
    assert dropped[0]["train_sse_with_change"] == pytest.approx(2 * 0.16)
    assert dropped[1]["train_sse_nominal"] == pytest.approx(2 * (0.01 + 0.01))
    assert dropped[1]["train_sse_with_change"] == pytest.approx(2 * (0.04 + 0.0025))
    for label in "abh":
        np.testing.assert_array_equal(out[label][[0, 1, 4]], 0.0)
        assert out[label][2] == extra[label][2] and out[label][3] == 0.5
    # a change every group's training error agrees with is returned as it was
    out2, dropped2 = drop_contradicted(points, Calibration(), {k: np.where(np.arange(5) == 2, v, 0.0)
                                                              for k, v in extra.items()})
    assert dropped2 == [] and out2["h"][2] == -0.5


def _stated_fit(tmp_path, monkeypatch, stated_hz, stated_on=None):
    """The recording of :func:`_fit` (sensors at 8 kHz) with ``stated_hz`` stated on the channels
    ``stated_on`` (every one if None)."""
    monkeypatch.setattr(compare, "simulate_channels", _fake_channels)
    monkeypatch.setattr(catalogue, "simulate_channels", _fake_channels)
    monkeypatch.setattr(formerror, "simulate_channels", _fake_channels)
    folder = tmp_path / f"rec{stated_hz:.0f}{'' if stated_on is None else '-'.join(stated_on)}"
    spec = BearingSpec().replace(**{"imperfections.outer_defect_depth": TRUE_DEPTH})
    write_recording(folder, _fake_channels, spec, 8000.0, np.random.default_rng(7), stated_hz=stated_hz,
                    stated_on=stated_on)
    runs = read_recording_set(folder)
    assert stated_bandwidth(runs)[0] == (stated_on is None)
    points, _ = compare.prepare_points(runs, cache_dir=tmp_path / "cache")
    compare.choose_roles(points)
    cal = compare.calibrate(points)
    catalogue.compute_templates(points, "race_defect", cache_dir=tmp_path / "cache")
    return catalogue.fit_candidate(points, cal, "race_defect"), points, cal


def test_stated_bandwidth_is_in_the_model_not_profiled(tmp_path, monkeypatch):
    """A recording that states its sensors' cut-off (``bandwidth_Hz``): the nominal run and the
    templates are seen through that roll-off from the start, so the plain fit (no profiling)
    recovers the depth within 5 % with an interval that covers it, where the same recording
    without the statement is low by the carriers' attenuation; ``profile_cutoff`` then keeps
    the fit and records the stated cut-off. A cut-off stated twice too high models less
    attenuation, so the depth comes out lower (between the unstated plain fit and the truth)."""
    unstated, _, _, _, _ = _fit(tmp_path, monkeypatch, 8000.0)
    fit, points, cal = _stated_fit(tmp_path, monkeypatch, 8000.0)
    assert abs(fit.theta / TRUE_DEPTH - 1.0) < 0.05
    assert fit.interval[0] < TRUE_DEPTH < fit.interval[1]
    assert unstated.theta / TRUE_DEPTH < 0.85
    kept, extra = profile_cutoff(points, cal, fit, cache_dir=tmp_path / "cache", stated=True)
    assert kept.theta == fit.theta and kept.interval == fit.interval and kept.delta_bic == fit.delta_bic
    assert kept.sensor_cutoff_hz == 8000.0 and kept.sensor_cutoff_stated
    assert kept.to_dict()["sensor_roll_off"] == {"profiled": False, "stated": True, "cutoff_Hz": 8000.0,
                                                 "stated_range_Hz": [8000.0, 8000.0]}
    for p in points:  # the fitted change is the plain template's at theta (no roll-off added on top)
        np.testing.assert_allclose(extra[p.label], catalogue.change(p, "race_defect", fit.theta))
    high, _, _ = _stated_fit(tmp_path, monkeypatch, 16000.0)
    assert unstated.theta < high.theta < fit.theta


def test_partly_stated_bandwidth_profiles_only_the_other_channels(tmp_path, monkeypatch):
    """Only the accelerometers state their cut-off (8 kHz): they are modelled through it, and the
    race defect's cells, all on them, leave the roll-off of the other channels nothing to
    identify: it is not profiled (attenuable chi^2 0), and the depth is the fully stated one's."""
    from bearing_model.diagnosis.bandwidth import attenuable_chi2

    acc = ("outer_ring_accel_y", "outer_ring_accel_z")
    fit, points, cal = _stated_fit(tmp_path, monkeypatch, 8000.0, stated_on=acc)
    full, _, _ = _stated_fit(tmp_path, monkeypatch, 8000.0)
    assert attenuable_chi2(points, "race_defect", fit.theta) == 0.0
    kept, _ = profile_cutoff(points, cal, fit, cache_dir=tmp_path / "cache")
    assert kept.sensor_cutoff_hz is None and kept.theta == fit.theta
    assert fit.theta == pytest.approx(full.theta, rel=0.02)


def test_stated_bandwidth_drops_the_signature_routes_roll_off_allowance():
    """The whole-signature route's covariance carries a sensor roll-off direction, h(f) x the
    prediction with h = 1 / sqrt(1 + (f / ROLL_OFF_HZ)^2) - 1, on the accelerometer and torque
    cells. On a channel whose recording states its bandwidth the model is seen through it, so
    the direction is zero there and kept on the other channels."""
    from types import SimpleNamespace

    from bearing_model.diagnosis.compare import Calibration, PointData
    from bearing_model.diagnosis.signature import ROLL_OFF_HZ, covariance_factors
    from bearing_model.parameters import OperatingPoint

    cells = [("outer_ring_accel_y", "stationary", "band:2000-8000Hz"),
             ("outer_ring_accel_z", "stationary", "band:2000-8000Hz"), ("cage_y", "stationary", "band:20-500Hz")]
    n = len(cells)

    def point(stated):
        return PointData(run=SimpleNamespace(bandwidth_hz=stated), spec=BearingSpec(),
                         op=OperatingPoint.from_rpm(10000, 1000, 800), label="a", window=0.08, cells=cells,
                         is_order=np.zeros(n, bool), meas=np.ones(n, complex), sig_meas=np.full(n, 0.01),
                         nom=np.full(n, 0.9, complex), J_traction=np.zeros(n, complex), sig_form=np.zeros(n),
                         sim_channels={"cage_speed": np.full(8, 400.0)})

    _, _, U0 = covariance_factors([point({})], Calibration())
    _, _, U1 = covariance_factors([point({"outer_ring_accel_y": 8000.0})], Calibration())
    h = 1.0 / math.sqrt(1.0 + (5000.0 / ROLL_OFF_HZ) ** 2) - 1.0  # the band's centre, 5 kHz
    roll0 = [j for j in range(U0.shape[1]) if U0[0, j] == pytest.approx(h * 0.9) and U0[1, j] == pytest.approx(h * 0.9)]
    assert len(roll0) == 1 and U0[2, roll0[0]] == 0.0
    np.testing.assert_array_equal(U1[:, roll0[0]], [0.0, h * 0.9, 0.0])
    others = [j for j in range(U0.shape[1]) if j != roll0[0]]
    np.testing.assert_array_equal(U1[:, others], U0[:, others])
