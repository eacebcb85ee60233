"""Sensor bandwidth: a first-order roll-off, stated by the recording or profiled with the named effect.

Stated. A recording may give ``bandwidth_Hz`` in a channel's entry (an extension of the
format that this tool reads). Every engine run compared with that channel of that run is seen
through the stated first-order roll-off (:func:`.compare.point_features`, with
:func:`.compare.run_bandwidth`): the nominal model and its form ensemble, the effects'
templates, the chaos re-runs, the null replicates' sensors and the form members, so the
calibration, the located cells and both routes compare like with like, and the
whole-signature route's roll-off allowance is left out on those channels. When every
standard channel of every run states one (:func:`stated_bandwidth`), no cut-off is profiled
and the sections below do not apply; when only some do, the profiled cut-off applies to the
others alone. Measured on the 12 race defects of the blind sets 104000-114000: the profiled
cut-off came out at 5.7-10.9 kHz for the truth's 8 kHz, and the depth error followed it
(Spearman rho -0.91; RMS 8.5 %, 7 of 12 intervals covering). With 8 kHz stated and applied
to the named effect's fit alone (the first version, d0fd504) the RMS was 2.7 % and 11 of 12
intervals covered (benchmarks/DIAGNOSIS_RESULTS.md).

Profiled. The recording format states no sensor bandwidth, and a sensor's low-pass attenuates the
high-frequency cells: the accelerometers' 2-8 kHz band, their envelope of the 2-10 kHz band
(:mod:`.features`), the ball-pass orders at high speed. An effect estimated from those cells
comes out low by the attenuation. On the benchmark (truth sensors: first-order low-pass at
8 kHz) both race defects were estimated 30 % low, with 90 % intervals that excluded the
truth.

The cut-off cannot be calibrated with the other nuisances (:func:`.compare.calibrate`): the
nominal model has too little high-frequency content (control_5000 of the benchmark: 3
accelerometer cells of 72 predicted above 3 noise levels). It is identified only through
the effect's own spectral shape, so it is profiled *with* the named effect's parameter:
for every cut-off fc on a grid, the nominal run and the effect's template runs pass the
same first-order low-pass as a recording (:func:`.simcache.first_order_lowpass`, every
channel), their cells are recomputed (no new engine run), and chi^2(theta, fc) is profiled
over theta as in :func:`.catalogue.fit_candidate`. The estimate is the minimum over both;
its 90 % interval is the hull of the interval at the best fc (jackknife-widened) and the
interval of the profile min_fc chi^2(theta, fc), so the cut-off's uncertainty is carried
into theta's. "No roll-off" (fc = inf) is on the grid, and where no fc fits better the
estimate is the one without this step.

Only the winner is profiled, after the selection (:func:`.catalogue.select`): the candidates
compete on equal terms, without a freedom only some of them could use, and the selection's
scores (Delta BIC, leave-one-point-out and held-out gains) are left as they were.

The cut-off is profiled only when the effect's template can identify it: when the strongest
roll-off searched (``MIN_CUTOFF_HZ``) changes the template's chi^2 over the training points'
scored cells, sum_i (a_i d_i)^2 / (sigma_meas,i^2 + sigma_form,i^2) with a_i = 1 - |H(f_i)|
the first-order attenuation at the cell's frequency and d_i the template's change of the cell,
by at least ``MIN_ATTENUABLE_CHI2`` (2.71, the level of a 90 % profile interval)
(:func:`attenuable_chi2`). Below that the cut-off is not identified through the effect, and
profiling it would calibrate the sensor bandwidth on the nominal's own high-frequency
content, the global calibration left out above. Measured on the full benchmark's named
cases on the cell route (2026-12-17): race_defect_1018 / _1019 635 / 1273 and
misalignment_1017 9.9, profiled; raceway_waviness 0.9-1.1 (its Z+1 orders lie at 0.7-1.7
kHz), land_damping 0.9-1.7, thermal_contraction_1004 0.7, gas_drag 0.2-0.3, not profiled.
Before this rule the last four were profiled too and were fitted cut-offs of 5.0-10.8 kHz
(truth 8 kHz) from cells their templates barely touch; gas_drag_1006's estimate moved
from +20 % to +45 % with it, and its held-out accelerometers came out 35 % worse. With the
rule (same benchmark, same day): gas_drag_1006 9.6 against 8.0 (+20.0 %, inside 20 % only
just), its worst held-out channel -0.2 %; land_damping_1009 +8 % (was 0 %); the other
estimates and all verdicts unchanged; parameter within 20 % 13/15 (12/15), no held-out
channel worse by > 5 % 14/15 (13/15).

The noise in the envelope (measured 2026-12-20, the standard and the fifth seed set). With
the cut-off profiled the four race defects were still estimated 9-22 % low (1018 -11 %, 1019
-10 %, 11018 -9 %, 11019 -22 %), with 90 % intervals of about +/- 5 % that missed the truth,
because the profile picked 9.2-10.3 kHz (20 kHz, the grid's end, for 11019) against the
truth's 8 kHz; at 8 kHz the same fit gave -4 %, +0.5 %, -2.5 % and +0.5 %. Neither the
integrator (every run at the truth's rtol 1e-7: 1019 picked 10.6 kHz again), nor the gain
calibration (the truth's gains: the same), nor the truth's clearances and traction (as the
nominal through ``bearing.overrides``: about 10 kHz again) moved it. The cells that carried
the preference for less roll-off were the accelerometers' envelope lines at 10,000 r/min,
where the benchmark raised outer_ring_accel_y's noise to 4 m/s^2 against a defect signal of
3.2 m/s^2 RMS: the envelope of signal plus noise has its ball-pass lines compressed (3.38 to
2.55 m/s^2 for the 5 um defect), which the noise-free engine run did not reproduce, so the
fit took less attenuation and a smaller defect. Since the envelope of an engine run is
predicted as a recording's with the stated noise (:func:`.features.rician_mean`), 1019 picks
8.4 kHz (chi^2 207 at 8 kHz instead of 359). Over the two sets rerun with it (138 cases,
the engine runs cached): the four defects -1.3 %, -0.5 %, -3.8 % and -10 %, three inside
their intervals; every verdict of the standard set the same, and of the fifth set all but
gravity_11020, now named correctly (+31 %); false discoveries 0 of 90; parameter within
20 % 12/14 and 14/17, intervals covering the truth 13/14 and 14/17 (11/14 and 12/16 before).

The jackknife of the whole estimator (since 2026-12-25). The interval above is the profile's
given the model's form; the cut-off it picks is not. Over the 14 profiled race defects of the
blind sets 104000-116000 the fitted cut-off ranged 5.7-10.9 kHz for the truth's 8 kHz, the
depth error followed it, and 7 of 14 intervals covered the truth. So theta and the cut-off are
profiled again without each training point in turn (the same grid, the rungs already run, no
engine run), and the interval is widened to theta +/- 1.645 x the jackknife standard error of
those estimates (Efron & Stein 1981; :func:`.catalogue.jackknife_widen`, which the cell route
applies at a fixed cut-off). Where one point carries the preference for a low cut-off, its
leave-out moves the estimate, and the interval with it: race_defect_108018 (+21.3 %, cut-off
5.7 kHz; the four leave-outs at +32.5, +32.5, +18.8 and +5.0 %) had [+9.1, +34.8] % and has
[-11.5, +54.3] %. Where every point agrees on a wrong cut-off (race_defect_116018, 6.8-7.5 kHz
in every leave-out) it does not help. The estimate itself is unchanged. Its leave-out
estimates are in ``verdict.json`` (``sensor_roll_off.theta_reprofiled_without_each_training_point``).

The grid is uniform in 1/fc from 0 (no roll-off) to 1/``MIN_CUTOFF_HZ``, refined between the
neighbours of its minimum, then at the vertex of the parabola through the best three.
``MIN_CUTOFF_HZ`` is the lower end of the cut-offs the whole-signature null draws
(:data:`.signature.NULL_ROLL_OFF_HZ`): the tool's stated tolerance on sensor bandwidth.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .catalogue import (Fit, _profile, compute_templates, change, effect, extra_for, fit_candidate, jackknife_widen,
                        profile_interval, value_change)
from .compare import Calibration, PointData, _vector, point_features, run_bandwidth, scored_mask

__all__ = ["MIN_CUTOFF_HZ", "MIN_ATTENUABLE_CHI2", "attenuable_chi2", "profile_cutoff", "filtered_points",
           "stated_bandwidth", "stated_range"]

MIN_CUTOFF_HZ = 5000.0  #: lowest sensor cut-off profiled [Hz] (= the signature null's lowest)
N_GRID = 9              #: coarse grid points in 1/fc, from 0 to 1/MIN_CUTOFF_HZ
MIN_ATTENUABLE_CHI2 = 2.71  #: the template chi^2 the strongest roll-off must change to be profiled


def attenuable_chi2(points: list[PointData], eid: str, theta: float) -> float:
    """sum over the training points' scored cells of (a_i d_i)^2 / (sigma_meas^2 + sigma_form^2),
    d_i the change of the cell by ``eid`` at ``theta`` (magnitude of an order cell, value of a
    real cell) and a_i = 1 - 1 / sqrt(1 + (f_i / MIN_CUTOFF_HZ)^2) the attenuation of a
    first-order roll-off at ``MIN_CUTOFF_HZ`` at the cell's frequency f_i [Hz] (module doc)."""
    from .signature import _cell_freq

    s = 0.0
    for p in points:
        if p.role != "train":
            continue
        d = value_change(p, eid, theta)
        var = p.sig_meas ** 2 + p.sig_form ** 2
        a = 1.0 - 1.0 / np.sqrt(1.0 + (_cell_freq(p) / MIN_CUTOFF_HZ) ** 2)
        stated = run_bandwidth(p)
        a[np.array([c[0] in stated for c in p.cells], bool)] = 0.0  # a stated cut-off is not profiled
        ok = scored_mask(p) & (var > 0)
        s += float(np.sum((a[ok] * d[ok]) ** 2 / var[ok]))
    return s


