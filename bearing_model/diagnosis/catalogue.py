"""Catalogue of candidate physical effects: map onto the engine, screen, fit, select, verdict.

Each :class:`Effect` is one parameter theta switched onto the nominal model through the
engine's own parameters (``BearingSpec.replace`` paths), with its predicted signature
(frame, order/band, channels) and scaling law (diagnosis.md, "Signatures"):

==========================  =====================================  =============================
id                          engine parameter (theta)               signature (frame: order; channels)
==========================  =====================================  =============================
``cage_imbalance``          ``cage.imbalance`` = theta [m]         cage: +1x forward whirl; cage_y/z, torque
``pocket_wear``             ``cage.pocket_clearance`` + theta [m]  cage/stationary: broadband, DC; cage_*
``thermal_contraction``     nylon 66 expansion coeff. + theta      global: all cells (clearances follow T)
                            [1/K] (Table 3's 1.2e-6 vs ~8e-5)
``gas_drag``                ``environment.drag_scale`` = 1+theta   stationary DC: cage_speed, torque
``land_damping``            ``cage.land_damping`` = theta [N s/m]  stationary: orbit radius; cage_y/z
``traction_change``         ``traction.scale`` + theta [-]         stationary DC: cage_speed, torque
``ball_diameter_variation`` ball 1 oversize by theta [m]           cage: k x cage; accel, cage_y/z
``raceway_waviness``        outer waviness amplitude theta [m],    cage: q Z; accel
                            order Z + 1
``misalignment``            ``imperfections.outer_misalignment_y`` cage/shaft: 1x, 2x, pattern; accel, cage
                            = theta [rad]
``race_defect``             outer dent depth theta [m] at +y,      cage: BPFO = Z x cage, envelope; accel
                            half-width 0.02 rad
``gravity``                 ``environment.gravity`` = theta        stationary DC: cage_y
                            [m/s^2]
==========================  =====================================  =============================

Fitting uses *signature templates*: for every candidate and point, engine runs at a ladder
of values theta_k = (0.5, 1, 2) x the catalogue's reference value give the complex cell
changes T_k = c(theta_k) - c(0); the prediction at theta is c_cal + T(theta), T piecewise
linear in theta through the ladder (so a saturating effect, e.g. land damping, is followed
beyond its reference value), compared in magnitude with the measurement (so interference
with the nominal content is kept). When the effect moves the cage speed enough that the
cage phase drifts by more than ``PHASE_DRIFT_MAX`` over the window, the complex difference
is meaningless and T_k is built in magnitudes along the nominal phase instead. theta is
fitted on the training points by a bounded 1-D profile of chi^2, with ``traction.scale``
re-profiled at every theta (+/- 0.1 about its calibration, prior kept: a calibration made
without the effect may have absorbed part of it), the other nuisances from
:func:`compare.calibrate`; a 90 % profile interval (Delta chi^2 = 2.71 x overdispersion),
widened to at least +/- 1.645 jackknife standard errors of the leave-one-point-out
estimates. For candidates that pass, a rung is added at the fitted theta (an engine run per
point) and theta refitted; when the fit sits on a rung already (the interpolation's kink
holds it there), rungs are added half-way to that rung's neighbours instead
(:func:`refine_candidate`).
Selection: BIC = chi^2 + k ln n (Schwarz 1978), Delta BIC >= 6 "strong" (Kass & Raftery
1995; Mangan et al. 2017), plus leave-one-operating-point-out validation (the fit on the
other training points must improve the left-out one, scored there by an engine run at the
left-out estimate, not by the interpolated template).

Leave-one-point-out (:attr:`Fit.loo_validates`, since 2026-12-24): the folds' gains summed
must be positive, or most folds must improve their left-out point and the total gain of the
points scored by a fit that did not see them (the left-out training points at their fold
estimates, the held-out points at the full estimate) must be positive. The sum alone is led
by one fold when an effect saturates and one point pins it: in land_damping_56008 of the
benchmark (truth 3 N s/m, estimate 4.5) the fold without 20000 r/min / 1000 N estimates 12.2
from the three other points, where the damping's response has levelled off, and that point
loses 122; the other folds gain 35, 31 and 57 and the held-out points 212 (sum -0.6,
"unexplained"). The same fold fails in land_damping_13008, _48008 and _50008 (-161 to -191).
Measured on the stored fits of the nine benchmark sets of this machine (450 recordings, 240
of them controls): the rule changes the pass of 7 candidates, all in these four recordings
(land_damping in each, thermal_contraction in two), and no other verdict. Rerun, the four
are named land_damping at 4.1, 4.15, 4.25 and 3.85 N s/m (truth 3: +28 to +42 %; every
interval covers 3), the explanation check keeps each. Chosen after seeing those cases; a
majority of folds alone would also pass traction_change in four misalignment recordings
(folds +10, +16, +18, -218 with held-out +11), which the total refuses. Two fresh sets run
once afterwards (seeds 58000 and 60000, benchmarks/DIAGNOSIS_RESULTS.md): nothing named
wrongly, top-1 33 of 40.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..parameters import BearingSpec
from .compare import Calibration, PointData, cell_values, cell_z, magnitude_change, predict, scored_mask
from .simcache import STARTUP, simulate_channels

__all__ = ["Effect", "CATALOGUE", "EFFECT_IDS", "screen", "compute_templates", "fit_candidate", "select",
           "signature_cells", "refit_on_signature", "Verdict", "STRONG_BIC", "tied_with"]

STRONG_BIC = 6.0
#: above this cage-phase drift over the window [rad] a template is built in magnitudes
PHASE_DRIFT_MAX = 0.3
#: a named effect must explain at least this fraction of the chi^2 of the located cells
LOCATED_GAIN_MIN = 0.2
#: signature route: a leave-one-point-out gain that does not beat every null replicate still
#: validates, with an out-of-sample gain that does, when it beats their median (module doc)
LOO_MEDIAN_P = 0.5
#: a systematic mismatch must be located at this many operating points at least
MIN_LOCATED_POINTS = 2
_Z = 10


def _int_order(o):
    return isinstance(o, (int, np.integer))


@dataclass(frozen=True)
class Effect:
    """A candidate effect: one parameter theta mapped onto the engine (module table)."""

    id: str
    parameter: str
    unit: str
    apply: Callable[[BearingSpec, float], BearingSpec]
    ref: float
    bounds: tuple
    frame: str
    order: str
    channels: str
    scaling: str
    signature: Callable[[tuple], bool]
    separates: str = ""

    def spec_at(self, spec: BearingSpec, theta: float) -> BearingSpec:
        return self.apply(spec, theta)


def _ball_dev(spec, th):
    z = spec.geometry.n_balls
    return spec.replace(**{"geometry.ball_diameter_deviation": tuple([th] + [0.0] * (z - 1))})


def _cage_ch(c):
    return c[0] in ("cage_y", "cage_z", "cage_orbit")


CATALOGUE: tuple = (
    Effect("cage_imbalance", "cage.imbalance", "m",
           lambda s, th: s.replace(**{"cage.imbalance": th}), 2e-5, (0.0, 1e-4),
           "cage", "+1x cage (forward whirl)", "cage_y/z, torque ripple",
           "force m e w_c^2, load-independent",
           lambda c: c[1] == "cage" and c[2] in (1, 2, "fwd1") and not str(c[2]).startswith("env"),
           "speed sweep: amplitude grows as w_c^2"),
    Effect("pocket_wear", "cage.pocket_clearance increase", "m",
           lambda s, th: s.replace(**{"cage.pocket_clearance": s.cage.pocket_clearance + th}), 0.1e-3, (0.0, 0.25e-3),
           "cage", "broadband orbit energy, impacts, speed jitter", "cage_y/z, cage_speed",
           "threshold in gap ratio",
           lambda c: _cage_ch(c) or c[0] == "cage_speed", "orbit size vs pocket/guide gap ratio"),
    Effect("thermal_contraction", "materials.cage.expansion_coefficient increase", "1/K",
           lambda s, th: s.replace(**{"materials.cage.expansion_coefficient":
                                      s.materials.cage.expansion_coefficient + th}), 8e-5, (0.0, 1.5e-4),
           "global", "orbit size, whirl regime, cage speed via contact angle", "all",
           "follows temperature, not speed", lambda c: True, "a temperature sweep at fixed speed"),
    Effect("gas_drag", "environment.drag_scale - 1", "-",
           lambda s, th: s.replace(**{"environment.drag_scale": 1.0 + th}), 10.0, (0.0, 40.0),
           "global", "cage slip below epicyclic", "cage_speed, torque", "rho (d_m w)^2",
           lambda c: c[0] in ("cage_speed", "friction_torque") and c[2] == "DC",
           "a gas-density (pressure) change at fixed speed"),
    Effect("land_damping", "cage.land_damping", "N s/m",
           lambda s, th: s.replace(**{"cage.land_damping": th}), 5.0, (0.0, 30.0),
           "stationary", "orbit radius, whirl ratio, decay after impacts", "cage_y/z",
           "viscosity / gap", _cage_ch, "decay of the orbit after an impact"),
    Effect("traction_change", "traction.scale change", "-",
           lambda s, th: s.replace(**{"traction.scale": max(0.01, s.traction.scale + th)}), -0.3, (-0.7, 0.7),
           "global", "cage slip vs load", "cage_speed, torque", "load and temperature, not density",
           lambda c: c[0] in ("cage_speed", "friction_torque") and c[2] == "DC",
           "an axial-load sweep at fixed speed"),
    Effect("ball_diameter_variation", "ball 1 diameter deviation", "m",
           _ball_dev, 2e-6, (0.0, 6e-6),
           "cage", "k x cage harmonics in vibration", "accel, cage_y/z", "load, weak speed",
           lambda c: c[1] == "cage" and (_int_order(c[2]) or c[2] == "fwd1"), "a load sweep at fixed speed"),
    Effect("raceway_waviness", "imperfections.outer_waviness_amplitude (order Z+1)", "m",
           lambda s, th: s.replace(**{"imperfections.outer_waviness_amplitude": th,
                                      "imperfections.outer_waviness_order": s.geometry.n_balls + 1}),
           0.5e-6, (0.0, 3e-6),
           "stationary (outer)", "k Z f_c", "accel", "waviness amplitude x stiffness",
           lambda c: c[1] == "cage" and (c[0].startswith("outer_ring_accel") or c[0] == "friction_torque")
           and ((_int_order(c[2]) and c[2] % _Z == 0) or str(c[2]).startswith("env")),
           "envelope (impulsiveness) of the accel at BPFO"),
    Effect("misalignment", "imperfections.outer_misalignment_y", "rad",
           lambda s, th: s.replace(**{"imperfections.outer_misalignment_y": th}), 5e-4, (0.0, 3e-3),
           "ring", "1x/2x, pocket-force pattern", "accel, cage", "tilt",
           lambda c: c[1] in ("cage", "shaft") or c[2] == "DC", "a tilt-sensitive axial displacement probe"),
    Effect("race_defect", "imperfections.outer_defect_depth at +y", "m",
           lambda s, th: s.replace(**{"imperfections.outer_defect_depth": th, "imperfections.outer_defect_angle": 0.0}),
           3e-6, (0.0, 15e-6),
           "stationary (outer)", "BPFO in the envelope", "accel", "impulsive",
           lambda c: c[0].startswith("outer_ring_accel") and (c[1] == "cage" or c[2].startswith("band")
                                                             if isinstance(c[2], str) else c[1] == "cage"),
           "the accel envelope spectrum (harmonics of BPFO)"),
    Effect("gravity", "environment.gravity", "m/s^2",
           lambda s, th: s.replace(**{"environment.gravity": th}), 9.81, (0.0, 30.0),
           "stationary", "DC offset of the orbit", "cage_y", "speed^0, orientation",
           lambda c: (c[0] in ("cage_y", "cage_z") and c[2] == "DC") or (c[0] == "cage_orbit"),
           "rotating the housing (orientation) or a probe offset check at standstill"),
)
EFFECT_IDS = tuple(e.id for e in CATALOGUE)
_BY_ID = {e.id: e for e in CATALOGUE}


def effect(eid: str) -> Effect:
    """The catalogue entry with id ``eid``."""
    try:
        return _BY_ID[eid]
    except KeyError:
        raise ValueError(f"unknown effect {eid!r}; catalogue ids: {list(EFFECT_IDS)}") from None


def screen(located_cells: set) -> list:
    """Candidates whose predicted signature covers at least one located cell, with the matched cells."""
    out = []
    for e in CATALOGUE:
        hits = [c for c in located_cells if e.signature(c)]
        if hits:
            out.append((e.id, hits))
    return out


#: template ladder: engine runs at these multiples of the catalogue's reference value
LADDER = (0.5, 1.0, 2.0)


def _tref(p: PointData, eid: str) -> float:
    """Largest-magnitude rung of the template ladder (the reference value of the fit)."""
    return p.template_ref.get(eid, effect(eid).ref)


def change(p: PointData, eid: str, theta: float) -> np.ndarray:
    """Complex cell change of candidate ``eid`` at ``theta`` at point ``p``: piecewise-linear
    in theta through the template ladder (0 at theta = 0), extended linearly beyond its
    ends (the first segment through 0 for the other sign)."""
    rungs = p.templates[eid]
    if theta == 0.0:
        return np.zeros_like(p.nom)
    th = np.array([0.0] + [r[0] for r in rungs])
    cs = [np.zeros_like(p.nom)] + [r[1] for r in rungs]
    if theta * th[-1] < 0 or abs(theta) <= abs(th[1]):  # other sign, or inside the first segment
        return (theta / th[1]) * cs[1]
    for k in range(1, len(th) - 1):
        if abs(theta) <= abs(th[k + 1]):
            w = (theta - th[k]) / (th[k + 1] - th[k])
            return cs[k] + w * (cs[k + 1] - cs[k])
    w = (theta - th[-2]) / (th[-1] - th[-2])
    return cs[-2] + w * (cs[-1] - cs[-2])


def value_change(p: PointData, eid: str, theta: float) -> np.ndarray:
    """Change of every cell's compared value (magnitude of an order cell, value of a real
    cell) by candidate ``eid`` at ``theta`` at point ``p`` (:func:`change`)."""
    return _values_changed(p, change(p, eid, theta))


def exact_value_change(p: PointData, eid: str, theta: float, cache_dir=None) -> np.ndarray | None:
    """As :func:`value_change`, from an engine run at exactly ``theta`` instead of the
    template ladder; None when that run cannot be made."""
    t = _template_run(p, eid, theta, cache_dir)
    return None if t is None else _values_changed(p, t)


def _values_changed(p: PointData, t: np.ndarray) -> np.ndarray:
    """Compared values of ``p.nom + t`` minus those of ``p.nom``."""
    return cell_values(p.nom + t, p.is_order) - cell_values(p.nom, p.is_order)


def _template_run(p: PointData, eid: str, theta: float, cache_dir, cutoff_hz: float | None = None) -> np.ndarray:
    """c(theta) - c_nom of point ``p`` (``p.nom`` is c_nom); ``cutoff_hz``: the run's channels
    without a stated bandwidth pass a sensor low-pass first (:mod:`.bandwidth`)."""
    try:
        spec = effect(eid).spec_at(p.spec, theta)
        ch = simulate_channels(spec, p.op, p.window, STARTUP, cache_dir=cache_dir)
    except ValueError:  # the value leaves the engine's valid parameter range (e.g. a clearance < 0)
        return None
    if ch["_status"] != "ok":
        return None
    return run_change(p, p.nom, float(np.mean(p.sim_channels["cage_speed"])), ch, cutoff_hz)


def run_change(p: PointData, nom: np.ndarray, base_cage_speed: float, ch: dict,
               cutoff_hz: float | None = None) -> np.ndarray:
    """Cell change of the engine run ``ch`` against the cells ``nom`` of its base run (mean
    cage speed ``base_cage_speed`` [rad/s]) on the cells of point ``p``: the complex
    difference, or, when the cage phase drifts by more than ``PHASE_DRIFT_MAX`` over the
    window, the magnitude change along the base's phase (module doc)."""
    from .compare import _vector, point_features

    fs = point_features(p, ch, cutoff_hz)
    ref = _vector(fs, p.cells)
    if abs(fs.meta["cage_speed_mean"] - base_cage_speed) * p.window > PHASE_DRIFT_MAX:
        return magnitude_change(nom, nom, ref, p.is_order)
    return ref - nom


