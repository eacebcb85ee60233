"""Diagnosis (issue 4): recording format, features, FDR, sparse regression, catalogue, end to end."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bearing_model.diagnosis import recording as R
from bearing_model.diagnosis.catalogue import CATALOGUE, EFFECT_IDS, screen
from bearing_model.diagnosis.discrepancy import best_subset_loo
from bearing_model.diagnosis.features import extract_features, synchronous_orbit
from bearing_model.diagnosis.locate import benjamini_hochberg
from bearing_model.parameters import BearingSpec

COND = {"shaft_speed_rpm": 15000, "axial_load_N": 1000, "radial_load_N": 800, "ambient_temperature_K": 98.15}


def _write(tmp_path, n=200, name="run1", **kw):
    t = np.arange(n) / 50000.0
    ch = {"cage_y": 1e-6 * np.sin(400 * t), "cage_speed": np.full(n, 620.0)}
    return R.write_run(tmp_path, name, t, ch, COND, {"cage_y": {"noise_rms": 2e-7}}, **kw)


def _edit_json(jp, fn):
    d = json.loads(jp.read_text())
    fn(d)
    jp.write_text(json.dumps(d))


def test_round_trip(tmp_path):
    cp, jp = _write(tmp_path)
    runs = R.read_recording_set(tmp_path)
    assert len(runs) == 1
    r = runs[0]
    t = np.arange(200) / 50000.0
    np.testing.assert_allclose(r.t, t, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.channels["cage_y"], 1e-6 * np.sin(400 * t), rtol=1e-13)
    assert r.noise_rms == {"cage_y": 2e-7}
    assert r.warnings == []


@pytest.mark.parametrize("mutate, where", [
    (lambda d: d.pop("conditions"), "key 'conditions'"),
    (lambda d: d["conditions"].pop("radial_load_N"), "conditions.radial_load_N"),
    (lambda d: d["conditions"].update(axial_load_kN=d["conditions"].pop("axial_load_N") / 1000), "axial_load_N"),
    (lambda d: d["channels"]["cage_y"].update(unit="mm"), "channels.cage_y.unit"),
    (lambda d: d["channels"].update(friction_torque={"unit": "N m"}), "channels.friction_torque"),
    (lambda d: d.update(format="bearing-recording/2"), "format"),
    (lambda d: d.update(sample_rate_Hz=10000), "sample_rate_Hz"),
    (lambda d: d["channels"]["cage_y"].update(noise_rms=-1), "channels.cage_y.noise_rms"),
    (lambda d: d["channels"]["cage_y"].update(bandwidth_Hz=0), "channels.cage_y.bandwidth_Hz"),
    (lambda d: d["channels"]["cage_y"].update(bandwidth_Hz="8 kHz"), "channels.cage_y.bandwidth_Hz"),
])
def test_json_errors_name_file_and_field(tmp_path, mutate, where):
    cp, jp = _write(tmp_path)
    _edit_json(jp, mutate)
    with pytest.raises(R.RecordingError) as e:
        R.read_recording_set(tmp_path)
    msg = str(e.value)
    assert str(jp.name) in msg and where in msg


def test_stated_bandwidth_is_read_and_complete_only_when_every_channel_states_it(tmp_path):
    """``bandwidth_Hz`` per channel is read into ``Run.bandwidth_hz``. The set is "stated"
    (no cut-off profiled) only when every standard channel of every run states one, equal or
    not (each is applied to its own channel); when only some do, a note counts them and
    names the first without one."""
    from bearing_model.diagnosis.bandwidth import stated_bandwidth

    cp, jp = _write(tmp_path)
    assert stated_bandwidth(R.read_recording_set(tmp_path)) == (False, None)
    _edit_json(jp, lambda d: d["channels"]["cage_y"].update(bandwidth_Hz=8000.0))
    runs = R.read_recording_set(tmp_path)
    assert runs[0].bandwidth_hz == {"cage_y": 8000.0}
    complete, note = stated_bandwidth(runs)
    assert not complete and "stated for 1 of 2 channels" in note and "not for run1:cage_speed" in note
    _edit_json(jp, lambda d: d["channels"].update(cage_speed={"unit": "rad/s", "bandwidth_Hz": 5000.0}))
    runs = R.read_recording_set(tmp_path)
    assert runs[0].bandwidth_hz == {"cage_y": 8000.0, "cage_speed": 5000.0}
    assert stated_bandwidth(runs) == (True, None)


def test_stated_bandwidth_filters_the_model_run_per_channel():
    """An engine run is compared through each channel's stated cut-off: a stated channel's
    tone is attenuated by the closed-form gain of the bilinear first-order low-pass,
    |H| = 1 / sqrt(1 + (f_w / fc)^2) with the warped frequency f_w = (fs / pi) tan(pi f / fs),
    a channel without one is left as it is, and a profiled cut-off reaches only the channels
    that state none."""
    from bearing_model.diagnosis.compare import _sim_features

    fs, n, f0 = 50000.0, 4000, 5000.0
    t = np.arange(n) / fs
    tone = np.sin(2 * np.pi * f0 * t)
    ch = {"t": t, "cage_speed": np.full(n, 400.0), "shaft_speed": np.full(n, 1047.0),
          "outer_ring_accel_y": tone.copy(), "outer_ring_accel_z": tone.copy(), "_status": "ok"}

    def band_rms(fsx, name):
        return abs(fsx.value[(name, "stationary", "band:2000-8000Hz")])

    def gain(fc):
        return 1.0 / math.sqrt(1.0 + (fs / math.pi * math.tan(math.pi * f0 / fs) / fc) ** 2)

    plain = _sim_features(ch, 9)
    one = _sim_features(ch, 9, stated_hz={"outer_ring_accel_y": 5000.0})
    assert band_rms(one, "outer_ring_accel_y") / band_rms(plain, "outer_ring_accel_y") == pytest.approx(gain(5000.0), rel=0.01)
    assert band_rms(one, "outer_ring_accel_z") == band_rms(plain, "outer_ring_accel_z")
    both = _sim_features(ch, 9, cutoff_hz=2500.0, stated_hz={"outer_ring_accel_y": 5000.0})
    assert band_rms(both, "outer_ring_accel_y") == band_rms(one, "outer_ring_accel_y")
    assert band_rms(both, "outer_ring_accel_z") / band_rms(plain, "outer_ring_accel_z") == pytest.approx(gain(2500.0), rel=0.01)


def test_kn_key_names_accepted_key(tmp_path):
    cp, jp = _write(tmp_path)
    _edit_json(jp, lambda d: d["conditions"].update(axial_load_kN=1.0))
    with pytest.raises(R.RecordingError, match=r"conditions\.axial_load_kN.*use 'axial_load_N'"):
        R.read_recording_set(tmp_path)


def test_bad_json_line(tmp_path):
    cp, jp = _write(tmp_path)
    jp.write_text('{\n "format": "bearing-recording/1",\n "bearing": ,\n}')
    with pytest.raises(R.RecordingError, match=r"run1\.json: line 3 column"):
        R.read_recording_set(tmp_path)


def _csv_lines(cp):
    return cp.read_text().splitlines()


def test_csv_errors_name_line(tmp_path):
    cp, jp = _write(tmp_path)
    lines = _csv_lines(cp)
    lines[10] = lines[10].split(",")[0] + ",abc,620"
    cp.write_text("\n".join(lines) + "\n")
    with pytest.raises(R.RecordingError, match=r"run1\.csv: line 11, column 'cage_y': a number expected"):
        R.read_recording_set(tmp_path)
    cp, jp = _write(tmp_path)
    lines = _csv_lines(cp)
    lines[20], lines[21] = lines[21], lines[20]
    cp.write_text("\n".join(lines) + "\n")
    with pytest.raises(R.RecordingError, match=r"line 2[12], column 'time': strictly increasing"):
        R.read_recording_set(tmp_path)
    cp, jp = _write(tmp_path)
    lines = _csv_lines(cp)
    lines[5] = "1,2"
    cp.write_text("\n".join(lines) + "\n")
    with pytest.raises(R.RecordingError, match=r"line 6: 3 comma-separated fields expected, got 2"):
        R.read_recording_set(tmp_path)
    cp, jp = _write(tmp_path)
    lines = _csv_lines(cp)
    lines[0] = "t,cage_y,cage_speed"
    cp.write_text("\n".join(lines) + "\n")
    with pytest.raises(R.RecordingError, match=r"line 1: first column 'time' expected"):
        R.read_recording_set(tmp_path)


def test_non_uniform_grid(tmp_path):
    n = 200
    t = np.arange(n) / 50000.0
    t[100:] += 0.3e-5
    ch = {"cage_y": np.zeros(n)}
    cp, jp = R.write_run(tmp_path, "run1", t, ch, COND)
    with pytest.raises(R.RecordingError, match="uniform sampling expected"):
        R.read_recording_set(tmp_path)
    _edit_json(jp, lambda d: d.update(uniform_sampling=False))
    assert R.read_recording_set(tmp_path)[0].t.size == n


def test_missing_samples_tolerance(tmp_path):
    cp, jp = _write(tmp_path, n=2000)
    lines = _csv_lines(cp)
    for i in (10, 20, 30, 40, 50):          # 5 missing: tolerated (max(5, 0.1 % of 2000 = 2))
        f = lines[i].split(",")
        f[1] = ""
        lines[i] = ",".join(f)
    cp.write_text("\n".join(lines) + "\n")
    r = R.read_recording_set(tmp_path)[0]
    assert any("5 missing samples" in w for w in r.warnings)
    assert np.all(np.isfinite(r.channels["cage_y"]))
    f = lines[60].split(",")
    f[1] = ""
    lines[60] = ",".join(f)
    cp.write_text("\n".join(lines) + "\n")
    with pytest.raises(R.RecordingError, match=r"column 'cage_y': 6 missing samples \(first at line 11\)"):
        R.read_recording_set(tmp_path)


def test_unknown_column_kept_and_reported(tmp_path):
    cp, jp = _write(tmp_path)
    lines = _csv_lines(cp)
    lines = [lines[0] + ",rig_flow"] + [ln + ",1.5" for ln in lines[1:]]
    cp.write_text("\n".join(lines) + "\n")
    r = R.read_recording_set(tmp_path)[0]
    assert "rig_flow" in r.unknown and "rig_flow" not in r.channels
    assert any("rig_flow" in w and "not a standard channel" in w for w in r.warnings)


def test_csv_without_json(tmp_path):
    _write(tmp_path)
    (tmp_path / "orphan.csv").write_text("time,cage_y\n0,0\n1,0\n")
    with pytest.raises(R.RecordingError, match=r"orphan\.csv: file: no orphan\.json"):
        R.read_recording_set(tmp_path)


def test_features_orders_and_runout():
    fs = 50000.0
    t = np.arange(8000) / fs
    wc = 600.0
    th = wc * t
    z = np.zeros_like(t)
    sig = {"cage_y": 3e-6 * np.cos(th) + 2e-6 * np.cos(10 * th + 0.4), "cage_z": 3e-6 * np.sin(th),
           "friction_torque": 0.01 + 1e-3 * np.cos(2 * th)}
    f = extract_features(t, sig, np.full_like(t, wc), np.full_like(t, 1500.0))
    assert abs(f.value[("cage_y", "cage", 10)]) == pytest.approx(2e-6, rel=0.02)
    assert abs(f.value[("friction_torque", "cage", 2)]) == pytest.approx(1e-3, rel=0.02)
    assert f.value[("friction_torque", "stationary", "DC")] == pytest.approx(0.01, rel=1e-3)
    # forward whirl: all in +1, runout-free forward component keeps it
    assert abs(f.value[("cage_orbit", "cage", 1)]) == pytest.approx(3e-6, rel=0.02)
    assert abs(f.value[("cage_orbit", "cage", "fwd1")]) == pytest.approx(3e-6, rel=0.02)
    # pure y-probe runout: +1 and -1 equal, removed from fwd1 whatever its phase
    for ph in (0.0, 1.1, 2.5):
        g = extract_features(t, {"cage_y": 1e-6 * np.cos(th + ph), "cage_z": z}, np.full_like(t, wc),
                             np.full_like(t, 1500.0))
        assert abs(g.value[("cage_orbit", "cage", 1)]) == pytest.approx(0.5e-6, rel=0.02)
        assert abs(g.value[("cage_orbit", "cage", "fwd1")]) < 0.02e-6


def test_synchronous_orbit_recovers_the_whirl_from_noise_ten_times_its_size():
    """A whirl of known orders (+1: 30 um, -2: 10 um, +3: 5 um) under probe noise of 300 um
    per sample: the orbit rebuilt from the orbit cells follows the noise-free orbit to within
    3x the averaging's prediction, sigma sqrt(2 sum w^2) / sum w per order (Hann window, 6
    orders), while the samples scatter by 300 um."""
    fs, wc, sd = 50000.0, 600.0, 300e-6
    t = np.arange(40000) / fs
    th = wc * t
    r0 = lambda a: 30e-6 * np.exp(1j * a) + 10e-6 * np.exp(-2j * a) + 5e-6 * np.exp(3j * a)  # noqa: E731
    rng = np.random.default_rng(5)
    y = r0(th).real + rng.normal(0.0, sd, t.size)
    z = r0(th).imag + rng.normal(0.0, sd, t.size)
    f = extract_features(t, {"cage_y": y, "cage_z": z}, np.full_like(t, wc), np.full_like(t, 1500.0))
    cells = list(f.value)
    orbit = synchronous_orbit(cells, [f.value[c] for c in cells], n=720)
    ref = r0(np.linspace(0.0, 2 * math.pi, 720))
    w = np.hanning(t.size)
    predicted = sd * math.sqrt(2.0 * np.sum(w * w)) / np.sum(w) * math.sqrt(6.0)
    err = np.sqrt(np.mean(np.abs(orbit - (ref - np.mean(r0(th)))) ** 2))
    assert err < 3.0 * predicted
    assert predicted < 0.25 * 30e-6  # the whirl stands well above the averaged noise
    # noise-free: exact up to the window's leakage
    g = extract_features(t, {"cage_y": r0(th).real, "cage_z": r0(th).imag}, np.full_like(t, wc),
                         np.full_like(t, 1500.0), noise=False)
    exact = synchronous_orbit(list(g.value), list(g.value.values()), n=720)
    assert np.max(np.abs(exact - (ref - np.mean(r0(th))))) < 0.01 * 30e-6
    assert synchronous_orbit([("cage_y", "cage", 1)], [1.0]).size == 0


def test_features_without_noise_levels_have_the_same_values():
    rng = np.random.default_rng(3)
    fs, n = 50000.0, 4000
    t = np.arange(n) / fs
    sig = {c: rng.standard_normal(n) for c in ("cage_y", "cage_z", "cage_speed", "friction_torque",
                                               "outer_ring_accel_y", "outer_ring_accel_z")}
    a = extract_features(t, sig, np.full(n, 600.0), np.full(n, 1500.0))
    b = extract_features(t, sig, np.full(n, 600.0), np.full(n, 1500.0), noise=False)
    assert a.value.keys() == b.value.keys() and len(a.value) > 100
    assert all(a.value[c] == b.value[c] for c in a.value)
    assert len(a.sigma) == len(a.value) and b.sigma == {}


def test_shared_phasors_and_one_spectrum_per_channel_change_no_value(monkeypatch):
    """extract_features computes exp(-i k theta) once per order for all channels (records up
    to PHASOR_CACHE_SAMPLES) and each channel's spectrum once for all its bands: every value
    and noise level is bit-identical to computing them per channel and per band, and a band
    RMS is that of its single-band call. A sinusoid of amplitude 2 in a band has RMS
    2 / sqrt(2) there (Parseval, Hann-window power corrected)."""
    from bearing_model.diagnosis import features

    rng = np.random.default_rng(8)
    fs, n = 50000.0, 4000
    t = np.arange(n) / fs
    sig = {c: rng.standard_normal(n) for c in ("cage_y", "cage_z", "cage_speed", "friction_torque",
                                               "outer_ring_accel_y", "outer_ring_accel_z")}
    wc = 600.0 + rng.standard_normal(n)
    a = extract_features(t, sig, wc, np.full(n, 1500.0), env_noise_rms={"outer_ring_accel_y": 0.3})
    monkeypatch.setattr(features, "PHASOR_CACHE_SAMPLES", 0)  # every channel computes its own
    b = extract_features(t, sig, wc, np.full(n, 1500.0), env_noise_rms={"outer_ring_accel_y": 0.3})
    assert a.value.keys() == b.value.keys() and a.sigma.keys() == b.sigma.keys() and len(a.value) > 150
    assert all(a.value[c] == b.value[c] for c in a.value) and all(a.sigma[c] == b.sigma[c] for c in a.sigma)
    x = sig["friction_torque"]
    bands = [(20.0, 500.0), (500.0, 2000.0), (2000.0, 8000.0)]
    assert features._band_rms_many(x, fs, bands) == [features._band_rms(x, fs, lo, hi) for lo, hi in bands]
    tone = 2.0 * np.sin(2 * np.pi * 1000.0 * t)
    assert features._band_rms(tone, fs, 500.0, 2000.0) == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-3)


def test_feature_noise_level_matches_white_noise():
    rng = np.random.default_rng(0)
    fs, n = 50000.0, 4000
    t = np.arange(n) / fs
    s = 1e-6
    lv = [extract_features(t, {"friction_torque": s * rng.standard_normal(n)}, np.full(n, 600.0),
                           np.full(n, 1500.0)).sigma[("friction_torque", "cage", 5)] for _ in range(20)]
    w = np.hanning(n)
    expect = 2 * s * math.sqrt(np.sum(w * w)) / np.sum(w)
    assert np.mean(lv) == pytest.approx(expect, rel=0.2)


def test_band_noise_level_is_carried_through_the_noise_subtraction():
    """A 2-8 kHz band that is 14 % bearing and 86 % sensor noise (the benchmark's accelerometers
    at 10,000 r/min): the recorded band RMS minus the stated white noise's power is unbiased,
    and the noise level reported for it matches its scatter over 200 records (measured, not
    from the formula), which is about 3 x the scatter of the recorded RMS itself (the level
    reported until 2026-12-23)."""
    from bearing_model.diagnosis.compare import _measured_features
    from bearing_model.diagnosis.features import _band_rms
    from bearing_model.diagnosis.recording import Run

    rng = np.random.default_rng(3)
    fs, n, nr, a_s = 50000.0, 10000, 0.3, 0.06
    t = np.arange(n) / fs
    f = np.linspace(2100.0, 7900.0, 40)  # the bearing's part: 40 tones of a_s RMS in all
    cell = ("outer_ring_accel_z", "stationary", "band:2000-8000Hz")
    vals, sigs, tot = [], [], []
    for _ in range(200):
        ph = rng.uniform(0.0, 2 * math.pi, f.size)
        x = a_s * math.sqrt(2.0 / f.size) * np.cos(2 * math.pi * f[:, None] * t + ph[:, None]).sum(0)
        x = x + nr * rng.standard_normal(n)
        run = Run("r", t, {"outer_ring_accel_z": x}, {}, {}, {"shaft_speed_rpm": 10000.0}, {"outer_ring_accel_z": nr},
                  [], None, None)
        feats, _ = _measured_features(run, 10, 420.0)
        vals.append(feats.value[cell])
        sigs.append(feats.sigma[cell])
        tot.append(_band_rms(x - x.mean(), fs, 2000.0, 8000.0))
    emp = np.std(vals, ddof=1)
    assert np.mean(vals) == pytest.approx(a_s, rel=0.05)
    assert emp > 2.0 * np.std(tot, ddof=1)
    assert np.median(sigs) == pytest.approx(emp, rel=0.3)


def test_benjamini_hochberg():
    p = np.array([0.001, 0.008, 0.039, 0.041, 0.042, 0.06, 0.074, 0.205, 0.212, 0.216])
    assert benjamini_hochberg(p, 0.05).tolist() == [True, True] + [False] * 8
    assert not benjamini_hochberg(np.linspace(0.2, 1.0, 50), 0.05).any()


def test_a_named_effect_that_leaves_as_much_located_is_not_an_explanation():
    """check_explains keeps a name whose fit leaves fewer cells located than the nominal
    model and less evidence in them (the benchmark's right names: 3 of 7 cells, none of 12,
    none of none), or the same cells with less evidence (gravity_70021: 1 of 1, 5.5 against
    5.9); it turns "unexplained" one that leaves as many cells or more with new ones among
    them (race_defect on a strong out-of-catalogue waviness: 24 of 22) or as much evidence
    (14 of 14 at the same p), that creates discoveries where there were none, or that leaves
    fewer cells with more evidence (the waviness at 6 um: 38 of 40 cells, evidence 1260
    against 774); other verdicts are left alone."""
    from types import SimpleNamespace as NS

    from bearing_model.diagnosis.catalogue import Verdict
    from bearing_model.diagnosis.pipeline import check_explains, mismatch_evidence

    def found(n, p=1e-6, point="20000rpm/1000N"):
        return NS(discoveries=[{"p": p, "channel": "outer_ring_accel_y", "frame": "cage", "order": k,
                                "operating_point": point} for k in range(n)])

    assert mismatch_evidence(found(3, 1e-4)) == pytest.approx(12.0)
    named = Verdict("named", "race_defect", [], "race_defect: Delta BIC 1504")
    for before, after in ((found(7), found(3)), (found(12), found(0)), (found(0), found(0)),
                          (found(2, 1e-10), found(1, 1e-6)), (found(1, 1.3e-6), found(1, 3.3e-6)),
                          (found(2, 1e-9), found(2, 1e-8))):
        v, fig = check_explains(named, before, after)
        assert v is named and fig["kept"]
    # as many cells, less evidence, but one of them where the nominal model matched
    moved = NS(discoveries=found(1, 1e-8).discoveries + found(1, 1e-8, point="15000rpm/1000N").discoveries)
    for before, after in ((found(22), found(24)), (found(14), found(14)), (found(0), found(1)),
                          (found(40, 1e-8), found(38, 1e-12)), (found(2, 1e-10), moved)):
        v, fig = check_explains(named, before, after)
        n0, n1 = len(before.discoveries), len(after.discoveries)
        assert not fig["kept"] and v.verdict == "unexplained" and v.effect is None
        assert f"{n1} cells are located against {n0}" in v.reason and "race_defect" in v.reason
        assert f"{mismatch_evidence(after):.1f} against {mismatch_evidence(before):.1f}" in v.reason
        assert (fig["located_before"], fig["located_after"]) == (n0, n1)
        assert fig["evidence_after"] == mismatch_evidence(after)
    # the figures count the discoveries in cells the nominal model matched
    assert check_explains(named, found(3), found(2, point="15000rpm/1000N"))[1]["located_after_new"] == 2
    assert check_explains(named, found(3), found(2))[1]["located_after_new"] == 0
    v, fig = check_explains(named, found(5), None)
    assert v is named and fig is None
    amb = Verdict("ambiguous", None, [], "tied", ["gas_drag", "traction_change"])
    assert check_explains(amb, found(3), found(5)) == (amb, None)


def test_an_unexplained_verdict_says_which_rule_the_best_candidate_misses():
    """With located cells and no candidate passing, the reason names the candidate of largest
    Delta BIC and the rule it misses; for a leave-one-point-out gain that is not positive, the
    fold that loses most, its estimate and the other folds' gains (verdict.json keeps them)."""
    from bearing_model.diagnosis.catalogue import Fit, select

    folds = [{"left_out": "10000rpm/1000N", "theta": 4.1, "gain": 33.1},
             {"left_out": "15000rpm/1000N", "theta": 2.5, "gain": 87.9},
             {"left_out": "20000rpm/1000N", "theta": 13.9, "gain": -123.0}]
    # the held-out points lose too: with them the out-of-sample gain is -7.0 (no rescue by the
    # majority of folds, test_most_folds_improving_and_a_positive_out_of_sample_gain_validate)
    best = Fit("land_damping", 4.1, (0.0, 17.0), 0.0, 0.0, 100, 268.7, -2.0, -5.0, located_gain=0.92,
               loo_folds=folds)
    weak = Fit("gravity", 9.0, (0.0, 20.0), 0.0, 0.0, 100, 3.0, 5.0, 1.0, located_gain=0.5)
    disc = [{"operating_point": f["left_out"]} for f in folds]  # discoveries at three points
    v = select([], None, [weak, best], located=True, discoveries=disc)
    assert v.verdict == "unexplained" and v.effect is None
    assert "best land_damping (4.1 N s/m): Delta BIC 268.7, 92 %" in v.reason
    assert "leave-one-point-out gain -2.0 <= 0 (without 20000rpm/1000N the estimate is 13.9 N s/m" in v.reason
    assert "chi^2 gain is -123.0; the other folds +33.1, +87.9)" in v.reason
    assert "268.7 < 6" not in v.reason and "gravity" not in v.reason
    assert best.to_dict()["loo_folds"] == folds and "loo_folds" not in weak.to_dict()
    v = select([], None, [weak], located=True, discoveries=disc)
    assert "best gravity" in v.reason and "Delta BIC 3.0 < 6" in v.reason and "without" not in v.reason


