"""Template-ladder refinement and the exact leave-one-point-out score (:mod:`bearing_model.diagnosis.catalogue`).

The engine is replaced by a synthetic bearing whose outer-ring acceleration is a known
function of the race-defect depth d: carriers at 1.5-9 kHz, amplitude-modulated at the
ball-pass order, of amplitude a(d) = d at every operating point except one training point
(15000 r/min, 1000 N), where the response turns sharply above 4.5 um:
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
from bearing_model.diagnosis.recording import read_recording_set, write_run
from bearing_model.diagnosis.simcache import sensor_chain
from bearing_model.parameters import BearingSpec, OperatingPoint

FS = 50000.0
CARRIERS = ((1500.0, 0.1), (3000.0, 0.1), (5000.0, 0.12), (7000.0, 0.15), (9000.0, 0.2))  #: (Hz, m/s^2 per um)
NOISE = {"cage_y": 2e-7, "cage_z": 2e-7, "cage_speed": 0.3, "shaft_speed": 0.05, "friction_torque": 2e-4,
         "outer_ring_accel_y": 0.3, "outer_ring_accel_z": 0.3, "temperature": 0.05}
OPS = ((10000, 1000), (15000, 1000), (15000, 1200), (20000, 1000), (20000, 1200))
TURN_OP = (15000, 1000)
TURN_UM, TURN_SLOPE = 4.5, 40.0
WINDOW = 0.04
TRUE_DEPTH = 4e-6


def _amplitude_um(depth, op) -> float:
    d = depth / 1e-6
    rpm = round(op.shaft_speed * 60.0 / (2 * math.pi))
    if (rpm, round(op.axial_load)) == TURN_OP:
        d += TURN_SLOPE * max(0.0, d - TURN_UM)
    return d


def _fake_channels(spec, op, window, startup=0.0, settings=None, cache_dir=None):
    t = np.arange(int(round(window * FS))) / FS
    ws = op.shaft_speed
    wc = 0.4 * ws * (1.0 + 0.01 * (op.axial_load - 1000.0) / 200.0)
    th_c = wc * t
    mod = 1.0 + 0.5 * np.cos(spec.geometry.n_balls * th_c)
    acc = (_amplitude_um(spec.imperfections.outer_defect_depth, op) * mod
           * sum(a * np.sin(2 * math.pi * f * t + 0.7 * k) for k, (f, a) in enumerate(CARRIERS)))
    full = np.ones(t.size)
    return {"t": t, "cage_y": 1e-5 * np.cos(th_c), "cage_z": 1e-5 * np.sin(th_c), "cage_speed": wc * full,
            "shaft_speed": ws * full, "friction_torque": 0.01 * full, "outer_ring_accel_y": acc,
            "outer_ring_accel_z": 0.3 * acc, "temperature": 98.15 * full, "_status": "ok"}


def _points(tmp_path, monkeypatch):
    monkeypatch.setattr(compare, "simulate_channels", _fake_channels)
    monkeypatch.setattr(catalogue, "simulate_channels", _fake_channels)
    rng = np.random.default_rng(11)
    spec = BearingSpec().replace(**{"imperfections.outer_defect_depth": TRUE_DEPTH})
    for i, (rpm, fa) in enumerate(OPS):
        cond = {"shaft_speed_rpm": rpm, "axial_load_N": fa, "radial_load_N": 800, "ambient_temperature_K": 98.15}
        op = OperatingPoint(shaft_speed=rpm * 2 * math.pi / 60.0, axial_load=fa, radial_load=800.0)
        ch = _fake_channels(spec, op, WINDOW)
        names = [n for n in ch if n not in ("t", "_status")]
        out = sensor_chain(ch["t"], ch, names, FS, 1e12, {}, {}, 0.0, 0.0, NOISE, rng)
        write_run(tmp_path / "rec", f"run{i}", ch["t"], out, cond, {n: {"noise_rms": NOISE[n]} for n in names})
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