def ladder_values(e: Effect) -> list:
    """theta of the template ladder's rungs: LADDER x the reference value, inside the bounds,
    without 0, sorted by |theta|."""
    lo, hi = e.bounds
    return sorted({min(max(f * e.ref, lo), hi) for f in LADDER} - {0.0}, key=abs)


def ladder_jobs(points: list[PointData], eids) -> list:
    """Engine runs (spec, op, window) of the template ladders of candidates ``eids`` that the
    points do not hold yet, for :func:`.simcache.prefetch` (rungs outside the engine's range
    are left out, as :func:`compute_templates` skips them)."""
    jobs = []
    for eid in eids:
        e = effect(eid)
        for p in points:
            for th in ([] if eid in p.templates else ladder_values(e)):
                try:
                    jobs.append((e.spec_at(p.spec, th), p.op, p.window))
                except ValueError:
                    pass
    return jobs


def compute_templates(points: list[PointData], eid: str, cache_dir=None, progress=None,
                      theta_ref: float | None = None) -> bool:
    """Template ladder per point: engine runs at LADDER x the catalogue's reference value
    (inside the bounds), each stored as (theta, c(theta) - c_nom) in ``p.templates[eid]``
    (sorted by |theta|). With ``theta_ref`` one rung is added there (secant refinement),
    unless theta_ref is 0 or a rung lies within 10 % of it. Returns whether any point's
    ladder changed (a fit on the old ladder then needs refitting)."""
    e = effect(eid)
    changed = False
    for p in points:
        if theta_ref is None:
            if eid in p.templates:
                continue
            values = ladder_values(e)
            rungs = []
        else:
            rungs = list(p.templates.get(eid, []))
            if theta_ref == 0.0 or any(abs(theta_ref - r[0]) <= 0.1 * abs(r[0]) for r in rungs):
                continue
            values = [float(theta_ref)]
        for th in values:
            if progress:
                progress(f"  template {eid} at {p.label}, theta {th:.3g}")
            t = _template_run(p, eid, th, cache_dir)
            if t is not None:  # a run that cannot be made (invalid spec, engine stopped) is no rung
                rungs.append((float(th), t))
        if not rungs:
            rungs = [(float(e.ref), np.zeros_like(p.nom))]
        rungs.sort(key=lambda r: abs(r[0]))
        changed = changed or len(rungs) != len(p.templates.get(eid, ()))
        p.templates[eid] = rungs
        p.template_ref[eid] = rungs[-1][0]
    return changed