def test_most_folds_improving_and_a_positive_out_of_sample_gain_validate():
    """Leave-one-point-out (catalogue.Fit.loo_validates): a fit whose folds' sum is not positive
    passes when most folds improve their left-out point and the gain of every point scored by
    a fit that did not see it (folds + held-out points) is positive; the reason says so. The
    folds are land_damping_56008's of the benchmark (one fold cannot pin a saturating effect)."""
    from bearing_model.diagnosis.catalogue import Fit, select

    def fit(gains, heldout, eid="land_damping", dbic=335.8):
        folds = [{"left_out": f"p{i}", "theta": 4.5, "gain": g} for i, g in enumerate(gains)]
        return Fit(eid, 4.5, (0.0, 15.3), 0.0, 0.0, 100, dbic, float(sum(gains)), heldout, located_gain=0.96,
                   loo_folds=folds)

    ld = fit([34.6, 30.5, 56.7, -122.4], 212.2)
    assert ld.loo_gain < 0 and ld.loo_validates and ld.passes
    disc = [{"operating_point": p} for p in ("p0", "p1", "p2")]
    v = select([], None, [ld], located=True, discoveries=disc)
    assert v.verdict == "named" and v.effect == "land_damping"
    assert ("leave-one-point-out chi^2 gain -0.6 (<= 0, but 3 of 4 folds improve their left-out point and "
            "with the held-out gain 212.2 the out-of-sample gain is 211.6 > 0)") in v.reason
    # the held-out points do not make up the folds' loss
    assert not fit([34.6, 30.5, 56.7, -122.4], 0.5).passes
    # one fold lost far more than the others and the held-out points gained: refused
    assert not fit([10.0, 16.0, 18.0, -218.0], 11.1, "traction_change").passes
    # half of the folds improving is not most of them
    assert not fit([60.0, 50.0, -55.0, -56.0], 300.0).passes
    # a positive sum validates as before, whatever the held-out points
    assert fit([5.0, 4.0, -1.0, -2.0], -50.0).loo_validates
    # without folds (fewer than two training points) nothing rescues a sum that is not positive
    assert not Fit("gravity", 9.8, (0.0, 20.0), 0.0, 0.0, 100, 40.0, 0.0, 30.0, located_gain=0.9).passes