def filtered_points(points: list[PointData], eid: str, cutoff_hz: float | None, cache_dir=None) -> list:
    """Copies of ``points`` whose nominal cells and template rungs of ``eid`` are those of the
    runs seen through a first-order low-pass at ``cutoff_hz`` [Hz] (None: the points as they
    are). The rungs' engine runs are read from the cache (they were computed for the fit)."""
    from .catalogue import _template_run

    if cutoff_hz is None:
        return points
    out = []
    for p in points:
        nom = _vector(point_features(p, p.sim_channels, cutoff_hz), p.cells)
        q = dataclasses.replace(p, nom=nom, templates={}, template_ref={})
        rungs = []
        for th, _ in p.templates[eid]:
            t = _template_run(q, eid, th, cache_dir, cutoff_hz)
            if t is not None:
                rungs.append((th, t))
        if not rungs:  # as compute_templates: a candidate without runs has a zero template
            rungs = [(float(effect(eid).ref), np.zeros_like(nom))]
        q.templates[eid] = rungs
        q.template_ref[eid] = p.template_ref.get(eid, rungs[-1][0])
        out.append(q)
    return out


def _cutoff(u: float) -> float | None:
    return None if u == 0.0 else 1.0 / u


def stated_bandwidth(runs) -> tuple[bool, str | None]:
    """Whether every standard channel of every run states its sensor cut-off
    (``channels.<name>.bandwidth_Hz``), and a note when only some do.

    A stated cut-off is applied to every engine run compared with that channel of that run
    (:func:`.compare.point_features`, :func:`.compare.run_bandwidth`): the nominal model, its
    form ensemble, the templates, the chaos re-runs and the null replicates. When every channel
    states one, no cut-off is profiled (:func:`profile_cutoff` with ``stated``); when only some
    do, the cut-off of the others is profiled with the named effect, and the note says so.
    ``Run.channels`` holds the standard channels only (the others are ``unknown``)."""
    stated, missing = 0, []
    for r in runs:
        for ch in r.channels:
            if ch in r.bandwidth_hz:
                stated += 1
            else:
                missing.append(f"{r.name}:{ch}")
    if not stated:
        return False, None
    if missing:
        return False, (f"bandwidth_Hz stated for {stated} of {stated + len(missing)} channels (not for {missing[0]}"
                       f"{f' and {len(missing) - 1} more' if len(missing) > 1 else ''}): the stated ones are modelled "
                       "through their cut-off, the others' cut-off is profiled with the named effect")
    return True, None