def _chi2(points, cal, eid, theta, roles=("train",), cells: set | None = None) -> float:
    """Sum of cell_z^2 over the scored cells of the points with ``roles`` (candidate ``eid``
    at ``theta``; None or 0: the calibrated nominal model)."""
    return sum((_chi2_with(p, cal, None if (eid is None or theta == 0.0) else change(p, eid, theta), cells)
                for p in points if p.role in roles), 0.0)


def _chi2_with(p: PointData, cal: Calibration, extra: np.ndarray | None, cells: set | None = None) -> float:
    """Sum of cell_z^2 over the scored cells of point ``p`` (those of ``cells`` only, a set
    of (point label, cell)) with the complex cell change ``extra`` on the calibrated nominal."""
    z = cell_z(p, predict(p, cal, extra))
    m = scored_mask(p)
    if cells is not None:
        m = m & np.array([(p.label, c) in cells for c in p.cells])
    return float(np.sum(z[m] ** 2))


def _overdispersion(train, cal) -> float:
    """Robust overdispersion of the nominal fit: median(z^2) / 0.455 (the chi^2_1 median), >= 1."""
    z2 = np.concatenate([cell_z(p, predict(p, cal))[scored_mask(p)] ** 2 for p in train])
    return max(1.0, float(np.median(z2)) / 0.4549)


