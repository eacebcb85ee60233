"""Model-form allowance of the named effect: its parameter's interval widened by the spread of
the estimate over the form-ensemble members, and the 'after' prediction kept to the cell
changes those members agree on and the training points do not contradict.

The profile interval of theta (:func:`.catalogue.fit_candidate`, :mod:`.signature`) is a
statistical interval *given* the nominal model's form: the template T(theta) is computed
with the nominal clearances and traction integration. The truth's form differs (the same
tolerances the per-cell allowance sigma_form stands for, :mod:`.compare`), and an effect's
template changes with it: a race defect's little, a waviness's, a misalignment's or a
ball-diameter variation's by 7-60 % (measured below), through the clearances and the
traction integration. So the interval is widened by that dependence, propagated as in
Kennedy & O'Hagan (2001): for every non-traction member m of the form ensemble
(``compare.ENSEMBLE``: traction integration, pocket, guide and radial clearance, inner and
outer race contact stiffness, each one standard deviation of the form tolerance), the engine
is run at the fitted theta with the member's change (one run per point; the member's nominal
run is already cached), and theta is refitted on the member's own template and nominal (a
one-rung template through 0 and the same chi^2 profile as the cell route). With theta_0 the
same refit for the nominal form, a member's ratio r_m = theta_m / theta_0 is a scale error
of the template, so the allowance is multiplicative: L = sqrt(sum_m ln(r_m)^2)
(root-sum-square: the truth departs in all members at once, as for sigma_form of a cell; a
ratio <= 0, a member that flips the sign, counts as a decade, ``MAX_LOG_SHIFT``), and each
end of the interval moves out in ln|theta| to sqrt(l^2 + (1.645 L)^2), l its own distance
from ln|theta| (an end already across 0 stays; inside the effect's bounds). Ratios carry the
allowance over to the whole-signature route's estimate, whose own estimator is the GLS fit;
a multiplicative allowance never puts a named effect's interval across 0. Last, each end is
moved in to the last value at which the bearing of some member (the nominal form or one
tolerance) still passes the engine's parameter check at every point's operating temperature
(:func:`clip_to_admissible`): a recording of a running bearing excludes the values at which
none of them could run. Of the catalogue this binds thermal_contraction alone: the cage's
contraction closes the 0.4 mm cage-guide clearance at -175 C at 8.11e-5 1/K (8.81e-5 with
the guide +10 % member), inside its bounds (0, 1.5e-4). On the benchmark's four
thermal_contraction cases of the standard and fifth seed sets (2026-12-20) the two at 8e-5
end at 8.81e-5 instead of 1.01e-4 and 1.5e-4 and still cover the truth; the two at 4e-5, and
the four verdicts and estimates, are unchanged.

Measured on the benchmark's named cases (2026-12-17, RSS of the relative shifts): race_defect
2-3 %, raceway_waviness 7-9 %, ball_diameter_variation 21-60 %, misalignment 16-32 %,
gravity 9 %, traction_change 64 %.

The 'after' prediction (:func:`after_change`). The same member runs give the template at the
fitted theta on each member's form. A cell's predicted change on the nominal form, d_0 (the
change of its magnitude, or of its value for a real cell), is then an estimate of the truth's
change whose error has the variance U = sum_m (d_m - d_0)^2 over the members (root-sum-square
as above; each member run is also another chaotic realisation, so the whirl's decorrelation is
in U too). The change used for the 'after' columns, the held-out NRMSE, the heat map after
the fit and the spectra is the empirical-Bayes (positive-part James-Stein) estimate
d_0 max(0, 1 - U / d_0^2) (Efron & Morris 1973, J. Am. Stat. Assoc. 68, 117; the orbit and
time-series overlays are the engine run at theta): with the prior variance of the true change
estimated as max(d_0^2 - U, 0), a cell whose change the form tolerances cannot pin down is
predicted unchanged rather than changed by one realisation's amount. The fit itself (theta,
the selection, the interval) does not use it. Measured on the full benchmark (2026-12-17,
84 cases, the same verdicts and estimates with and without it), over the 15 correctly named
cases' held-out points: no held-out channel worse by more than 5 % in 13/15 instead of 7/15
(the two left: gas_drag_1006, whose accelerometers carry the fitted 6.5 kHz roll-off, -35 %,
and ball_diameter_variation_1012's torque, -6.4 %). The located cells' held-out gain, median
0.70 instead of 0.75, >= 30 % in 8/11 instead of 9/11: it fell where the members disagree
on the located cells themselves (land_damping_1008 0.71 -> 0.46, ball_diameter_variation_1013
0.42 -> 0.23, misalignment_1017 0.26 -> 0.12). Both parts of the target at once (gain >= 30 %
and no channel worse by > 5 %): 8/11 instead of 5/11. These figures are of the NRMSE of that
day, which left out every DC cell; with the DC cells the model predicts counted
(:func:`.pipeline.nrmse_table`, the same day) they are 13/15, a median of 0.72, 10/12 and
9/12 (the gas-drag cases' located cells are DC cells), and ball_diameter_variation_1012's
torque is 10.8 % worse. gas_drag_1006's accelerometers are no longer worse once its cut-off
is not profiled (:mod:`.bandwidth`, the same day): 14/15, and both at once 10/12. (The
located cells' figures here are of the NRMSE pooled over the located cells, which the
accelerometer cells dominated; since 2026-12-19 that row is the RMS of the channels' NRMSE.)

Groups the training points contradict (:func:`drop_contradicted`, ``DROP_CONTRADICTED``, since
2026-12-25). The members agree on a cell's change when the nominal model's response to the
effect is the same within the form tolerances; the bearing's response can still be another
one, through a form difference outside them. On the blind benchmark sets a named race defect
made the held-out friction torque 5.8-8.7 % worse in 10 of 42 correctly named cases, with the
depth within 9 % of the truth: the nominal model moves the torque's DC up (+2 % at 20000
r/min) and its 2-8 kHz band down (-18 %) where the recordings show neither
(race_defect_96018: held-out friction_torque NRMSE 0.180 -> 0.194, the located cells' gain
0.99). So the 'after' prediction is checked group by group, (channel, frame), on the training
points: a group whose summed squared error there is larger with the change than without gets
no change at any point, and the report lists it with both errors. The held-out points do not
take part, so their NRMSE stays an out-of-sample figure; on the training points the 'after'
error of a dropped group is the nominal's by construction. The fit, the verdict, the
parameter and its interval do not use it. Measured by re-diagnosing 116 named recordings of
the 21 blind sets (every named one of the four sets 92000-98000, every race defect, every one
with a held-out channel more than 5 % worse): every verdict and estimate is the same; of the
114 correctly named C4 cases with located cells, 10 newly meet the issue's held-out criterion
(race defect 9, ball_diameter_variation_74013), none stops meeting it, and the located cells'
held-out gain falls in 2 (race_defect_74019 0.70 -> 0.56, ball_diameter_variation_72012 0.05
-> 0.01, where a dropped group held located cells). A median of 3 groups is dropped per named
verdict (0 in 9 of 116); the most frequent are cage_speed|stationary (43), outer_ring_accel_z|shaft
(43) and friction_torque|stationary (42).

Measured and not adopted (the same day): the 'after' prediction without the shrinkage (factor 1
wherever the nominal form changes a cell, the contradicted groups still dropped). On the 65
correctly named C4 cases of the blind sets 92000-98000 it meets the held-out criterion in 38
against 45. The cell route's names fall from 36 of 38 to 25, with some held-out channel 5-118 %
worse. The whole-signature route's names rise from 9 of 27 to 13, but that route validates its
name with the unshrunk change on the held-out points, so there the figure would not be out of
sample (benchmarks/DIAGNOSIS_RESULTS.md).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .catalogue import Fit, _profile, effect, run_change, value_change
from .compare import ENSEMBLE, Calibration, PointData, _vector, point_features, resolve
from ..thermal import refusal_when_cold
from .simcache import STARTUP, simulate_channels

__all__ = ["FORM_MEMBERS", "MAX_LOG_SHIFT", "form_member_points", "member_shifts", "widen_for_form", "after_change",
           "agreement_factors", "DROP_CONTRADICTED", "drop_contradicted", "admissible_edge", "clip_to_admissible"]

MAX_LOG_SHIFT = math.log(10.0)  #: |ln r_m| of a member that flips the estimate's sign (and the cap)

#: the 'after' prediction leaves out the change of each (channel, frame) group the training
#: points contradict (:func:`drop_contradicted`, module doc)
DROP_CONTRADICTED = True
#: the members whose tolerance the allowance propagates (traction.scale is calibrated and
#: re-profiled with every candidate, so it is not an allowance)
FORM_MEMBERS = tuple((n, c) for n, c in ENSEMBLE if not n.startswith("traction"))


def _member_specs(p: PointData, eid: str, theta: float, changes: dict):
    """``(base, with the effect)``: one form member's bearings at point ``p``, or None when the
    engine would refuse either at its operating temperature (a cage-guide clearance that a
    large ``thermal_contraction`` closes, thermal_contraction_62005 of the benchmark).

    The effect acts on the member's bearing (the member first, then the effect, as
    :func:`_refusal` checks it): a worn pocket of the pocket +10 % member is its as-made gap
    plus theta, 1.1 c + theta. Until 2026-12-24 the member's change was applied after the
    effect, (c + theta) x 1.1, so that member's run carried 1.1 theta of wear and its refit
    came out about 10 % lower for that reason alone (pocket_wear is the one catalogue effect
    that moves a parameter a member scales)."""
    try:
        base = resolve(p.spec, changes) if changes else p.spec
        spec1 = effect(eid).spec_at(base, theta)
    except ValueError:  # refused at assembly temperature
        return None
    if refusal_when_cold(base) is not None or refusal_when_cold(spec1) is not None:
        return None
    return base, spec1


def _member_points(points, eid, theta, changes, cutoff_hz, cache_dir):
    out = []
    for p in points:
        specs = _member_specs(p, eid, theta, changes)
        if specs is None:
            return None
        base, spec1 = specs
        ch0 = simulate_channels(base, p.op, p.window, STARTUP, cache_dir=cache_dir)
        ch1 = simulate_channels(spec1, p.op, p.window, STARTUP, cache_dir=cache_dir)
        if ch0["_status"] != "ok" or ch1["_status"] != "ok":
            return None
        nom = _vector(point_features(p, ch0, cutoff_hz), p.cells)
        t = run_change(p, nom, float(np.mean(ch0["cage_speed"])), ch1, cutoff_hz)
        out.append(dataclasses.replace(p, nom=nom, templates={eid: [(theta, t)]}, template_ref={eid: theta}))
    return out


def form_member_points(points: list[PointData], eid: str, theta: float, cutoff_hz: float | None = None,
                       cache_dir=None, workers: int | None = None) -> dict:
    """Member name ("nominal" and every ``FORM_MEMBERS`` name) -> the points rebuilt on that
    member's form: its nominal cells and a one-rung template of ``eid`` at ``theta`` (one
    engine run per point at theta; the member's own nominal run is already cached). A member
    whose runs stop, or whose bearing the engine refuses at the operating temperature with
    the effect at theta, is left out."""
    if workers and workers > 1:
        from .simcache import prefetch

        jobs = []
        for p in points:
            for _, c in (("nominal", {}),) + FORM_MEMBERS:
                specs = _member_specs(p, eid, theta, c)
                if specs is not None:
                    jobs.append((specs[1], p.op, p.window))
        prefetch(jobs, cache_dir, workers)
    out = {}
    for name, changes in (("nominal", {}),) + FORM_MEMBERS:
        mp = _member_points(points, eid, theta, changes, cutoff_hz, cache_dir)
        if mp is not None:
            out[name] = mp
    return out


def member_shifts(points: list[PointData], cal: Calibration, eid: str, theta: float,
                  cutoff_hz: float | None = None, cache_dir=None, workers: int | None = None,
                  members: dict | None = None, cells: set | None = None) -> dict:
    """Relative shift theta_m / theta_0 - 1 of the refitted estimate for every member of
    ``FORM_MEMBERS`` (module doc); a member whose runs stop, or a theta_0 of 0, gives none.
    ``members``: :func:`form_member_points` at ``theta``, when already computed; ``cells``:
    the refits' chi^2 over those (point label, cell) only, as the estimate's own."""
    if theta == 0.0:
        return {}
    if members is None:
        members = form_member_points(points, eid, theta, cutoff_hz, cache_dir, workers)
    est = {}
    for name, mp in members.items():
        g, q = _profile(mp, cal, eid, cells=cells)
        est[name] = float(g[int(np.argmin(q))])
    t0 = est.pop("nominal", 0.0)
    if t0 == 0.0:
        return {}
    return {n: v / t0 - 1.0 for n, v in est.items()}


def agreement_factors(points: list[PointData], eid: str, members: dict) -> dict | None:
    """label -> (factor, changed): per cell of each point, the positive-part James-Stein factor
    max(0, 1 - U / d_0^2) of the effect's change at the members' theta (module doc, the
    'after' prediction), and where the nominal form changes the cell at all (d_0 != 0; the
    factor is 0 elsewhere). ``members``: :func:`form_member_points`. None without the nominal
    member. The 'after' prediction (:func:`after_change`) and the signature route's test of a
    fit on the change the members agree on (:func:`.signature.signature_route`) use it."""
    nom = members.get("nominal")
    if nom is None:
        return None
    others = [mp for n, mp in members.items() if n != "nominal"]
    out = {}
    for k, p in enumerate(points):
        q0 = nom[k]
        theta, _ = q0.templates[eid][0]
        d0 = value_change(q0, eid, theta)
        u = np.zeros(len(p.cells))
        for mp in others:
            u += (value_change(mp[k], eid, theta) - d0) ** 2
        d2 = d0 * d0
        out[p.label] = (np.where(d2 > 0, np.clip(1.0 - u / np.where(d2 > 0, d2, 1.0), 0.0, 1.0), 0.0), d2 > 0)
    return out


def after_change(points: list[PointData], eid: str, members: dict) -> tuple[dict, dict] | None:
    """The fitted effect's cell changes for the 'after' prediction (module doc): label ->
    complex change to add to the nominal prediction (the sensor roll-off the members were
    built with included), and a summary: ``cells`` (cells with a non-zero change), ``kept``
    (factor > 0), ``zeroed`` (factor 0) and ``median_factor_kept``. None without the nominal
    member."""
    fac = agreement_factors(points, eid, members)
    if fac is None:
        return None
    out, factors = {}, []
    for q0, p in zip(members["nominal"], points):
        factor, changed = fac[p.label]
        factors.append(factor[changed])
        out[p.label] = q0.nom - p.nom + factor * q0.templates[eid][0][1]
    f = np.concatenate(factors) if factors else np.zeros(0)
    kept = f[f > 0]
    return out, {"cells": int(f.size), "kept": int(kept.size), "zeroed": int(f.size - kept.size),
                 "median_factor_kept": float(np.median(kept)) if kept.size else None}


def drop_contradicted(points: list[PointData], cal: Calibration, extra: dict) -> tuple[dict, list]:
    """The 'after' prediction ``extra`` (label -> complex cell change) without the change of every
    (channel, frame) group that the training points contradict (module doc, "Groups the
    training points contradict"): a group whose squared error summed over its scored cells of
    all training points is larger with the change than without it gets no change at any point.
    The probes' DC cells (``OFFSET_CHANNELS``: their offsets are calibrated) are neither judged
    nor changed here. Returns the new ``extra`` and the dropped groups, each a dict of
    ``channel``, ``frame``, ``train_sse_nominal`` and ``train_sse_with_change`` (in the
    channel's unit squared), largest increase first."""
    from .compare import is_offset_dc, measured, predict, scored_mask

    sse: dict = {}  # (channel, frame) -> [without, with]
    for p in points:
        if p.role != "train" or p.label not in extra:
            continue
        m, b, a, sm = measured(p), predict(p, cal), predict(p, cal, extra[p.label]), scored_mask(p)
        for i, c in enumerate(p.cells):
            if sm[i] and not is_offset_dc(c) and a[i] != b[i]:
                e = sse.setdefault((c[0], c[1]), [0.0, 0.0])
                e[0] += (m[i] - b[i]) ** 2
                e[1] += (m[i] - a[i]) ** 2
    bad = {g for g, (e0, e1) in sse.items() if e1 > e0}
    out = {}
    for p in points:
        if p.label not in extra:
            continue
        keep = np.array([(c[0], c[1]) not in bad or is_offset_dc(c) for c in p.cells])
        out[p.label] = np.where(keep, extra[p.label], 0.0)
    dropped = [{"channel": g[0], "frame": g[1], "train_sse_nominal": sse[g][0], "train_sse_with_change": sse[g][1]}
               for g in sorted(bad, key=lambda g: sse[g][0] - sse[g][1])]
    return out, dropped


def widen_for_form(fit: Fit, shifts: dict) -> Fit:
    """``fit`` with its interval widened by the multiplicative form allowance of ``shifts``
    (relative shifts r_m - 1, module doc)."""
    if not shifts or fit.theta == 0.0:
        return fit
    logs = [min(abs(math.log(1.0 + s)), MAX_LOG_SHIFT) if s > -1.0 else MAX_LOG_SHIFT for s in shifts.values()]
    L = math.sqrt(sum(x * x for x in logs))
    w = 1.645 * L
    a = abs(fit.theta)
    sign = 1.0 if fit.theta > 0 else -1.0
    near, far = sorted((sign * fit.interval[0], sign * fit.interval[1]))  # |theta| side: near <= a <= far
    near = a * math.exp(-math.hypot(math.log(a / near), w)) if near > 0 else near
    far = a * math.exp(math.hypot(math.log(far / a), w)) if far > 0 else far
    lo, hi = sorted((sign * near, sign * far))
    lo_b, hi_b = effect(fit.id).bounds
    return dataclasses.replace(fit, interval=(max(lo_b, lo), min(hi_b, hi)), form_log_sd=L, form_shifts=dict(shifts))


def _refusal(eid: str, specs: list, theta: float) -> str | None:
    """The engine's parameter-validation message for the first spec of ``specs`` with ``eid``
    at ``theta`` that fails it, at assembly or at its operating temperature; None if all pass."""
    for sp in specs:
        try:
            err = refusal_when_cold(effect(eid).spec_at(sp, theta))
        except ValueError as e:  # refused already at assembly temperature
            err = str(e)
        if err is not None:
            return err
    return None


def _runs(eid: str, specs: list, theta: float) -> bool:
    return _refusal(eid, specs, theta) is None


def admissible_edge(eid: str, specs: list, theta: float, end: float, halvings: int = 48) -> float:
    """The value between ``theta`` and ``end`` at which the bearing stops being valid, or
    ``end`` when it is valid there.

    ``specs`` are one form's bearings at every operating point (their temperatures); the
    edge is bisected between ``theta`` (valid) and ``end``, assuming one crossing (a
    clearance that an effect closes, e.g. the cage-guide clearance under the cage's
    contraction, ``thermal_contraction``). ``halvings`` sets the resolution
    (|end - theta| / 2^halvings)."""
    if _runs(eid, specs, end) or not _runs(eid, specs, theta):
        return end
    ok, bad = theta, end
    for _ in range(halvings):
        mid = 0.5 * (ok + bad)
        ok, bad = (mid, bad) if _runs(eid, specs, mid) else (ok, mid)
    return ok


def clip_to_admissible(fit: Fit, points: list[PointData]) -> tuple[Fit, list]:
    """``fit`` with each end of its interval moved in to the last value at which the bearing
    of some form member (the nominal or a ``FORM_MEMBERS`` tolerance) is still valid at
    every point's operating temperature. A recording of a running bearing excludes values
    at which none of them could run: a cage-guide clearance closed at -175 C would be a
    seized cage. Returns the fit and the messages for the ends it moved, and one when the
    estimate itself lies where no form's bearing is valid (its ends are then left as they are)."""
    forms = (("nominal", {}),) + FORM_MEMBERS
    specs = [[resolve(p.spec, c) if c else p.spec for p in points] for _, c in forms]
    msgs = []
    if all(not _runs(fit.id, sp, fit.theta) for sp in specs):
        # the ladder's rungs beyond this value were skipped, so the estimate is extrapolated,
        # and the intervals cannot be clipped from a valid value (thermal_contraction_62005)
        msgs.append(f"the estimate {fit.theta:.4g} {effect(fit.id).unit} of {fit.id} lies where no form "
                    f"member's bearing is valid at the operating temperature (the nominal's: "
                    f"{_refusal(fit.id, specs[0], fit.theta)}): it is extrapolated beyond the template "
                    "ladder's last valid rung, and the recorded bearing's tolerances must differ from the "
                    "nominal ones there")
    new = []
    for end in fit.interval:
        edges = [admissible_edge(fit.id, sp, fit.theta, end) for sp in specs]
        k = max(range(len(edges)), key=lambda j: abs(edges[j] - fit.theta))  # the most permissive form
        e = edges[k]
        if e != end:
            msgs.append(f"the 90 % interval of {fit.id} ends at {e:.4g} instead of {end:.4g} "
                        f"{effect(fit.id).unit}: beyond it no form member's bearing is valid at the "
                        f"operating temperature (the widest, {forms[k][0]}, at {end:.4g}: "
                        f"{_refusal(fit.id, specs[k], end)})")
        new.append(e)
    return dataclasses.replace(fit, interval=(new[0], new[1])), msgs