def stated_range(points: list[PointData]) -> tuple[float, float] | None:
    """The lowest and highest cut-off [Hz] the points' recordings state (None: none stated)."""
    vals = [v for p in points for v in run_bandwidth(p).values()]
    return (min(vals), max(vals)) if vals else None


def _fit_at_cutoff(points, cal, fit: Fit, fc: float, located, cells, cache_dir):
    """``fit``'s candidate refitted through a first-order roll-off at ``fc`` [Hz], with one
    secant step at the new theta (as refine_candidate: a template rung there, if none is near).
    Returns the fit, the filtered points it was made on, whether the step added a rung (the
    profiles on the old rungs are then stale) and ``extra`` (label -> complex cell change of
    the fitted model, effect and roll-off, against the nominal cells ``p.nom``)."""
    fp = filtered_points(points, fit.id, fc, cache_dir)
    g = fit_candidate(fp, cal, fit.id, fit.signature_hits, located, cells=cells)
    stepped = compute_templates(points, fit.id, cache_dir=cache_dir, theta_ref=g.theta)
    if stepped:
        fp = filtered_points(points, fit.id, fc, cache_dir)
        g = fit_candidate(fp, cal, fit.id, fit.signature_hits, located, cells=cells)
    extra = {q.label: q.nom + change(q, fit.id, g.theta) - p.nom for p, q in zip(points, fp)}
    return g, fp, stepped, extra


