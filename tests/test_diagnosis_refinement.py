"""Template-ladder refinement and the exact leave-one-point-out score (:mod:`bearing_model.diagnosis.catalogue`).

The engine is replaced by the synthetic bearing of :mod:`tests.support.synthetic_bearing`,
whose outer-ring acceleration has the amplitude a(d) = d (the race-defect depth in um) at
every operating point except one training point (15000 r/min, 1000 N), where the response
turns sharply above 4.5 um:
a(d) = d + 40 (d - 4.5 um) (a regime change, as a guide gap that closes). The recording is
made by the same engine at d = 4 um, below the turn, so the model is exact there and only
the ladder's interpolation can be wrong. The catalogue ladder (1.5, 3, 6 um) interpolates
a(4 um) at that point as 3 + (66 - 3) / 3 = 24 um-equivalents instead of 4, which:

* pulls the fitted depth below 4 um (the point is fitted with the others);
* makes the interpolated leave-one-point-out score negative (the fit without the point,
  ~4 um, is scored there at the interpolated 24);

while an engine run at the left-out estimate scores it at a(4 um) = 4, and rungs half-way to
the neighbours of the rung the fit sits on (2.25 and 4.5 um) let the fit reach 4 um.
"""
from __future__ import annotations

import math

import numpy as np

from bearing_model.diagnosis import catalogue, compare
from bearing_model.diagnosis.locate import cell_of, locate
from bearing_model.diagnosis.recording import read_recording_set
from bearing_model.parameters import BearingSpec

from tests.support.synthetic_bearing import fake_engine, write_recording

TURN_OP = (15000, 1000)  #: (r/min, axial N) of the training point whose response turns
TURN_UM, TURN_SLOPE = 4.5, 40.0
TRUE_DEPTH = 4e-6


def _amplitude_um(spec, op) -> float:
    d = spec.imperfections.outer_defect_depth / 1e-6
    if (round(op.shaft_speed * 60.0 / (2 * math.pi)), round(op.axial_load)) == TURN_OP:
        d += TURN_SLOPE * max(0.0, d - TURN_UM)
    return d


def _points(tmp_path, monkeypatch):
    engine = fake_engine(_amplitude_um)
    monkeypatch.setattr(compare, "simulate_channels", engine)
    monkeypatch.setattr(catalogue, "simulate_channels", engine)
    spec = BearingSpec().replace(**{"imperfections.outer_defect_depth": TRUE_DEPTH})
    write_recording(tmp_path / "rec", engine, spec, 1e12, np.random.default_rng(11))
    points, _ = compare.prepare_points(read_recording_set(tmp_path / "rec"), cache_dir=tmp_path / "cache")
    compare.choose_roles(points)
    cal = compare.calibrate(points)
    catalogue.compute_templates(points, "race_defect", cache_dir=tmp_path / "cache")
    located = {(d["operating_point"], cell_of(d)) for d in locate(points, cal).discoveries if d["role"] == "train"}
    return points, cal, located


def test_exact_leave_one_out_and_midpoint_rungs_follow_a_sharp_turn(tmp_path, monkeypatch):
    points, cal, located = _points(tmp_path, monkeypatch)
    assert {lab for lab, _ in located} == {p.label for p in points if p.role == "train"}
    turn = next(p for p in points if p.label.startswith("15000rpm/1000N"))
    assert turn.role == "train"
    assert [r[0] for r in turn.templates["race_defect"]] == [1.5e-6, 3e-6, 6e-6]
    cache = tmp_path / "cache"

    plain = catalogue.fit_candidate(points, cal, "race_defect", located=located)
    exact = catalogue.fit_candidate(points, cal, "race_defect", located=located, cache_dir=cache, exact_loo=True)
    # the interpolation through the 6 um rung overstates the turn point's response: the fit
    # is pulled below the truth and the interpolated validation fails; the fit itself and
    # its Delta BIC do not depend on how the left-out point is scored
    assert plain.theta < 0.9 * TRUE_DEPTH
    assert plain.delta_bic >= catalogue.STRONG_BIC and plain.located_gain >= catalogue.LOCATED_GAIN_MIN
    assert plain.loo_gain < 0.0 and not plain.passes
    assert exact.theta == plain.theta and exact.delta_bic == plain.delta_bic
    assert exact.loo_gain > 0.0 and exact.passes
    # the engine run at the left-out estimate is not stored as a rung
    assert [r[0] for r in turn.templates["race_defect"]] == [1.5e-6, 3e-6, 6e-6]

    refined = catalogue.refine_candidate(points, cal, exact, located, cache_dir=cache, exact_loo=True)
    rungs = [r[0] for r in turn.templates["race_defect"]]
    assert any(abs(r - 4.5e-6) < 1e-12 for r in rungs)  # half-way from the 3 um rung to the 6 um one
    assert abs(refined.theta / TRUE_DEPTH - 1.0) < 0.05
    assert refined.interval[0] < TRUE_DEPTH < refined.interval[1]
    assert refined.passes and refined.delta_bic > plain.delta_bic


def test_exact_value_change_agrees_with_the_ladder_where_the_response_is_linear(tmp_path, monkeypatch):
    """An engine run at theta and the ladder's interpolation agree at a rung, and between
    rungs wherever the response is linear in the depth; at the turn point, between the 3 and
    6 um rungs, the interpolation overstates the change and the exact run does not. (The
    envelope lines are left out between rungs: the recording's noise compresses them, which
    is not linear in the depth, features.rician_mean.)"""
    points, _, _ = _points(tmp_path, monkeypatch)
    cache = tmp_path / "cache"
    for p in points:
        at_rung = catalogue.exact_value_change(p, "race_defect", 3e-6, cache)
        assert np.allclose(at_rung, catalogue.value_change(p, "race_defect", 3e-6), rtol=1e-9, atol=1e-15)
        exact = catalogue.exact_value_change(p, "race_defect", TRUE_DEPTH, cache)
        ladder = catalogue.value_change(p, "race_defect", TRUE_DEPTH)
        if p.label.startswith("15000rpm/1000N"):
            # a(4 um) = 4 against the interpolated 3 + (66 - 3) / 3 = 24 (module doc)
            assert np.max(np.abs(ladder)) > 4.0 * np.max(np.abs(exact)) > 0.0
        else:
            lin = np.array([not str(c[2]).startswith("env") for c in p.cells])
            assert np.allclose(exact[lin], ladder[lin], rtol=1e-6, atol=1e-12 * np.max(np.abs(ladder)))
    # a value the engine cannot run (a negative depth) gives None, not an exception
    assert catalogue.exact_value_change(points[0], "race_defect", -1.0, cache) is None