def test_a_name_the_criterion_strongly_disfavours_is_ambiguous():
    """A passing candidate is not named when one that fails the validation fits better by
    Delta BIC >= 6 (catalogue.outfitting): the verdict is "ambiguous" between them. Within 6
    the validation decides, and the passing one is named. Signature route: only candidates
    its shape test detects count, and only fits of the same route; the figures are those of
    pocket_wear_86003 of the benchmark (land_damping named, pocket_wear better by 15.8)."""
    from bearing_model.diagnosis.catalogue import STRONG_BIC, Fit, outfitting, select

    def cell_fit(eid, dbic, located_gain):
        return Fit(eid, 1.0, (0.0, 2.0), 0.0, 0.0, 100, dbic, 5.0, 3.0, located_gain=located_gain)

    disc = [{"operating_point": p} for p in ("p0", "p1")]
    ld = cell_fit("land_damping", 50.0, 0.5)
    for dbic, expect in ((50.0 + STRONG_BIC, "ambiguous"), (50.0 + STRONG_BIC - 0.1, "named")):
        pw = cell_fit("pocket_wear", dbic, 0.1)          # explains < 20 % of the located cells
        assert ld.passes and not pw.passes
        v = select([], None, [ld, pw], located=True, discoveries=disc)
        assert v.verdict == expect, (dbic, v.reason)
        if expect == "ambiguous":
            assert v.effect is None and v.tied == ["land_damping", "pocket_wear"]
            assert "pocket_wear fits better by Delta BIC 6.0 (>= 6) and does not pass" in v.reason
            assert "does not pass (pocket_wear (1 m): Delta BIC 56.0, 10 % of the located cells' chi^2 explained < 20 %" in v.reason
        else:
            assert v.effect == "land_damping"

    def sig_fit(eid, dbic, p, heldout_p):
        return Fit(eid, 1.0, (0.0, 2.0), 0.0, 0.0, 100, dbic, 30.0, 20.0, route="signature", signature_p=p,
                   signature_threshold=0.01 / 11, heldout_p=heldout_p, heldout_threshold=0.05, loo_p=0.04)

    best = sig_fit("land_damping", 48.8, 1.5e-4, 0.04)
    pw = sig_fit("pocket_wear", 64.6, 6.3e-18, 0.08)
    undetected = sig_fit("gas_drag", 90.0, 8.6e-3, None)
    other_route = cell_fit("gravity", 200.0, 0.1)
    assert best.passes and not pw.passes
    assert outfitting(best, [best, pw, undetected, other_route]) == [pw]
    assert outfitting(pw, [best, pw]) == []                # a rival must fail, and fit better


def test_a_lead_of_exactly_strong_bic_names_in_both_routes():
    """Kass & Raftery's "strong" is Delta BIC >= 6: a passing candidate that leads the next
    passing one by exactly ``STRONG_BIC`` is named, one that leads by less is tied with it
    (catalogue.tied_with, shared by the cell route's select and the signature route; the
    cell route used to tie at exactly 6)."""
    from bearing_model.diagnosis.catalogue import STRONG_BIC, Fit, select, tied_with

    def cell_fit(eid, dbic):
        return Fit(eid, 1.0, (0.0, 2.0), 0.0, 0.0, 100, dbic, 5.0, 3.0, located_gain=0.9)

    def sig_fit(eid, dbic):
        return Fit(eid, 1.0, (0.0, 2.0), 0.0, 0.0, 100, dbic, 30.0, 20.0, route="signature", signature_p=1e-6,
                   signature_threshold=0.01 / 11, heldout_p=0.04, heldout_threshold=0.05, loo_p=0.04)

    disc = [{"operating_point": p} for p in ("p0", "p1")]
    for make in (cell_fit, sig_fit):
        best = make("land_damping", 50.0)
        at = make("pocket_wear", 50.0 - STRONG_BIC)
        near = make("gravity", 50.0 - STRONG_BIC + 0.01)
        assert best.passes and at.passes and near.passes
        assert tied_with(best, [best, at]) == []
        assert tied_with(best, [best, at, near]) == [near]
    v = select([], None, [cell_fit("land_damping", 50.0), cell_fit("pocket_wear", 50.0 - STRONG_BIC)],
               located=True, discoveries=disc)
    assert v.verdict == "named" and v.effect == "land_damping", v.reason
    v = select([], None, [cell_fit("land_damping", 50.0), cell_fit("pocket_wear", 50.0 - STRONG_BIC + 0.01)],
               located=True, discoveries=disc)
    assert v.verdict == "ambiguous" and v.tied == ["land_damping", "pocket_wear"], v.reason


def test_a_mismatch_at_one_point_says_where_and_what_would_tell():
    """The reason of a "none" for discoveries at one operating point only names the number of
    cells, the strongest one with its p, and where further recordings would tell."""
    from bearing_model.diagnosis.catalogue import select, single_point_note

    disc = [{"channel": "outer_ring_accel_y", "frame": "cage", "order": 20, "operating_point": "20000rpm/1000N",
             "p": 9e-19},
            {"channel": "outer_ring_accel_z", "frame": "cage", "order": 20, "operating_point": "20000rpm/1000N",
             "p": 3e-31}]
    note = single_point_note(disc)
    assert note.startswith("2 cells located at 20000rpm/1000N only, the strongest "
                           "outer_ring_accel_z|cage|20x (p 3e-31)")
    assert "operating points near 20000rpm/1000N" in note
    assert single_point_note(disc[:1]).startswith("1 cell located at")
    v = select([], None, [], located=True, discoveries=disc)
    assert v.verdict == "none" and v.reason.endswith(f"not a systematic mismatch ({note})")