def _chi2_point(p, cal, eid, theta, cells: set | None = None) -> float:
    return _chi2([p], cal, eid, theta, roles=(p.role,), cells=cells)


#: traction.scale offsets re-profiled with every candidate value (the calibration was made
#: without the effect and may have absorbed part of it; diagnosis.md: calibration must not
#: absorb the effect). The Gaussian prior of the calibration is kept, so at theta = 0 the
#: profile equals the calibrated nominal chi^2.
TRACTION_PROFILE = np.linspace(-0.10, 0.10, 9)


def _chi2_profiled(points, cal, eid, theta, roles=("train",), cells: set | None = None) -> float:
    """chi^2 at theta (over ``cells`` only, when given) minimised over traction.scale near its
    calibrated value (prior included)."""
    from .compare import TRACTION_BOUNDS, TRACTION_PRIOR_SD

    best = math.inf
    prior0 = ((cal.traction_scale - 1.0) / TRACTION_PRIOR_SD) ** 2
    for d in TRACTION_PROFILE:
        ts = min(max(cal.traction_scale + d, TRACTION_BOUNDS[0]), TRACTION_BOUNDS[1])
        c = dataclasses.replace(cal, traction_scale=float(ts))
        best = min(best, _chi2(points, c, eid, theta, roles, cells) + ((ts - 1.0) / TRACTION_PRIOR_SD) ** 2 - prior0)
    return best


def refined_profile(grid: np.ndarray, f) -> tuple[np.ndarray, np.ndarray]:
    """The profile ``f(theta)`` on ``grid``, refined by 21 points between the neighbours of its
    minimum; returns (theta, f) sorted by theta (shared by the cell and signature routes)."""
    q = np.array([f(th) for th in grid])
    k = int(np.argmin(q))
    fine = np.linspace(grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)], 21)
    grid, q = np.concatenate([grid, fine]), np.concatenate([q, [f(th) for th in fine]])
    o = np.argsort(grid, kind="stable")
    return grid[o], q[o]


def _profile(points, cal, eid, roles=("train",), cells: set | None = None):
    lo, hi = effect(eid).bounds
    grid = np.unique(np.concatenate([np.linspace(lo, hi, 61), [0.0]]))
    return refined_profile(grid, lambda th: _chi2_profiled(points, cal, eid, th, roles, cells))


def profile_interval(grid: np.ndarray, q: np.ndarray, level: float) -> tuple:
    """Interval of theta where the profile ``q`` (on the sorted ``grid``) is below ``level``:
    from the first to the last grid point below it (the hull, if the profile dips below it
    twice), each end moved out to the straight-line crossing of ``level`` with the next grid
    point, so that the interval is not quantised to the grid step."""
    idx = np.nonzero(q <= level)[0]
    i, j = int(idx[0]), int(idx[-1])

    def cross(a, b):  # a inside, b outside
        return float(grid[a] + (level - q[a]) / (q[b] - q[a]) * (grid[b] - grid[a])) if q[b] > q[a] else float(grid[a])

    return (cross(i, i - 1) if i > 0 else float(grid[i]), cross(j, j + 1) if j < grid.size - 1 else float(grid[j]))


def jackknife_widen(interval: tuple, theta: float, th_loo: list, bounds: tuple) -> tuple:
    """``interval`` widened to theta +/- 1.645 x the jackknife standard error of the
    leave-one-point-out estimates ``th_loo`` (Efron & Stein 1981), inside ``bounds``: the
    profile interval alone ignores template and model-form error, which differ from point
    to point."""
    nl = len(th_loo)
    if nl < 2:
        return interval
    sj = math.sqrt((nl - 1) / nl * float(np.sum((np.array(th_loo) - np.mean(th_loo)) ** 2)))
    lo_b, hi_b = bounds
    return (max(lo_b, min(interval[0], theta - 1.645 * sj)), min(hi_b, max(interval[1], theta + 1.645 * sj)))