def profile_cutoff(points: list[PointData], cal: Calibration, fit: Fit, located: set | None = None,
                   cache_dir=None, progress=None, cells: set | None = None,
                   stated: bool = False) -> tuple[Fit, dict]:
    """The named candidate ``fit`` (cell route) refitted with the sensor cut-off profiled
    (module doc). Returns the fit with ``theta``, ``interval`` and ``sensor_cutoff_hz`` set
    (the selection's scores kept) and ``extra``: label -> complex cell change of the fitted
    model (effect and roll-off) against the nominal cells ``p.nom``. When the effect's
    template cannot identify the cut-off (:func:`attenuable_chi2` below
    ``MIN_ATTENUABLE_CHI2``) ``fit`` is returned as it is (``sensor_cutoff_hz`` None).
    ``cells``: the profiles' chi^2 over those (point label, cell) only (the named effect's
    signature cells, :func:`.catalogue.refit_on_signature`). ``stated``: every channel states
    its bandwidth (:func:`stated_bandwidth`); ``fit`` was then made through those roll-offs
    already and is returned with ``sensor_cutoff_stated`` and the stated range set (the
    common cut-off as ``sensor_cutoff_hz``, NaN when the channels state different ones).
    When only some channels state one, the profiled cut-off applies to the others."""
    eid = fit.id
    if stated:
        lo, hi = stated_range(points)
        if progress:
            progress(f"  sensor roll-off: the recordings' stated bandwidth ({lo:.0f}" + (f"-{hi:.0f}" if hi > lo else "")
                     + f" Hz) is in the model, not profiled with {eid}")
        return dataclasses.replace(fit, sensor_cutoff_hz=hi if hi == lo else math.nan, sensor_cutoff_stated=True,
                                   sensor_cutoff_stated_range=(lo, hi)), extra_for(points, eid, fit.theta)
    s = attenuable_chi2(points, eid, fit.theta)
    if s < MIN_ATTENUABLE_CHI2:
        if progress:
            progress(f"  sensor roll-off not profiled with {eid}: a {MIN_CUTOFF_HZ:.0f} Hz roll-off changes its "
                     f"template by chi^2 {s:.2f} < {MIN_ATTENUABLE_CHI2} (not identified through the effect)")
        return fit, extra_for(points, eid, fit.theta)
    memo: dict = {}  # u -> the points seen through that roll-off (shared with the jackknife below)
    profiles = _cutoff_profiles(points, cal, eid, cells, cache_dir, memo)
    u_best = _best_u(profiles)
    fc = _cutoff(u_best)
    if progress:
        progress(f"  sensor roll-off profiled with {eid}: "
                 + ("no roll-off fits best" if fc is None else f"cut-off {fc:.0f} Hz fits best")
                 + f" (chi^2 {float(np.min(profiles[u_best][1])):.1f} against {float(np.min(profiles[0.0][1])):.1f} without)")
    if fc is None:
        return dataclasses.replace(fit, sensor_cutoff_hz=math.inf), extra_for(points, eid, fit.theta)
    g, fp, stepped, extra = _fit_at_cutoff(points, cal, fit, fc, located, cells, cache_dir)
    if stepped:
        profiles[u_best] = _profile(fp, cal, eid, cells=cells)
        memo.clear()  # filtered on the old rungs
    # theta's interval carries the cut-off's uncertainty: the profile of min over fc
    grid = np.unique(np.concatenate([pr[0] for pr in profiles.values()]))
    env = np.min([np.interp(grid, *pr) for pr in profiles.values()], axis=0)
    lo, hi = profile_interval(grid, env, float(env.min()) + 2.71 * g.overdispersion)
    interval = (min(lo, g.interval[0]), max(hi, g.interval[1]))
    # and the jackknife of the whole estimator: theta and the cut-off profiled again without
    # each training point (module doc, "The jackknife")
    train = [p for p in points if p.role == "train"]
    th_loo = []
    if len(train) >= 2:
        for p_out in train:
            pr = _cutoff_profiles(points, cal, eid, cells, cache_dir, memo, leave_out=p_out)
            gq, cq = pr[_best_u(pr)]
            th_loo.append(float(gq[int(np.argmin(cq))]))
        interval = jackknife_widen(interval, g.theta, th_loo, effect(eid).bounds)
        if progress:
            progress(f"  {eid} with the cut-off re-profiled without each training point: theta "
                     + ", ".join(f"{t:.3g}" for t in th_loo))
    return (dataclasses.replace(fit, theta=g.theta, interval=interval, sensor_cutoff_hz=fc,
                                sensor_cutoff_loo_theta=tuple(th_loo) or None), extra)