def test_shared_support_is_chosen_by_all_cells_together():
    """Three cells of four points each follow the same law y = a_c x^2 with their own a_c; on
    its own the noisiest cell's four points are predicted best by a constant (it holds a
    large alternating error), together the cells choose x^2, and every cell keeps its own
    coefficient. Residuals that predict nothing out of sample give the empty support."""
    from bearing_model.diagnosis.discrepancy import shared_support_loo

    x = np.array([1.0, 1.2, 1.5, 2.0])
    X = np.column_stack([np.ones(4), x, x * x])
    a = [1.0, -2.0, 3.0]
    blocks = [(X, ac * x * x, np.ones(4)) for ac in a[:2]]
    noisy = (X, 0.3 * x * x + np.array([0.5, -0.5, 0.5, -0.5]), np.ones(4))
    sup1, _, _, _ = shared_support_loo([noisy], 1)
    assert sup1 != (2,)
    sup, xis, loo, loo0 = shared_support_loo(blocks + [noisy], 1)
    assert sup == (2,)
    np.testing.assert_allclose([xi[2] for xi in xis[:2]], a[:2], rtol=1e-12)
    assert np.count_nonzero(xis[2]) == 1 and loo < loo0
    flip = (X, np.array([1.0, -1.0, 1.0, -1.0]), np.ones(4))
    sup, xis, loo, loo0 = shared_support_loo([flip, flip], 1)
    assert sup == () and loo == loo0 and not np.any(xis)


def test_a_cell_the_shared_support_predicts_worse_than_nothing_is_left_uncorrected():
    """Two cells follow y = a_c x^2 and choose the support x^2; a third holds only an
    alternating error, which an x^2 fit without each point predicts worse than no correction
    (asserted first). With the opt-out that cell gets no coefficient and the summed
    cross-validation error counts it uncorrected; the support and the other cells' fits are
    those of the fit without the opt-out."""
    from bearing_model.diagnosis.discrepancy import _loo_error, shared_support_loo

    x = np.array([1.0, 1.2, 1.5, 2.0])
    X = np.column_stack([np.ones(4), x, x * x])
    good = [(X, ac * x * x, np.ones(4)) for ac in (1.0, -2.0)]
    flip = (X, 0.05 * np.array([1.0, -1.0, 1.0, -1.0]), np.ones(4))
    own, none = _loo_error(*flip, [2]), float(np.sum(flip[1] ** 2))
    assert own > none
    sup0, xis0, loo0, empty0 = shared_support_loo(good + [flip], 1)
    sup, xis, loo, empty = shared_support_loo(good + [flip], 1, opt_out=True)
    assert sup == sup0 == (2,) and empty == empty0
    assert np.count_nonzero(xis0[2]) == 1 and not np.any(xis[2])
    np.testing.assert_array_equal(np.array(xis[:2]), np.array(xis0[:2]))
    assert loo == pytest.approx(loo0 - own + none, rel=1e-12) and loo < loo0


def test_a_correction_is_not_extrapolated_beyond_its_training_points():
    """Fitted on x in [1, 2] as a x^2 (library 1, x, x^2): inside that range the correction is
    the fitted law, beyond it each term is held at its training range's edge, so at x = 3 it
    is that at x = 2 and at x = 0.5 that at x = 1, and the point is reported as held."""
    from bearing_model.diagnosis.discrepancy import applied_change

    def lib(x):
        return np.array([1.0, x, x * x])

    train = np.array([lib(x) for x in (1.0, 1.2, 1.5, 2.0)])
    xi = np.array([0.0, 0.0, 3.0])
    d, held = applied_change(lib(1.7), train, xi)
    assert d == pytest.approx(3.0 * 1.7 ** 2, rel=1e-12) and not held
    d, held = applied_change(lib(3.0), train, xi)
    assert d == pytest.approx(3.0 * 4.0, rel=1e-12) and held
    d, held = applied_change(lib(0.5), train, xi)
    assert d == pytest.approx(3.0 * 1.0, rel=1e-12) and held
    # a clipped term the correction does not use is not reported as held
    assert applied_change(np.array([1.0, 3.0, 2.25]), train, xi) == (pytest.approx(3.0 * 2.25, rel=1e-12), False)


def test_best_subset_recovers_sparse_terms_and_declines_to_interpolate():
    """Noise-free data of two library terms: the cross-validated support is exactly those
    two (a superset predicts as well and loses the tie). Four points of a pure offset plus a
    small alternating part: an interpolating fit of four terms is never tried, and the
    constant alone predicts each left-out point better than nothing."""
    x = np.linspace(0.5, 2.0, 12)
    lib = np.column_stack([np.ones_like(x), x, x * x, x ** 3])
    xi, loo, loo0 = best_subset_loo(lib, 2.0 + 3.0 * x * x)
    np.testing.assert_allclose(xi, [2.0, 0.0, 3.0, 0.0], atol=1e-9)
    assert loo < 1e-12 < loo0
    w = np.array([0.8, 0.8, 1.2, 1.2])
    X = np.column_stack([np.ones(4), w, w * w, [1.0, 1.2, 1.0, 1.2]])
    xi, loo, loo0 = best_subset_loo(X, 5.0 + np.array([0.1, -0.1, -0.1, 0.1]))
    np.testing.assert_allclose(xi, [5.0, 0.0, 0.0, 0.0], atol=1e-9)
    assert loo < 0.1 * loo0
    # residuals that no support predicts out of sample (a sign flip at every point): no correction
    xi, loo, loo0 = best_subset_loo(X, np.array([1.0, -1.0, -1.0, 1.0]))
    assert not np.any(xi) and loo == loo0


def test_catalogue_ids_and_mapping():
    assert EFFECT_IDS == ("cage_imbalance", "pocket_wear", "thermal_contraction", "gas_drag", "land_damping",
                          "traction_change", "ball_diameter_variation", "raceway_waviness", "misalignment",
                          "race_defect", "gravity")
    base = BearingSpec()
    for e in CATALOGUE:
        s = e.spec_at(base, e.ref)
        assert s != base, e.id
        assert e.bounds[0] <= e.ref <= e.bounds[1]
    assert CATALOGUE[0].spec_at(base, 1e-5).cage.imbalance == 1e-5
    ids = [i for i, _ in screen({("outer_ring_accel_y", "cage", "env:10")})]
    assert "race_defect" in ids and "raceway_waviness" in ids and "gas_drag" not in ids
    ids = [i for i, _ in screen({("cage_speed", "stationary", "DC")})]
    assert "gas_drag" in ids and "traction_change" in ids and "race_defect" not in ids


# ---------------------------------------------------------------- end to end (engine runs)
@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("diag_cache")


OPS4 = ((10000, 1000, 800), (10000, 1200, 800), (15000, 1000, 800), (15000, 1200, 800),
        (20000, 1000, 800))


def test_end_to_end_names_concealed_defect(tmp_path, cache):
    from bearing_model.diagnosis import diagnose
    from bearing_model.diagnosis.benchmark import CaseSpec, generate_case, oracle_heldout

    case = CaseSpec("defect", 4, "race_defect", 3e-6, OPS4)
    runs: list = []
    rec = generate_case(case, tmp_path / "rec", cache_dir=cache, workers=2, truth_runs=runs)
    assert rec["C1"] and rec["C4"]
    # the nominal model predicts the defect's signature (BPFO lines): its matched filter alone
    # detects it, as the truth's does
    assert rec["C4_nominal"] and rec["z_nominal_signature"] > 3.09
    v = diagnose(tmp_path / "rec", tmp_path / "out", progress=False, cache_dir=cache, workers=2)
    assert v["verdict"] == "named" and v["effect"] == "race_defect"
    assert abs(v["parameter"]["value"] - 3e-6) / 3e-6 < 0.5
    # the held-out ceiling: with the truth's own change in place of the fit, the located cells
    # of the accelerometer under the dent (at +y; its BPFO lines and envelope are the change)
    # lose most of their residual; with no change at all nothing moves
    assert len(runs) == len(OPS4)
    o = oracle_heldout(tmp_path / "rec", runs, v, cache)
    assert o["by_channel"]["outer_ring_accel_y"] > 0.5 and o["gain_located"] > 0.0
    same = oracle_heldout(tmp_path / "rec", [(wo, wo) for _, wo in runs], v, cache)
    assert same["gain_located"] == 0.0 and same["worst_channel_change"] == 0.0
    assert v["parameter"]["unit"] == "m"
    assert any(d["channel"].startswith("outer_ring_accel") for d in v["located"])
    saved = json.loads((tmp_path / "out" / "verdict.json").read_text())
    for k in ("verdict", "effect", "candidates", "parameter", "located"):
        assert k in saved
    assert (tmp_path / "out" / "report.md").exists() and (tmp_path / "out" / "located_heatmap.png").exists()
    assert (tmp_path / "out" / "located_cells.png").exists()
    assert saved["explains_check"]["kept"] and saved["explains_check"]["effect"] == "race_defect"
    ck = saved["explains_check"]
    assert (f"with the effect at its fitted value {ck['located_after']} of the {ck['located_before']} located cells "
            "stay located") in (tmp_path / "out" / "report.md").read_text()


def test_the_explanation_check_judges_the_fit_not_the_shrunk_prediction(tmp_path, cache, monkeypatch):
    """check_explains judges the named effect's fit: with the report's 'after' prediction
    forced to predict every cell unchanged (as if the form members disagreed everywhere), it
    locates what the nominal model does, and the race defect stays named, its fit clearing
    the located cells."""
    import bearing_model.diagnosis.formerror as formerror
    from bearing_model.diagnosis import diagnose
    from bearing_model.diagnosis.benchmark import CaseSpec, generate_case

    def unchanged(points, eid, members):
        return ({p.label: np.zeros_like(p.nom) for p in points},
                {"cells": 0, "kept": 0, "zeroed": 0, "median_factor_kept": None})

    monkeypatch.setattr(formerror, "after_change", unchanged)
    generate_case(CaseSpec("defect", 4, "race_defect", 3e-6, OPS4), tmp_path / "rec", cache_dir=cache, workers=2)
    v = diagnose(tmp_path / "rec", tmp_path / "out", progress=False, cache_dir=cache, report=False, workers=2)
    assert v["verdict"] == "named" and v["effect"] == "race_defect"
    ck = v["explains_check"]
    assert ck["kept"] and ck["located_after"] < ck["located_before"]
    # the 'after' prediction, the nominal model's, leaves every located cell located
    assert v["located_after_fit"] == ck["located_before"] > 0


def test_end_to_end_control_is_none(tmp_path, cache):
    from bearing_model.diagnosis import diagnose
    from bearing_model.diagnosis.benchmark import CaseSpec, generate_case

    rec = generate_case(CaseSpec("control", 2, None, 0.0, OPS4), tmp_path / "rec", cache_dir=cache, workers=2)
    assert rec["z_nominal_signature"] is None and rec["C4_nominal"] is None
    v = diagnose(tmp_path / "rec", tmp_path / "out", progress=False, cache_dir=cache, report=False, workers=2)
    assert v["verdict"] == "none" and v["effect"] is None and v["parameter"] is None
    # no cell was significant, so the whole-signature route ran and found nothing either
    sr = v["signature_route"]
    assert sr is not None and sr["replicates"] >= 20
    assert all(p >= sr["threshold_p"] for p in sr["p"].values())