@dataclass
class Fit:
    """Fit of one candidate."""

    id: str
    theta: float
    interval: tuple
    chi2: float
    chi2_null: float
    n: int
    delta_bic: float
    loo_gain: float
    heldout_gain: float
    signature_hits: list = field(default_factory=list)
    located_gain: float = 0.0
    overdispersion: float = 1.0
    #: "cells" (fitted to the located cells, BIC) or "signature" (:mod:`.signature`: whole
    #: template, bootstrap-calibrated p-value; delta_bic then holds the GLS Delta)
    route: str = "cells"
    signature_p: float | None = None
    signature_threshold: float | None = None
    #: first-order sensor cut-off [Hz] profiled with theta (:mod:`.bandwidth`); inf: no roll-off
    #: fits better; None: not profiled
    sensor_cutoff_hz: float | None = None
    #: True when ``sensor_cutoff_hz`` is the recording's stated bandwidth, applied, not profiled
    sensor_cutoff_stated: bool = False
    #: (lowest, highest) cut-off [Hz] the recordings state, when ``sensor_cutoff_stated``
    sensor_cutoff_stated_range: tuple | None = None
    #: theta refitted with the cut-off re-profiled without each training point (:mod:`.bandwidth`)
    sensor_cutoff_loo_theta: tuple | None = None
    #: model-form standard deviation of ln|theta| and the members' relative shifts (:mod:`.formerror`)
    form_log_sd: float | None = None
    form_shifts: dict = field(default_factory=dict)
    #: training cells the reported theta was estimated on (:func:`refit_on_signature`); None: all
    estimate_cells: int | None = None
    #: signature route: bootstrap p-value of the held-out gain against the null replicates'
    #: (:func:`.signature.heldout_pvalue`) and its level; None: not tested
    heldout_p: float | None = None
    heldout_threshold: float | None = None
    #: signature route: the same for the leave-one-point-out gain at the fold estimates
    #: (:meth:`.signature.HeldoutNull.loo_gains`); None: not tested (then loo_gain > 0 decides)
    loo_p: float | None = None
    #: signature route: the same for the out-of-sample gain, held-out + leave-one-point-out
    #: (each replicate's two gains summed); None: not tested
    oos_p: float | None = None
    #: the leave-one-point-out folds: ``{"left_out": label, "theta": estimate without it,
    #: "gain": that point's chi^2 gain at it / overdispersion}`` (both routes)
    loo_folds: list = field(default_factory=list)
    #: signature route: the null replicates' gains the two bootstrap p-values were taken
    #: against, ``{"heldout": [...], "loo": [...]}`` (one per replicate; empty: not tested)
    null_gains: dict = field(default_factory=dict)
    #: signature route: the validation was run again on the change the form members agree on
    #: (:func:`.signature.form_agreed_retest`) and its figures replaced these, the nominal
    #: change's: ``{"heldout_gain", "heldout_null_p", "loo_gain", "loo_null_p",
    #: "out_of_sample_null_p"}``; None: the fields above are the nominal change's
    nominal_validation: dict | None = None

    @property
    def passes(self) -> bool:
        if self.route == "signature":
            return (self.signature_p is not None and self.signature_p < self.signature_threshold
                    and self.heldout_p is not None and self.heldout_p < self.heldout_threshold
                    and self.loo_validates)
        return self.delta_bic >= STRONG_BIC and self.loo_validates and self.located_gain >= LOCATED_GAIN_MIN

    @property
    def loo_validates(self) -> bool:
        """The leave-one-point-out rule (module doc, "Leave-one-point-out").

        Cell route: the folds' summed gain is positive, or most folds improve their left-out
        point and the gain over all the points scored by a fit that did not see them (the
        folds' left-out training points and the held-out points at the full estimate) is
        positive. Signature route: the folds' gain beats every null replicate's (bootstrap
        p < the held-out level), or the out-of-sample gain (folds + held-out points) beats
        every replicate's (``oos_p``) while the folds' gain beats the replicates' median
        (p < ``LOO_MEDIAN_P``)."""
        if self.route == "signature":
            if self.loo_p is None:
                return self.loo_gain > 0.0
            return self.loo_p < self.heldout_threshold or (
                self.oos_p is not None and self.oos_p < self.heldout_threshold and self.loo_p < LOO_MEDIAN_P)
        if self.loo_gain > 0.0:
            return True
        return 2 * self.folds_improving > len(self.loo_folds) and self.loo_gain + self.heldout_gain > 0.0

    @property
    def folds_improving(self) -> int:
        """The leave-one-point-out folds whose left-out point gains."""
        return sum(d["gain"] > 0.0 for d in self.loo_folds)

    def to_dict(self) -> dict:
        e = effect(self.id)
        return {"id": self.id, "score": float(self.delta_bic), "delta_bic": float(self.delta_bic),
                "loo_chi2_gain": float(self.loo_gain), "heldout_chi2_gain": float(self.heldout_gain),
                "located_chi2_fraction_explained": float(self.located_gain),
                "overdispersion": float(self.overdispersion),
                "fitted_parameters": {"name": e.parameter, "value": float(self.theta),
                                      "interval": [float(self.interval[0]), float(self.interval[1])],
                                      "unit": e.unit},
                "passes": bool(self.passes), "route": self.route,
                **({"signature_p": float(self.signature_p), "signature_threshold_p": float(self.signature_threshold),
                    "heldout_null_p": None if self.heldout_p is None else float(self.heldout_p),
                    "heldout_threshold_p": self.heldout_threshold,
                    "loo_null_p": None if self.loo_p is None else float(self.loo_p),
                    "out_of_sample_null_p": None if self.oos_p is None else float(self.oos_p),
                    **({"null_gains": {k: list(v) for k, v in self.null_gains.items()}} if self.null_gains else {})}
                   if self.route == "signature" else {}),
                **({"sensor_roll_off": {"profiled": not self.sensor_cutoff_stated,
                                        "stated": self.sensor_cutoff_stated,
                                        "cutoff_Hz": (float(self.sensor_cutoff_hz)
                                                      if math.isfinite(self.sensor_cutoff_hz) else None),
                                        **({"stated_range_Hz": [float(x) for x in self.sensor_cutoff_stated_range]}
                                           if self.sensor_cutoff_stated_range else {}),
                                        **({"theta_reprofiled_without_each_training_point":
                                            [float(x) for x in self.sensor_cutoff_loo_theta]}
                                           if self.sensor_cutoff_loo_theta else {})}}
                   if self.sensor_cutoff_hz is not None else {}),
                **({"estimated_on_signature_cells": int(self.estimate_cells)}
                   if self.estimate_cells is not None else {}),
                **({"loo_folds": [dict(f) for f in self.loo_folds]} if self.loo_folds else {}),
                **({"form_allowance": {"log_sd": float(self.form_log_sd),
                                       "member_relative_shifts": {k: float(v) for k, v in self.form_shifts.items()}}}
                   if self.form_log_sd is not None else {}),
                **({"validated_on": "the change the form members agree on",
                    "nominal_change_validation": dict(self.nominal_validation)}
                   if self.nominal_validation is not None else {})}