def _best_u(profiles: dict) -> float:
    """The u = 1 / fc whose profile (:func:`_cutoff_profiles`) reaches the lowest chi^2."""
    return min(profiles, key=lambda u: float(np.min(profiles[u][1])))


def _cutoff_profiles(points: list[PointData], cal: Calibration, eid: str, cells, cache_dir, memo: dict,
                     leave_out: PointData | None = None) -> dict:
    """u = 1 / fc -> the chi^2 profile over theta (grid, chi^2) of ``eid`` on ``points``' training
    points (without ``leave_out``) seen through a first-order roll-off at fc (u = 0: none), on
    the grid of the module doc: uniform in u to 1 / ``MIN_CUTOFF_HZ``, refined about its
    minimum, then the parabola's vertex. ``memo``: u -> :func:`filtered_points` of all of
    ``points``, filled as needed (the leave-outs share it)."""
    profiles: dict = {}

    def evaluate(u):
        if u not in profiles:
            if u not in memo:
                memo[u] = filtered_points(points, eid, _cutoff(u), cache_dir)
            fp = [q for q, p in zip(memo[u], points) if p is not leave_out]
            profiles[u] = _profile(fp, cal, eid, cells=cells)
        return float(np.min(profiles[u][1]))

    us = list(np.linspace(0.0, 1.0 / MIN_CUTOFF_HZ, N_GRID))
    best = [evaluate(u) for u in us]
    k = int(np.argmin(best))
    for u in np.linspace(us[max(k - 1, 0)], us[min(k + 1, len(us) - 1)], 7):
        evaluate(float(u))
    # the vertex of the parabola through the best point and its neighbours (fc is continuous)
    uu = np.array(sorted(profiles))
    cc = np.array([float(np.min(profiles[u][1])) for u in uu])
    j = int(np.argmin(cc))
    if 0 < j < uu.size - 1:
        # fitted in u centred on the best point and scaled by the span: in u itself (~1e-4 s)
        # the three-point Vandermonde matrix is ill-conditioned (numpy's RankWarning)
        span = uu[j + 1] - uu[j - 1]
        a, b, _ = np.polyfit((uu[j - 1:j + 2] - uu[j]) / span, cc[j - 1:j + 2], 2)
        if a > 0:
            evaluate(float(min(max(uu[j] - b / (2 * a) * span, uu[j - 1]), uu[j + 1])))
    return profiles