def test_end_to_end_out_of_catalogue_gets_a_shared_correction_labelled_as_fitted(tmp_path, cache):
    """An effect outside the catalogue (outer-raceway waviness of order 2 Z + 3) is answered
    "unexplained" with its located cells; the correction is labelled as not a named effect,
    uses one library term shared by every corrected cell, fits the training points better
    than no correction (its cross-validation error is below the uncorrected one) and lowers
    the training points' located NRMSE."""
    from bearing_model.diagnosis import diagnose
    from bearing_model.diagnosis.benchmark import DEFAULT_OPS, CaseSpec, generate_case

    # 2.5 x the benchmark's amplitude, at the benchmark's six points: located at p < 1e-17 at
    # 20,000 r/min. A correction is trained where the training points show the effect: with
    # OPS4 the one 20,000 r/min point is held out, and this seed's mismatch is then located
    # on one training cell only (the correction's support is empty; until 2026-12-23 the
    # noise-dominated 2-8 kHz bands at 10,000 r/min were located too, compare.band_sigma)
    rec = generate_case(CaseSpec("outside", 15, "out_of_catalogue", 1.5e-6, DEFAULT_OPS), tmp_path / "rec",
                        cache_dir=cache, workers=2)
    assert rec["C4"]
    v = diagnose(tmp_path / "rec", tmp_path / "out", progress=False, cache_dir=cache, report=False, workers=2)
    assert v["verdict"] == "unexplained" and v["effect"] is None and v["located"]
    assert sum(d["role"] == "train" for d in v["located"]) >= 2
    d = v["discrepancy"]
    assert d["label"] == "fitted correction term, not a named physical effect"
    assert len(d["support"]) == 1 and d["loo_weighted_sse"] < d["loo_weighted_sse_uncorrected"]
    for t in d["terms"]:
        used = {k for k, c in t["coefficients"].items() if c != 0.0}
        assert used <= set(d["support"])
    tr = v["nrmse"]["per_role"]["train"]["located"]
    assert tr["after"] < tr["before"]


def test_end_to_end_strong_out_of_catalogue_effect_is_not_named_race_defect(tmp_path, cache):
    """The out-of-catalogue waviness at 3 um, 5 x the benchmark's amplitude: race_defect
    passes the selection rules (it explains part of the 2-8 kHz band and the orders near
    2 Z), and was named until 2026-12-23 (seed 15: 22 cells located, 24 with it fitted).
    A name whose fit leaves as many cells located as the nominal model is not an
    explanation (pipeline.check_explains): the answer is "unexplained"."""
    from bearing_model.diagnosis import diagnose
    from bearing_model.diagnosis.benchmark import DEFAULT_OPS, CaseSpec, generate_case

    rec = generate_case(CaseSpec("outside3", 15, "out_of_catalogue", 3e-6, DEFAULT_OPS), tmp_path / "rec",
                        cache_dir=cache, workers=2)
    assert rec["C4"]
    v = diagnose(tmp_path / "rec", tmp_path / "out", progress=False, cache_dir=cache, report=False, workers=2)
    assert v["verdict"] == "unexplained" and v["effect"] is None and v["parameter"] is None
    chk = v["explains_check"]
    assert chk["effect"] == "race_defect" and not chk["kept"]
    assert chk["located_after"] >= chk["located_before"] > 0
    assert "race_defect" in [c["id"] for c in v["candidates"] if c["passes"]]
    assert "does not explain" in v["reason"]
    assert v["discrepancy"]["label"] == "fitted correction term, not a named physical effect"


def test_truth_is_drawn_again_when_the_effect_closes_the_cage_guide_clearance_cold():
    """thermal_contraction at 8e-5 1/K closes the cage-guide clearance at -175 C for a truth
    drawn near 0.9 x its 0.4 mm: seed 11005's first draw (the case that failed in the study
    runner on 2026-12-20, guide clearance -20 um). The truth is drawn again until it runs; a
    valid first draw is kept as it was; an effect that closes it for every draw is a
    CaseFailed that names the clearance."""
    from bearing_model.diagnosis.benchmark import CaseFailed, runnable_truth, truth_spec
    from bearing_model.thermal import at_operating_temperature

    def contracted(s, th):
        return s.replace(**{"materials.cage.expansion_coefficient": s.materials.cage.expansion_coefficient + th})

    first = truth_spec(np.random.default_rng(11005))
    with pytest.raises(ValueError, match="cage.guide_clearance"):
        at_operating_temperature(contracted(first, 8e-5))
    base, truth, k = runnable_truth(np.random.default_rng(11005), "thermal_contraction", 8e-5)
    assert k >= 1 and base != first
    assert truth == contracted(base, 8e-5)
    assert at_operating_temperature(truth).cage.guide_clearance > 0.0
    # closed form of the cold clearance (thermal.py: every length scales by 1 + alpha dT)
    g, c, m = base.geometry, base.cage, base.materials
    dT = base.environment.temperature - 293.15
    gap = ((g.inner_land_diameter + c.guide_clearance) * (1 + (m.cage.expansion_coefficient + 8e-5) * dT)
           - g.inner_land_diameter * (1 + m.rings.expansion_coefficient * dT))
    assert at_operating_temperature(truth).cage.guide_clearance == pytest.approx(gap, rel=1e-9)
    # seed 1005 (the standard set's case) ran at its first draw: unchanged
    b0, _, k0 = runnable_truth(np.random.default_rng(1005), "thermal_contraction", 8e-5)
    assert k0 == 0 and b0 == truth_spec(np.random.default_rng(1005))
    with pytest.raises(CaseFailed, match="guide_clearance"):
        runnable_truth(np.random.default_rng(1), "thermal_contraction", 1.5e-4, "tc")


def test_benchmark_truth_differs_from_the_nominal_in_contact_law_and_traction_curve_shape():
    """The truth's form differs from the nominal model's in the four ways the issue names: the
    contact law (Hamrock-Brewe constants), the traction curve's shape (stretched along the
    sliding speed, log-uniform in [0.8, 1.25], both sides drawn), the integrator and the
    sensor filter; the nominal model keeps the exact Hertz constants and the fitted curve."""
    from bearing_model.diagnosis.benchmark import SENSOR_CUTOFF_HZ, TRUTH_SETTINGS, truth_spec
    from bearing_model.simulate import SimulationSettings

    nominal = BearingSpec()
    assert nominal.model.hertz_method == "exact" and nominal.traction.slip_scale == 1.0
    draws = [truth_spec(np.random.default_rng(seed)) for seed in range(300)]
    assert {t.model.hertz_method for t in draws} == {"hamrock_brewe"}
    ss = np.array([t.traction.slip_scale for t in draws])
    assert ss.min() >= 0.8 - 1e-12 and ss.max() <= 1.25 + 1e-12
    assert ss.min() < 0.85 and ss.max() > 1.18 and abs(np.median(np.log(ss))) < 0.05
    assert {t.traction.strips for t in draws} == {3} and nominal.traction.strips == 5
    assert TRUTH_SETTINGS.rtol < SimulationSettings().rtol and SENSOR_CUTOFF_HZ > 0


def test_concealment_c3_masks_in_the_strongest_channel_and_c2_main_ratio():
    """C3 (diagnosis.md): a known nuisance larger than the effect in its strongest channel.
    The strongest channel is the largest effect over the base noise (cage probes 0.2 um,
    accelerometers 0.3 m/s^2); the nuisance there sums the probe offset, the y-probe runout
    RMS (amplitude / sqrt 2) and the gain error times the channel's RMS. Hand-computed cases."""
    from bearing_model.diagnosis.benchmark import c2_main_ratio, masked

    eff = {"cage_y": 10e-6, "outer_ring_accel_y": 0.2}  # 50 x vs 0.67 x base noise: cage_y
    rms = {"cage_y": 200e-6, "outer_ring_accel_y": 2.0}
    no_gain = {"cage_y": 1.0, "outer_ring_accel_y": 1.0}
    assert masked(eff, {"cage_y": 15e-6}, 0.0, no_gain, rms)  # a 15 um offset over 10 um
    assert not masked(eff, {"cage_y": 5e-6}, 0.5e-6, no_gain, rms)  # 5 + 0.35 um < 10 um
    assert masked(eff, {"cage_y": 5e-6}, 0.5e-6, {"cage_y": 1.03}, rms)  # + 3 % of 200 um = 6 um
    # the literal RMS of a chaotic whirl (phase drift of a 200 um orbit) is masked by nothing
    assert not masked({"cage_y": 150e-6, "outer_ring_accel_y": 0.2}, {"cage_y": 15e-6}, 0.8e-6, {"cage_y": 1.03}, rms)
    # the runout is on the y probe only
    assert not masked({"cage_z": 1e-6}, {}, 5e-6, {}, {"cage_z": 1e-4})
    # C2 in the strongest channel: RMS over the points of effect / form error
    sync = [{"cage_y": 3e-6, "friction_torque": 1e-3}, {"cage_y": 4e-6, "friction_torque": 1e-3}]
    form = [{"cage_y": 6e-6, "friction_torque": 1e-4}, {"cage_y": 8e-6, "friction_torque": 1e-4}]
    ch, ratio = c2_main_ratio(sync, form)
    assert ch == "cage_y"  # 25 x vs 0.5 x base noise (torque 2e-3 N m)
    assert ratio == pytest.approx(5.0 / 10.0)


def test_benchmark_runs_on_the_study_runner(tmp_path, cache):
    """run_benchmark(workers=1): the cases are the points of a study; the row of a case equals
    the one the serial path gives, and a case that fails (an unknown effect id) is recorded
    as skipped with its error while the other case finishes."""
    from bearing_model.diagnosis.benchmark import CaseSpec, run_benchmark

    cases = [CaseSpec("control", 2, None, 0.0, OPS4), CaseSpec("broken", 3, "no_such_effect", 1.0, OPS4)]
    rows = run_benchmark(cases, tmp_path / "w", cache_dir=cache, progress=None, workers=1)
    assert [r["name"] for r in rows] == ["control", "broken"]
    assert rows[0]["verdict"] == "none" and rows[0]["expected"] == "none" and not rows[0]["false_discovery"]
    assert "skipped" in rows[1] and "no_such_effect" in rows[1]["skipped"]
    assert (tmp_path / "w" / "study" / "manifest.json").exists()
    assert len((tmp_path / "w" / "rows.jsonl").read_text().splitlines()) == 2
    serial = run_benchmark(cases[:1], tmp_path / "s", cache_dir=cache, progress=None)
    assert serial[0]["verdict"] == rows[0]["verdict"] and serial[0]["located"] == rows[0]["located"]
    # a case that failed (a file where its recording folder goes) stays failed on resume and
    # runs again with retry_failed once the cause is gone
    again = [CaseSpec("again", 2, None, 0.0, OPS4)]
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "again").write_text("in the way")
    assert "skipped" in run_benchmark(again, tmp_path / "r", cache_dir=cache, progress=None, workers=1)[0]
    (tmp_path / "r" / "again").unlink()
    assert "skipped" in run_benchmark(again, tmp_path / "r", cache_dir=cache, progress=None, workers=1)[0]
    retried = run_benchmark(again, tmp_path / "r", cache_dir=cache, progress=None, workers=1, retry_failed=True)
    assert retried[0]["verdict"] == rows[0]["verdict"] and retried[0]["located"] == rows[0]["located"]