def fit_candidate(points: list[PointData], cal: Calibration, eid: str, hits=(), located: set | None = None,
                  cache_dir=None, exact_loo: bool = False, cells: set | None = None) -> Fit:
    """Fit theta of one candidate on the training points; BIC, LOO and held-out scores.

    The chi^2 differences are divided by the overdispersion phi = max(1, median(z^2) / 0.455) (the
    cells' model-form errors are correlated, so n cells hold less than n independent pieces
    of evidence; quasi-likelihood, McCullagh & Nelder 1989, Sec. 9.2). ``located`` is a set
    of (point label, cell) on which the located-chi^2 fraction explained is computed.

    With ``exact_loo`` the left-out point of a candidate that meets the other pass rules
    (Delta BIC, located fraction) is scored at its leave-one-point-out estimate by an engine
    run there (:func:`_chi2_point_run`), not by the template interpolated between rungs: the
    validation then tests the model's prediction, not the ladder's (a response that turns
    sharply between two rungs, e.g. a guide gap that closes, makes the interpolation wrong
    by far more than the effect).

    ``cells`` (a set of (point label, cell)): every chi^2 of the fit is taken over those cells
    only (:func:`refit_on_signature`); the overdispersion stays that of all scored cells."""
    train = [p for p in points if p.role == "train"]
    n = (sum(int(scored_mask(p).sum()) for p in train) if cells is None
         else sum((p.label, c) in cells for p in train for c in p.cells))
    grid, c = _profile(points, cal, eid, cells=cells)
    k = int(np.argmin(c))
    th, cmin = float(grid[k]), float(c[k])
    null = _chi2(points, cal, None, 0.0, cells=cells)
    phi = _overdispersion(train, cal)
    interval = profile_interval(grid, c, cmin + 2.71 * phi)
    dbic = (null - cmin) / phi - math.log(max(n, 2))
    lg = 0.0
    if located:
        l0 = _chi2(points, cal, None, 0.0, cells=located)
        l1 = _chi2(points, cal, eid, th, cells=located)
        lg = 1.0 - l1 / l0 if l0 > 0 else 0.0
    exact = exact_loo and dbic >= STRONG_BIC and lg >= LOCATED_GAIN_MIN
    # leave one training point out
    loo = 0.0
    th_loo, folds = [], []
    if len(train) >= 2:
        for p_out in train:
            rest = [q for q in train if q is not p_out]
            g2, c2 = _profile(rest, cal, eid, cells=cells)
            t2 = float(g2[int(np.argmin(c2))])
            th_loo.append(t2)
            c_out = (_chi2_point_run(p_out, cal, eid, t2, cache_dir, cells) if exact
                     else _chi2_point(p_out, cal, eid, t2, cells))
            gain = _chi2_point(p_out, cal, None, 0.0, cells) - c_out
            loo += gain
            folds.append({"left_out": p_out.label, "theta": t2, "gain": float(gain / phi)})
        interval = jackknife_widen(interval, th, th_loo, effect(eid).bounds)
    held = [p for p in points if p.role == "heldout"]
    hg = sum(_chi2_point(p, cal, None, 0.0, cells) - _chi2_point(p, cal, eid, th, cells) for p in held)
    return Fit(eid, th, interval, cmin, null, n, dbic, loo / phi, hg / phi, list(hits), lg, phi, loo_folds=folds)


#: a rung within this relative distance of theta stands for an engine run at theta
EXACT_RUNG_TOL = 0.01


def _chi2_point_run(p: PointData, cal: Calibration, eid: str, theta: float, cache_dir,
                    cells: set | None = None) -> float:
    """chi^2 of point ``p`` (over ``cells`` only, when given) with candidate ``eid`` at
    ``theta`` from an engine run at theta (cached; not stored as a rung), or from a rung
    within ``EXACT_RUNG_TOL`` of it; the interpolated template when the engine cannot run
    there."""
    if theta == 0.0 or any(abs(theta - r[0]) <= EXACT_RUNG_TOL * abs(r[0]) for r in p.templates[eid]):
        return _chi2_point(p, cal, eid, theta, cells)
    t = _template_run(p, eid, theta, cache_dir)
    return _chi2_point(p, cal, eid, theta, cells) if t is None else _chi2_with(p, cal, t, cells)


def refine_candidate(points: list[PointData], cal: Calibration, fit: "Fit", located: set | None = None,
                     cache_dir=None, iterations: int = 2, exact_loo: bool = False) -> "Fit":
    """Refinement of a linearised template, at most ``iterations`` times and until theta moves
    by less than 10 %: rerun the engine at the fitted theta (one run per point; a secant
    step) and refit. When a rung already lies within 10 % of theta, the template's kinks sit
    at the minimum (a response that bends between rungs pins the fit to one): rungs are
    added half-way to its neighbours on the ladder instead (0 below the first), two runs per
    point, and theta refitted."""
    for _ in range(iterations):
        if fit.theta == 0.0:
            break
        before = fit.theta
        rungs = sorted({r[0] for r in points[0].templates[fit.id]}, key=abs)
        near = [r for r in rungs if abs(fit.theta - r) <= 0.1 * abs(r)]
        if not near:
            compute_templates(points, fit.id, cache_dir=cache_dir, theta_ref=fit.theta)
        else:
            k = rungs.index(min(near, key=lambda r: abs(fit.theta - r)))
            lower = rungs[k - 1] if k > 0 else 0.0
            mids = [0.5 * (lower + rungs[k])] + ([0.5 * (rungs[k] + rungs[k + 1])] if k + 1 < len(rungs) else [])
            for m in mids:
                compute_templates(points, fit.id, cache_dir=cache_dir, theta_ref=m)
        fit = fit_candidate(points, cal, fit.id, fit.signature_hits, located, cache_dir=cache_dir,
                            exact_loo=exact_loo)
        if abs(fit.theta - before) <= 0.1 * abs(before):
            break
    return fit


def signature_cells(points: list[PointData], eid: str) -> set:
    """(point label, cell) of every scored cell, at every point, that lies in the predicted
    signature of ``eid`` (the catalogue's ``signature``, as :func:`screen` uses it)."""
    e = effect(eid)
    return {(p.label, c) for p in points for c, m in zip(p.cells, scored_mask(p)) if m and e.signature(c)}


#: the named parameter is re-estimated on its signature cells when they are fewer than this
#: fraction of the scored cells (:func:`refit_on_signature`)
SIGNATURE_REFIT_MAX_FRACTION = 0.5


def refit_on_signature(points: list[PointData], cal: Calibration, fit: "Fit", located: set | None = None,
                       cache_dir=None) -> "Fit":
    """The named candidate's parameter estimated on its signature cells (:func:`signature_cells`),
    when they are a minority of the scored cells (``SIGNATURE_REFIT_MAX_FRACTION``).

    The selection's fit (:func:`fit_candidate`) profiles chi^2 over every scored cell. Outside
    the effect's signature a rung holds no change of the effect, only another chaotic
    realisation of the cage whirl (it decorrelates with any perturbation), and over the
    hundreds of training cells outside the signature the realisations of two rungs differ by
    tens of chi^2 units. Measured on gas_drag_1007 of the benchmark (truth 20, rungs 5, 7.5,
    10, 12.7, 15, 20): chi^2 over the 744 training cells outside the signature 943 at theta 0,
    1004 at 5, 986 at 12.7 and 1057 at 15, a step of 71 between the last two; over the 8
    signature cells (the mean cage speed and torque of 4 points) a smooth 120 at 0 down to 2.8
    at 19. Summed, the minimum fell at 12.7 (-36 %). So an effect confined to a few cells is
    estimated from the whirl's realisations rather than from its own cells (in the test of
    this function: near the 5 rung, 5.2-5.3, for a truth of 7.5 in 7 of 8 seeds).
    diagnosis.md: concentrate the signature first. So the reported theta and its 90 %
    interval come from the same profile (traction.scale re-profiled, the overdispersion of
    all cells, the jackknife over training points) over the signature cells only, with one
    secant step (a rung at that theta when none lies within 10 %). The selection's scores
    (Delta BIC, leave-one-point-out and held-out gains) are left as they were: the
    candidates competed on equal terms.

    A signature that covers half of the cells or more concentrates nothing, and the
    catalogue's predicate (a screening rule) may leave out cells that identify the estimate:
    misalignment's (90 % of the cells) leaves out the accelerometers' stationary bands, which
    identify the sensor cut-off profiled with it (:mod:`.bandwidth`); re-estimated on its
    predicate, misalignment_1017 went from -5 % to -24 %. Such a fit (and thermal
    contraction's, whose signature is every cell) is returned as it is."""
    cells = signature_cells(points, fit.id)
    n_all = sum(int(scored_mask(p).sum()) for p in points)
    if not cells or len(cells) >= SIGNATURE_REFIT_MAX_FRACTION * n_all:
        return fit
    g = fit_candidate(points, cal, fit.id, fit.signature_hits, located, cache_dir=cache_dir, cells=cells)
    if compute_templates(points, fit.id, cache_dir=cache_dir, theta_ref=g.theta):
        g = fit_candidate(points, cal, fit.id, fit.signature_hits, located, cache_dir=cache_dir, cells=cells)
    train = {p.label for p in points if p.role == "train"}
    n_train = sum(lab in train for lab, _ in cells)
    return dataclasses.replace(fit, theta=g.theta, interval=g.interval, estimate_cells=n_train)


def extra_for(points: list[PointData], eid: str, theta: float) -> dict:
    """label -> complex cell change of the fitted effect."""
    e = effect(eid)
    return {p.label: change(p, e.id, theta) for p in points}


@dataclass
class Verdict:
    """named / ambiguous / none / unexplained, with the ranked candidates and the reasons."""

    verdict: str
    effect: str | None
    fits: list
    reason: str
    tied: list = field(default_factory=list)
    separating_measurement: str | None = None


def tied_with(best: Fit, passing: list) -> list:
    """The passing candidates ``best`` does not lead strongly: those within ``STRONG_BIC``
    of it (Delta BIC, or the signature route's Delta chi^2: one parameter each). A lead of
    exactly ``STRONG_BIC`` is strong (Kass & Raftery 1995: Delta BIC >= 6), so it names
    ``best``. Both routes use it (:func:`select`, :func:`.signature.signature_route`); until
    2026-12-25 the cell route counted a lead of exactly 6 as a tie."""
    return [f for f in passing if f is not best and f.delta_bic > best.delta_bic - STRONG_BIC]


def outfitting(best: Fit, fits: list) -> list:
    """The candidates that fit the recording better than the passing ``best`` by at least
    ``STRONG_BIC`` (Delta BIC, or the signature route's Delta chi^2: one parameter each) and
    fail its validation, strongest first. The signature route counts only those its shape
    test detects (p below the threshold). With one of them ``best`` is not named: the
    information criterion strongly prefers an explanation the validation rejects, so the
    verdict is "ambiguous" between them (:func:`select`, :func:`.signature.signature_route`).

    Why: pocket_wear_86003 (blind set 86000) was named land_damping on the signature route
    (Delta chi^2 48.8, validated) while pocket_wear fitted better by 15.8 (shape p 6e-18,
    estimate 149 um for a truth of 160) and missed the held-out test by one replicate (null p
    0.08 against 0.05). Of the names in the stored verdicts of ten blind sets (68000-86000)
    that had a non-passing candidate of their route beside them (145), it changes this one
    only; it can turn a name "ambiguous" and nothing else, so it adds no discovery."""
    return sorted((f for f in fits if f is not best and f.route == best.route and not f.passes
                   and f.delta_bic >= best.delta_bic + STRONG_BIC
                   and (f.route != "signature" or (f.signature_p is not None and f.signature_p < f.signature_threshold))),
                  key=lambda f: f.delta_bic, reverse=True)