def test_template_ladder_is_piecewise_linear_in_theta():
    """catalogue.change: 0 at theta = 0, the stored change at each rung, linear between rungs
    and beyond the last one, the first segment through 0 for the other sign."""
    from types import SimpleNamespace

    from bearing_model.diagnosis.catalogue import change

    c1, c2, c3 = np.array([1.0 + 1j, 2.0]), np.array([1.5 + 1j, 3.0]), np.array([1.0 + 0j, 5.0])
    p = SimpleNamespace(nom=np.zeros(2, complex), templates={"e": [(1.0, c1), (2.0, c2), (4.0, c3)]})
    np.testing.assert_allclose(change(p, "e", 0.0), 0.0)
    for th, want in ((1.0, c1), (2.0, c2), (4.0, c3), (0.5, 0.5 * c1), (1.5, 0.5 * (c1 + c2)),
                     (3.0, 0.5 * (c2 + c3)), (6.0, c3 + (c3 - c2)), (-1.0, -c1)):
        np.testing.assert_allclose(change(p, "e", th), want, err_msg=str(th))


def test_profile_interval_is_not_quantised_to_the_grid():
    """catalogue.profile_interval: on a parabolic profile sampled every 0.1 the interval ends
    are the exact level crossings to within the chord error of a parabola (< 0.01 here), not
    the last grid points inside; the hull of a profile that dips below the level twice; and
    the grid end where the profile never rises above the level."""
    from bearing_model.diagnosis.catalogue import profile_interval

    g = np.linspace(-1.0, 1.0, 21)
    lo, hi = profile_interval(g, 100.0 * (g - 0.13) ** 2, 2.71)
    h = np.sqrt(2.71 / 100.0)
    assert abs(lo - (0.13 - h)) < 0.01 and abs(hi - (0.13 + h)) < 0.01
    assert lo < -0.0 and hi > 0.2  # beyond the grid points inside (0.0 and 0.2)
    two = np.minimum((g + 0.5) ** 2, (g - 0.5) ** 2) * 100.0
    lo2, hi2 = profile_interval(g, two, 1.0)
    assert lo2 < -0.5 < 0.5 < hi2 and hi2 - lo2 < 1.3
    assert profile_interval(g, np.zeros_like(g), 1.0) == (-1.0, 1.0)


def test_jackknife_widening_of_an_interval():
    """catalogue.jackknife_widen: theta +/- 1.645 x the jackknife standard error
    sqrt((n - 1) / n x sum (theta_i - mean)^2) of the leave-one-point-out estimates, never
    narrower than the profile interval, clipped to the bounds, unchanged with < 2 estimates."""
    from bearing_model.diagnosis.catalogue import jackknife_widen

    loo = [0.8, 1.0, 1.2, 1.0]
    se = np.sqrt(3 / 4 * 0.08)
    lo, hi = jackknife_widen((0.95, 1.05), 1.0, loo, (0.0, 10.0))
    assert lo == pytest.approx(1.0 - 1.645 * se) and hi == pytest.approx(1.0 + 1.645 * se)
    assert jackknife_widen((0.2, 3.0), 1.0, loo, (0.0, 10.0)) == (0.2, 3.0)
    assert jackknife_widen((0.95, 1.05), 1.0, loo, (0.9, 10.0))[0] == 0.9
    assert jackknife_widen((0.95, 1.05), 1.0, [1.3], (0.0, 10.0)) == (0.95, 1.05)


def test_cache_survives_a_concurrent_writer_of_the_same_run(tmp_path, monkeypatch):
    """Two benchmark workers that compute the same engine run at once: the one that renames
    second must not find its temporary file renamed away by the first (a case failed with
    FileNotFoundError that way). The second writer is simulated deterministically inside the
    first one's save."""
    from types import SimpleNamespace

    from bearing_model.diagnosis import simcache
    from bearing_model.parameters import OperatingPoint

    n = 50
    series = {k: np.linspace(0.0, 1.0, n) for k in ("cage_y", "cage_z", "cage_speed", "shaft_speed",
                                                   "friction_torque", "ring_Fy", "ring_Fz")}
    fake = SimpleNamespace(t=np.linspace(0.0, 0.04, n), series=series, status="ok")
    monkeypatch.setattr(simcache, "simulate", lambda *a, **k: fake)
    real_savez = np.savez
    calls = []

    def savez_then_other_writer(file, **arrays):
        real_savez(file, **arrays)
        if not calls:  # the other writer computes, saves and renames the same key meanwhile
            calls.append(file)
            simcache.simulate_channels(BearingSpec(), op, 0.02, cache_dir=tmp_path)

    monkeypatch.setattr(simcache.np, "savez", savez_then_other_writer)
    op = OperatingPoint.from_rpm(10000, 1000, 800)
    out = simcache.simulate_channels(BearingSpec(), op, 0.02, cache_dir=tmp_path)
    assert calls, "the concurrent writer was not exercised"
    assert out["_status"] == "ok"
    files = sorted(p.name for p in tmp_path.iterdir())
    assert len(files) == 1 and files[0].endswith(".npz") and ".tmp." not in files[0], files


def test_prefetch_computes_the_runs_a_serial_call_then_reads(tmp_path):
    """simcache.prefetch on 2 processes writes the cache entries that simulate_channels then
    reads, with the same channels as a serial computation in another cache."""
    from bearing_model.diagnosis import simcache
    from bearing_model.parameters import OperatingPoint

    op = OperatingPoint.from_rpm(10000, 1000, 800)
    base = BearingSpec()
    from bearing_model.diagnosis.benchmark import TRUTH_SETTINGS

    # the last job at other settings (the benchmark truth's rtol 1e-7): its own cache entry
    jobs = [(base, op, 0.01), (base.replace(**{"cage.pocket_clearance": 0.26e-3}), op, 0.01),
            (base.replace(**{"cage.land_damping": 5.0}), op, 0.01), (base, op, 0.01, TRUTH_SETTINGS)]
    assert simcache.prefetch(jobs, tmp_path / "par", workers=2) == 4
    assert len(list((tmp_path / "par").glob("*.npz"))) == 4
    assert simcache.prefetch(jobs, tmp_path / "par", workers=2) == 0  # all cached now
    assert simcache.prefetch(jobs, tmp_path / "none", workers=1) == 0 and not (tmp_path / "none").exists()
    for spec, o, w, *st in jobs:
        st = st[0] if st else None
        a = simcache.simulate_channels(spec, o, w, settings=st, cache_dir=tmp_path / "par")
        b = simcache.simulate_channels(spec, o, w, settings=st, cache_dir=tmp_path / "serial")
        for ch in ("cage_y", "cage_speed", "outer_ring_accel_y"):
            np.testing.assert_allclose(a[ch], b[ch], rtol=1e-9, atol=1e-12 * float(np.max(np.abs(b[ch]))), err_msg=ch)


def test_score_counts_the_signature_p_values_of_the_controls():
    """The calibration lines of the benchmark table: on controls, every candidate's p-value of
    the whole-signature route is counted against 0.05, 0.01 and the route's threshold (the
    expected count below the threshold is the sum of the thresholds); effect cases and
    controls on which the route did not run are not counted."""
    from bearing_model.diagnosis.benchmark import score_cases

    def ctrl(ps, thr=0.01 / 11):
        r = {"name": "c", "effect": None, "expected": "none", "verdict": "none", "named": None,
             "false_discovery": False, "C1": False, "C2": False, "C3": False, "C4": False}
        if ps is not None:
            r.update(signature_p={f"e{i}": p for i, p in enumerate(ps)}, signature_threshold_p=thr)
        return r

    rows = [ctrl([0.5, 0.04, 0.005, 1e-4]), ctrl([0.2, 0.009, 0.3]), ctrl(None),
            dict(ctrl([1e-9]), effect="gas_drag", expected="gas_drag", top1=True, top3=True, located_right=True)]
    s = score_cases(rows)
    assert s["ctrl_sig_p_below_0.05"][:2] == (4, 7)
    assert s["ctrl_sig_p_below_0.01"][:2] == (3, 7)
    assert s["ctrl_sig_p_below_threshold"][:2] == (1, 7)
    assert s["ctrl_sig_p_expected_below_thr"] == pytest.approx(7 * 0.01 / 11)


def test_score_counts_the_correction_of_out_of_catalogue_cases_answered_unexplained():
    """outside_corr_*: the held-out located gain of the fitted correction, over the
    out-of-catalogue cases answered "unexplained" only; >= 30 % counts only with no held-out
    channel more than 5 % worse."""
    from bearing_model.diagnosis.benchmark import score_cases

    def out(verdict, gain, worst):
        return {"name": "o", "effect": "out_of_catalogue", "expected": "unexplained", "verdict": verdict,
                "named": None, "false_discovery": False, "C1": True, "C2": False, "C3": False, "C4": True,
                "heldout_nrmse": {"gain_located": gain, "worst_channel_change": worst}}

    rows = [out("unexplained", 0.4, 0.0), out("unexplained", 0.35, -0.06), out("unexplained", -0.2, -0.01),
            out("none", 0.9, 0.0)]
    s = score_cases(rows)
    assert s["outside_corr_ge_30pct_ok"][:2] == (1, 3)
    assert s["outside_corr_worse"][:2] == (1, 3)
    assert s["outside_corr_gain_median"] == pytest.approx(0.35)


def test_score_splits_the_parameter_score_by_the_stated_precision():
    """param_20pct_interval_le/gt_20pct: the correctly named cases split by the larger
    half-width of their reported 90 % interval relative to the estimate (at 20 %, the
    boundary included in "le"); the row builder computes it from the verdict's interval."""
    from bearing_model.diagnosis.benchmark import _score, score_cases

    def named(err, halfwidth):
        return {"name": "e", "effect": "gas_drag", "expected": "gas_drag", "verdict": "named", "named": "gas_drag",
                "top1": True, "top3": True, "located_right": True, "false_discovery": False,
                "C1": True, "C2": False, "C3": True, "C4": True,
                "param_rel_err": err, "param_covered": True, "param_interval_rel_halfwidth": halfwidth}

    rows = [named(0.05, 0.1), named(0.25, 0.2), named(0.1, 0.5), named(0.4, 0.9), named(0.3, float("inf"))]
    s = score_cases(rows)
    assert s["param_within_20pct"][:2] == (2, 5)
    assert s["param_20pct_interval_le_20pct"][:2] == (1, 2)
    assert s["param_20pct_interval_gt_20pct"][:2] == (1, 3)
    # a row of an older run without the half-width counts in neither band
    old = named(0.0, 0.0)
    del old["param_interval_rel_halfwidth"]
    s = score_cases(rows + [old])
    assert s["param_within_20pct"][:2] == (3, 6)
    assert s["param_20pct_interval_le_20pct"][:2] == (1, 2)

    rec = {"effect": "gas_drag", "theta": 8.0, "C4": True}
    v = {"verdict": "named", "effect": "gas_drag", "candidates": [{"id": "gas_drag", "passes": True}],
         "located": [], "parameter": {"value": 10.0, "interval": [7.0, 16.0]}}
    row = _score(rec, v)
    assert row["named_route"] is None  # the candidate states no route
    assert not row["named_on_agreed_change"]
    assert row["param_rel_err"] == pytest.approx(0.25)
    assert row["param_interval_rel_halfwidth"] == pytest.approx(0.6)
    assert row["param_covered"]
    # a name validated on the change the form members agree on (signature.form_agreed_retest)
    v["candidates"][0].update(route="signature", validated_on="the change the form members agree on")
    row2 = _score(rec, v)
    assert row2["named_route"] == "signature" and row2["named_on_agreed_change"]
    s = score_cases([dict(rows[0], **{k: row2[k] for k in ("named_route", "named_on_agreed_change")}), rows[1],
                     dict(rows[2], top1=False)])
    assert s["top1_validated_on_agreed_change"][:2] == (1, 2)


def test_score_counts_the_heldout_criterion_against_the_truths_own_change():
    """heldout_criterion: both of the issue's conditions (located gain >= 30 %, no channel more
    than 5 % worse), over the correctly named cases with a located gain;
    heldout_oracle_meets_criterion: of those with the truth's own change scored
    (``heldout_oracle``), how many it brings to the criterion; heldout_criterion_where_oracle_meets:
    how many of those the tool's fit does."""
    from bearing_model.diagnosis.benchmark import heldout_meets, score_cases

    def row(gain, worst, oracle):
        return {"name": "e", "effect": "gas_drag", "expected": "gas_drag", "verdict": "named", "named": "gas_drag",
                "top1": True, "top3": True, "located_right": True, "false_discovery": False,
                "C1": True, "C2": False, "C3": True, "C4": True, "named_route": "cells",
                "heldout_nrmse": {"gain_located": gain, "worst_channel_change": worst},
                "heldout_oracle": None if oracle is None else {"gain_located": oracle[0],
                                                               "worst_channel_change": oracle[1]}}

    rows = [row(0.5, 0.0, (0.8, 0.0)),      # both meet it
            row(0.5, -0.06, (0.8, 0.0)),    # the tool makes a channel 6 % worse
            row(0.1, 0.0, (0.9, -0.01)),    # the tool gains too little where the truth's change would not
            row(0.4, 0.0, (0.2, 0.0)),      # the tool meets it, the truth's own change does not
            row(0.35, 0.0, None),           # no oracle (an older row): in the criterion only
            row(None, None, (0.9, 0.0))]    # no located gain: in neither
    s = score_cases(rows)
    assert s["heldout_criterion"][:2] == (3, 5)
    assert s["heldout_oracle_meets_criterion"][:2] == (3, 4)
    assert s["heldout_criterion_where_oracle_meets"][:2] == (1, 3)
    assert heldout_meets({"gain_located": 0.30, "worst_channel_change": -0.05})
    assert not heldout_meets({"gain_located": 0.2999, "worst_channel_change": None})


def test_score_splits_the_heldout_gain_by_the_route_that_named_the_effect():
    """heldout_gain_ge_30pct_cells_route / _signature_route: the correctly named cases' held-out
    located NRMSE gain counted by the route of the named candidate (the row builder takes it
    from the verdict's candidates); a case named wrongly counts in neither."""
    from bearing_model.diagnosis.benchmark import _score, score_cases

    def row(gain, route, top1=True):
        return {"name": "e", "effect": "gas_drag", "expected": "gas_drag", "verdict": "named", "named": "gas_drag",
                "top1": top1, "top3": top1, "located_right": True, "false_discovery": False,
                "C1": True, "C2": False, "C3": True, "C4": True, "named_route": route,
                "heldout_nrmse": {"gain_located": gain, "worst_channel_change": 0.0}}

    rows = [row(0.8, "cells"), row(0.2, "cells"), row(0.5, "signature"), row(0.01, "signature"),
            row(0.02, "signature"), row(0.9, "signature", top1=False)]
    s = score_cases(rows)
    assert s["heldout_gain_ge_30pct"][:2] == (2, 5)
    assert s["heldout_gain_ge_30pct_cells_route"][:2] == (1, 2)
    assert s["heldout_gain_ge_30pct_signature_route"][:2] == (1, 3)

    rec = {"effect": "gas_drag", "theta": 8.0, "C4": True}
    v = {"verdict": "named", "effect": "gas_drag", "located": [], "parameter": {"value": 8.0, "interval": [7.0, 9.0]},
         "candidates": [{"id": "misalignment", "passes": True, "route": "cells"},
                        {"id": "gas_drag", "passes": True, "route": "signature"}]}
    assert _score(rec, v)["named_route"] == "signature"


def test_matched_filter_z_is_bounded_by_the_oracle_and_reaches_it_along_the_true_signature():
    """matched_filter_z (the nominal-signature oracle): Cauchy-Schwarz bound sqrt(sum s^2/var),
    reached by any positive multiple of s; 0 along an orthogonal template or a zero one; the
    sign of a template pointing the other way."""
    from bearing_model.diagnosis.benchmark import matched_filter_z

    rng = np.random.default_rng(3)
    s = rng.standard_normal(50)
    var = rng.uniform(0.5, 2.0, 50)
    full = math.sqrt(np.sum(s * s / var))
    assert matched_filter_z(s, 7.0 * s, var) == pytest.approx(full)
    assert matched_filter_z(s, -s, var) == pytest.approx(-full)
    for _ in range(20):
        assert abs(matched_filter_z(s, rng.standard_normal(50), var)) <= full * (1 + 1e-12)
    t = rng.standard_normal(50)
    t -= (np.sum(s * t / var) / np.sum(s * s / var)) * s  # orthogonal to s in the 1/var metric
    assert abs(matched_filter_z(s, t, var)) < 1e-12 * full
    assert matched_filter_z(s, np.zeros(50), var) == 0.0