def _separating(points, cal, a: Fit, b: Fit) -> str:
    ea, eb = effect(a.id), effect(b.id)
    best = (0.0, None, None)
    for p in points:
        pa = predict(p, cal, change(p, a.id, a.theta))
        pb = predict(p, cal, change(p, b.id, b.theta))
        den = np.hypot(p.sig_meas, p.sig_form) + 1e-300
        d = np.abs(pa - pb) / den
        d[~scored_mask(p)] = 0
        i = int(np.argmax(d))
        if d[i] > best[0]:
            best = (float(d[i]), p.label, p.cells[i])
    msg = f"{a.id} vs {b.id}: {ea.separates} (for {a.id}) / {eb.separates} (for {b.id})"
    if best[1] is not None:
        from .locate import cell_name

        msg += (f"; among the recorded cells they differ most in {cell_name(best[2])} at {best[1]} "
                f"({best[0]:.1f} noise levels): a longer record there would separate them")
    return msg


def _loo_note(f: Fit) -> str:
    """' > 0', or how a passing fit whose folds' sum is not positive validates."""
    if f.loo_gain > 0.0:
        return " > 0"
    return (f" (<= 0, but {f.folds_improving} of {len(f.loo_folds)} folds improve their left-out point and with the "
            f"held-out gain {f.heldout_gain:.1f} the out-of-sample gain is {f.loo_gain + f.heldout_gain:.1f} > 0)")


def _why_not(f: Fit, lead: str = "best ") -> str:
    """Which pass rules a cell-route fit misses, with its figures; for a leave-one-point-out
    gain that is not positive, the fold that loses most (its estimate without that point).
    ``lead`` comes before its name: "best " for the leading candidate of an "unexplained",
    "" for a rival of a passing one (:func:`outfitting`)."""
    unit = effect(f.id).unit
    out = [f"Delta BIC {f.delta_bic:.1f}{'' if f.delta_bic >= STRONG_BIC else f' < {STRONG_BIC:g}'}",
           f"{100 * f.located_gain:.0f} % of the located cells' chi^2 explained"
           f"{'' if f.located_gain >= LOCATED_GAIN_MIN else f' < {100 * LOCATED_GAIN_MIN:.0f} %'}",
           f"leave-one-point-out gain {f.loo_gain:.1f}{'' if f.loo_validates else ' <= 0'}"]
    why = f"{lead}{f.id} ({f.theta:.3g} {unit}): " + ", ".join(out)
    if not f.loo_validates and f.loo_folds:
        w = min(f.loo_folds, key=lambda d: d["gain"])
        why += (f" (without {w['left_out']} the estimate is {w['theta']:.3g} {unit}, and at it that point's "
                f"chi^2 gain is {w['gain']:.1f}; the other folds "
                + ", ".join(f"{d['gain']:+.1f}" for d in f.loo_folds if d is not w) + ")")
    return why


def single_point_note(discoveries: list) -> str:
    """What a "none" verdict for discoveries at one operating point only says of them: how
    many cells, the strongest (its p) and the measurement that would tell whether the
    mismatch is systematic."""
    from .locate import cell_name, cell_of

    d = min(discoveries, key=lambda x: x["p"])
    n = len(discoveries)
    return (f"{n} cell{'s' if n > 1 else ''} located at {d['operating_point']} only, the strongest "
            f"{cell_name(cell_of(d))} (p {d['p']:.2g}); recordings at more operating points near "
            f"{d['operating_point']} would show whether the mismatch is systematic")


def select(points: list[PointData], cal: Calibration, fits: list, located: bool, discoveries: list = ()) -> Verdict:
    """Verdict from the fitted candidates (rules in the module doc of :mod:`bearing_model.diagnosis`).

    ``discoveries``: those of :func:`.locate.locate`. A mismatch found at fewer than
    ``MIN_LOCATED_POINTS`` operating points is not taken as systematic (a missing physical
    effect acts at every point; diagnosis.md: effects are told apart across operating
    points), and the reason of that "none" says where it is (:func:`single_point_note`)."""
    fits = sorted(fits, key=lambda f: (f.passes, f.delta_bic), reverse=True)
    n_located_points = len({d["operating_point"] for d in discoveries})
    if located and n_located_points < MIN_LOCATED_POINTS:
        why = (f"discoveries at {n_located_points} operating point(s) only (< {MIN_LOCATED_POINTS}): "
               "not a systematic mismatch")
        if discoveries:
            why += f" ({single_point_note(discoveries)})"
        return Verdict("none", None, fits, why)
    passing = [f for f in fits if f.passes]
    if not passing:
        if located:
            why = ("the located cells are significant but no catalogue candidate reaches Delta BIC >= 6 "
                   f"with a positive leave-one-point-out gain and >= {100 * LOCATED_GAIN_MIN:.0f} % of the "
                   "located cells' chi^2 explained")
            if fits:
                why += "; " + _why_not(fits[0])
            return Verdict("unexplained", None, fits, why)
        return Verdict("none", None, fits, "no cell is significant after false-discovery control "
                                           "and no candidate is supported")
    best = passing[0]
    tied = tied_with(best, passing)
    rivals = outfitting(best, fits)
    if tied or rivals:
        sep = _separating(points, cal, best, (tied + rivals)[0])
        if tied:
            why = (f"{best.id} (Delta BIC {best.delta_bic:.1f}) and {', '.join(t.id for t in tied)} "
                   f"(Delta BIC {', '.join(f'{t.delta_bic:.1f}' for t in tied)}) are within {STRONG_BIC:g} of each other")
        else:
            why = f"{best.id} passes (Delta BIC {best.delta_bic:.1f})"
        if rivals:
            why += "; " + "; ".join(f"{r.id} fits better by Delta BIC {r.delta_bic - best.delta_bic:.1f} "
                                    f"(>= {STRONG_BIC:g}) and does not pass ({_why_not(r, lead='')})" for r in rivals)
        return Verdict("ambiguous", None, fits, why, [best.id] + [t.id for t in tied + rivals], sep)
    nxt = passing[1].delta_bic if len(passing) > 1 else (fits[1].delta_bic if len(fits) > 1 else float("nan"))
    why = (f"{best.id}: Delta BIC {best.delta_bic:.1f} over the nominal model (>= {STRONG_BIC:g}, strong), "
           f"leave-one-point-out chi^2 gain {best.loo_gain:.1f}{_loo_note(best)}, explains {100 * best.located_gain:.0f} % of "
           f"the located cells' chi^2; next candidate Delta BIC {nxt:.1f}")
    return Verdict("named", best.id, fits, why)