def test_marginal_oracle_reduces_to_the_diagonal_one_and_absorbs_a_signature_along_a_nuisance():
    """_marginal_oracle (C4 with the truth's nuisances marginalised): without nuisances it is
    the diagonal oracle, sqrt(sum (s^2 - s0^2) / var) and its excess over chaos; a signature
    lying along a nuisance of standard deviation u (a column u e) keeps the Mahalanobis norm
    of the closed form |s|^2 / (1 + |u e|^2) (Sherman-Morrison, in the 1/var metric), so it is
    absorbed as u grows; a nuisance on other cells leaves the signature's z unchanged."""
    from bearing_model.diagnosis.benchmark import _marginal_oracle

    rng = np.random.default_rng(5)
    n = 40
    s = rng.standard_normal(n)
    s0 = 0.3 * rng.standard_normal(n)
    var = rng.uniform(0.5, 2.0, n)
    z, ze = _marginal_oracle([(s[i], s0[i], var[i], {}) for i in range(n)])
    diag = np.sum((s * s - s0 * s0) / var)
    assert z == pytest.approx(math.sqrt(diag))
    assert ze == pytest.approx(diag / math.sqrt(2.0 * np.sum((s0 * s0 / var) ** 2)))
    # a nuisance along the signature, on the first half of the cells only
    half = np.where(np.arange(n) < n // 2, 1.0, 0.0)
    sig = s * half
    for u in (0.5, 3.0, 30.0):
        used = [(sig[i], 0.0, var[i], {"k": u * sig[i]} if half[i] else {}) for i in range(n)]
        z, _ = _marginal_oracle(used)
        norm2 = np.sum(sig * sig / var)
        assert z ** 2 == pytest.approx(norm2 / (1.0 + u * u * norm2))
    assert _marginal_oracle(used)[0] < 0.05 * math.sqrt(np.sum(sig * sig / var))
    # the same nuisance with the signature on the other cells: nothing absorbed
    other = s * (1.0 - half)
    used = [(other[i], 0.0, var[i], {"k": 30.0 * sig[i]} if half[i] else {}) for i in range(n)]
    assert _marginal_oracle(used)[0] == pytest.approx(math.sqrt(np.sum(other * other / var)))


def test_score_counts_the_nominal_signature_rows_on_the_c4_cases_only():
    """locate_C4_nominal / top1_C4_nominal: over the C4 cases whose C4_nominal holds; a case
    failing C4 is not counted whatever C4_nominal says, and the C4 rows are unchanged."""
    from bearing_model.diagnosis.benchmark import score_cases

    def case(c4, c4n, hit):
        return {"name": "x", "effect": "gas_drag", "expected": "gas_drag" if c4 else "none", "verdict": "named"
                if hit else "none", "named": "gas_drag" if hit else None, "false_discovery": False, "C1": True,
                "C2": False, "C3": False, "C4": c4, "C4_nominal": c4n, "top1": hit, "top3": hit, "located_right": hit}

    rows = [case(True, True, True), case(True, True, False), case(True, False, False), case(False, True, True)]
    s = score_cases(rows)
    assert s["locate_C4_nominal"][:2] == (1, 2) and s["top1_C4_nominal"][:2] == (1, 2)
    assert s["locate"][:2] == (1, 3) and s["top1"][:2] == (1, 3)
    # the power curve: the C4 cases by z_nominal_signature band, each case in one band
    zs = [20.0, 12.0, 5.0, 1.0, 20.0]  # the last fails C4 and is in no band
    rows = [dict(case(z != 1.0 or i == 3, z > 3.09, i % 2 == 0), z_nominal_signature=z) for i, z in enumerate(zs)]
    rows[-1]["C4"] = False
    s = score_cases(rows)
    assert s["top1_z_nominal_>=12"][:2] == (1, 2)  # 20 (hit) and 12 (miss)
    assert s["top1_z_nominal_3.09-6"][:2] == (1, 1) and s["locate_z_nominal_<3.09"][:2] == (0, 1)
    assert s["top1_z_nominal_6-12"][:2] == (0, 0)
    # the composite-null criterion: over the effect cases whose C4_marginal holds, whatever C4 says
    rows = [dict(case(True, True, True), C4_marginal=True), dict(case(True, True, True), C4_marginal=False),
            dict(case(False, False, False), C4_marginal=True), case(True, True, True)]  # the last: an older row
    s = score_cases(rows)
    assert s["top1_C4_marginal"][:2] == (1, 2) and s["locate_C4_marginal"][:2] == (1, 2)
    assert s["top1"][:2] == (3, 3)


def test_calibration_on_a_bound_is_reported_with_its_value_and_range():
    """Calibration.at_bounds: traction.scale or the radial clearance on a bound of its range
    gives one message naming the parameter, its value and the range; inside the range, or a
    sensor gain on its bound, none."""
    from bearing_model.diagnosis.compare import RADIAL_BOUNDS, TRACTION_BOUNDS, Calibration

    assert Calibration(traction_scale=0.93, radial_change=0.02, gains={"cage_z": 0.95}).at_bounds() == []
    (m,) = Calibration(traction_scale=TRACTION_BOUNDS[0]).at_bounds()
    assert "traction.scale = 0.8 " in m and "[0.8, 1.2]" in m
    (m,) = Calibration(radial_change=RADIAL_BOUNDS[1]).at_bounds()
    assert "radial clearance change = 0.1 " in m and "[-0.1, 0.1]" in m
    assert len(Calibration(traction_scale=TRACTION_BOUNDS[1], radial_change=RADIAL_BOUNDS[0]).at_bounds()) == 2


def test_nrmse_counts_the_dc_cells_the_model_predicts_but_not_the_probes_calibrated_dc():
    """nrmse_table: a gas-drag-like fit that mends the mean friction torque shows in the
    torque's NRMSE; the probes' DC (offset calibrated) is left out, their order cells not."""
    from bearing_model.diagnosis.compare import Calibration, PointData
    from bearing_model.diagnosis.pipeline import nrmse_table
    from bearing_model.parameters import OperatingPoint

    cells = [("friction_torque", "stationary", "DC"), ("friction_torque", "cage", 3),
             ("cage_y", "stationary", "DC"), ("cage_y", "cage", 2)]
    is_order = np.array([False, True, False, True])
    meas = np.array([0.012, 1e-4, 5e-5, 2e-6], complex)
    nom = np.array([0.010, 1e-4, 0.0, 1e-6], complex)
    n = len(cells)
    p = PointData(run=None, spec=BearingSpec(), op=OperatingPoint.from_rpm(10000, 1000, 800), label="pt",
                  window=0.08, cells=cells, is_order=is_order, meas=meas, sig_meas=np.ones(n), nom=nom,
                  J_traction=np.zeros(n, complex), sig_form=np.zeros(n), role="heldout")
    extra = {"pt": np.array([0.002, 0.0, 4e-5, 0.0], complex)}  # mends the torque DC, moves the probe DC
    t = nrmse_table([p], Calibration(), extra, {cells[0]})["heldout"]
    # torque: before ||(0.002, 0)|| / ||(0.012, 1e-4)||, after 0
    assert t["friction_torque"]["before"] == pytest.approx(0.002 / math.hypot(0.012, 1e-4))
    assert t["friction_torque"]["after"] == pytest.approx(0.0, abs=1e-12)
    assert t["located"]["gain"] == pytest.approx(1.0)
    # cage_y: its order cell only (1e-6 off out of 2e-6), the DC change is not seen
    assert t["cage_y"]["before"] == pytest.approx(0.5) and t["cage_y"]["after"] == pytest.approx(0.5)


def test_the_located_cells_figure_shows_each_cells_residual_in_noise_levels(tmp_path):
    """locate.located_residuals: a located DC cell (torque, 2 noise levels off with the nominal
    model) and an order cell; the fitted term mends the DC cell (0 after) and leaves the order
    cell alone; hand-computed from the cells' noise (sigma_meas 1e-3 for the DC value, the
    debiased magnitude for the order cell). A located cell of no point is skipped, one located
    twice is drawn once; the figure is written, and nothing without a located cell in the
    points."""
    from bearing_model.diagnosis.compare import Calibration, PointData
    from bearing_model.diagnosis.locate import located_residuals, plot_located_cells
    from bearing_model.parameters import OperatingPoint

    cells = [("friction_torque", "stationary", "DC"), ("cage_y", "cage", 2)]
    p = PointData(run=None, spec=BearingSpec(), op=OperatingPoint.from_rpm(10000, 1000, 800), label="pt",
                  window=0.08, cells=cells, is_order=np.array([False, True]),
                  meas=np.array([0.012, 5e-6], complex), sig_meas=np.array([1e-3, 1e-6]),
                  nom=np.array([0.010, 3e-6], complex), J_traction=np.zeros(2, complex), sig_form=np.zeros(2),
                  role="train")
    loc = [{"channel": c[0], "frame": c[1], "order": c[2], "operating_point": "pt"} for c in cells]
    loc.append({"channel": "cage_y", "frame": "cage", "order": 2, "operating_point": "elsewhere"})
    rows = located_residuals([p], Calibration(), loc, {"pt": np.array([0.002, 0.0], complex)})
    assert [r[0] for r in rows] == ["friction_torque|stationary|DC @ pt (train)", "cage_y|cage|2x @ pt (train)"]
    assert rows[0][1] == pytest.approx(2.0) and rows[0][2] == pytest.approx(0.0, abs=1e-9)
    z_order = (math.sqrt(25e-12 - 1e-12) - 3e-6) / math.sqrt(0.5e-12)
    assert rows[1][1] == pytest.approx(z_order) and rows[1][2] == pytest.approx(z_order)
    assert located_residuals([p], Calibration(), loc)[0][2] is None
    # the legend says when the fitted term changes none of the drawn cells
    from bearing_model.diagnosis.locate import after_label

    assert after_label(rows) == "fitted (after)"
    assert after_label(located_residuals([p], Calibration(), loc, {"pt": np.zeros(2, complex)})).startswith(
        "after: unchanged")
    # a cell located again, by a second candidate of the whole-signature route: one bar
    again = loc + [dict(loc[0], via="signature of gravity")]
    assert [r[0] for r in located_residuals([p], Calibration(), again)] == [r[0] for r in rows]
    assert plot_located_cells([p], Calibration(), loc, tmp_path / "a.png") and (tmp_path / "a.png").stat().st_size > 0
    assert not plot_located_cells([p], Calibration(), loc[2:], tmp_path / "b.png") and not (tmp_path / "b.png").exists()


def test_nrmse_located_row_is_the_rms_of_the_channels_nrmse_and_independent_of_units():
    """nrmse_table's "located" row over cells of two channels: the RMS of the two channels'
    NRMSE on their located cells (hand-computed), and the same with one channel in other units
    (x 1e6). Pooled, the torque cell (1e-2 N m) would outweigh the probe cell (1e-6 m) and the
    row would show the torque's gain alone."""
    from bearing_model.diagnosis.compare import Calibration, PointData
    from bearing_model.diagnosis.pipeline import nrmse_table
    from bearing_model.parameters import OperatingPoint

    cells = [("friction_torque", "cage", 3), ("cage_y", "cage", 2)]

    def table(scale_y):
        sc = np.array([1.0, scale_y])
        meas = np.array([0.012, 2e-6], complex) * sc
        nom = np.array([0.010, 1e-6], complex) * sc
        p = PointData(run=None, spec=BearingSpec(), op=OperatingPoint.from_rpm(10000, 1000, 800), label="pt",
                      window=0.08, cells=cells, is_order=np.array([True, True]), meas=meas, sig_meas=np.ones(2),
                      nom=nom, J_traction=np.zeros(2, complex), sig_form=np.zeros(2), role="heldout")
        extra = {"pt": np.array([0.0, 1e-6], complex) * sc}  # mends the probe cell, not the torque
        return nrmse_table([p], Calibration(), extra, set(cells))["heldout"]["located"]

    t = table(1.0)
    before = math.sqrt(((0.002 / 0.012) ** 2 + 0.5 ** 2) / 2)
    after = math.sqrt(((0.002 / 0.012) ** 2 + 0.0) / 2)
    assert t["before"] == pytest.approx(before) and t["after"] == pytest.approx(after)
    assert t["gain"] == pytest.approx(1 - after / before) and t["channels"] == 2
    # each channel's own row on its located cells: the probe mended, the torque not
    bc = t["by_channel"]
    assert bc["cage_y"]["before"] == pytest.approx(0.5) and bc["cage_y"]["after"] == pytest.approx(0.0)
    assert bc["friction_torque"]["before"] == pytest.approx(0.002 / 0.012)
    assert bc["friction_torque"]["gain"] == pytest.approx(0.0)
    t6 = table(1e6)
    assert t6["gain"] == pytest.approx(t["gain"]) and t6["before"] == pytest.approx(t["before"])


def test_rician_mean_limits_and_monte_carlo():
    """E|a + n| (n complex Gaussian, per-component sd s): a at s = 0, s sqrt(pi/2) at a = 0,
    a + s^2 / (2 a) for a >> s, and a sampled mean."""
    from bearing_model.diagnosis.features import rician_mean

    a = np.array([0.0, 0.5, 1.0, 2.0, 40.0])
    assert np.allclose(rician_mean(a, 0.0), a)
    assert rician_mean(np.array([0.0]), 2.0)[0] == pytest.approx(2.0 * math.sqrt(math.pi / 2))
    assert rician_mean(np.array([40.0]), 1.0)[0] == pytest.approx(40.0 + 1.0 / 80.0, rel=1e-6)
    rng = np.random.default_rng(0)
    n = rng.standard_normal((200000, 2)) @ np.array([1.0, 1j])
    for ai in a[:4]:
        assert rician_mean(np.array([ai]), 1.0)[0] == pytest.approx(np.mean(np.abs(ai + n)), rel=5e-3)


def test_envelope_cells_of_a_noise_free_run_are_predicted_as_a_noisy_recordings():
    """A 5 kHz carrier amplitude-modulated at 10 x cage (as a race defect's ball passes) with
    white noise comparable to it: the recording's envelope line at 10 x cage is compressed by
    the noise (its expectation, the mean complex line of 48 noise draws, is half the noise-free
    line). The noise-free signal's features with ``env_noise_rms`` predict that expectation;
    without it they are twice it."""
    fs, T, z = 50000.0, 0.08, 10
    t = np.arange(int(fs * T)) / fs
    wc = 2 * math.pi * 120.0
    x = (1.0 + 0.8 * np.cos(z * wc * t)) * 2.0 * np.cos(2 * math.pi * 5000.0 * t)
    cs, ss = np.full(t.size, wc), np.full(t.size, 2.5 * wc)
    cell = ("outer_ring_accel_y", "cage", f"env:{z}")
    sig, n = 4.0, 48
    lines = np.array([extract_features(t, {"outer_ring_accel_y": x + sig * np.random.default_rng(k).standard_normal(t.size)},
                                       cs, ss, z, noise=False).value[cell] for k in range(n)])
    m, se = abs(lines.mean()), float(np.std(np.abs(lines - lines.mean()))) / math.sqrt(n)
    clean = abs(extract_features(t, {"outer_ring_accel_y": x}, cs, ss, z, noise=False).value[cell])
    pred = abs(extract_features(t, {"outer_ring_accel_y": x}, cs, ss, z, noise=False,
                                env_noise_rms={"outer_ring_accel_y": sig}).value[cell])
    assert se < 0.02 * m                       # the expectation is pinned to 2 %
    assert m < 0.6 * clean                     # the noise compresses the line
    assert pred == pytest.approx(m, rel=0.05)  # predicted within 5 %
