"""Whole-signature test of a candidate with a correlated model-form covariance.

Cell by cell (:mod:`.locate`) an effect whose evidence is spread over hundreds of cells of
2-3 sigma each is never found: Benjamini-Hochberg over ~1500 cells asks for ~4.3 sigma in
one cell. Summing the evidence along the candidate's template needs a covariance of the
residuals that is right *along the template*, and the per-cell model-form allowance is not:
the model-form error of a real bearing (clearances, traction integration, traction level,
sensor gains) is one coherent departure shared by all cells and all operating points, and it
projects onto a template coherently.

Here the residual covariance over all scored cells of the training points is

    C = diag(v) + U U^T                                           (Kennedy & O'Hagan 2001)

* ``v``: the per-cell variance that is independent from cell to cell: measurement noise +
  the chaotic part of the whirl (the recording and the nominal run are two realisations of
  it), estimated from ``CHAOS_RUNS`` re-runs of the nominal model perturbed by
  ``CHAOS_PERTURBATION`` in ``traction.scale`` (:func:`ensure_chaos`), floored at the
  per-cell form floor of :func:`.compare.form_floor`. Each cell's estimate is a sample
  variance of ``CHAOS_RUNS`` + 1 runs, chi^2 with ``CHAOS_RUNS`` degrees of freedom; the GLS
  weights are its inverse, so a variance estimated too small gives its cell the weight of
  many. With 2 re-runs one cell in ten (P(chi^2_2 < 0.2) = 0.095) had its variance
  underestimated ten times or more; with 8, one in 1300. The bootstrap null uses the same
  estimates, so the test was valid either way; what the noisy weights cost was power.
  Measured on the benchmark (2 -> 8 re-runs): pocket_wear_1003 named (p 1.5e-3 -> 7.7e-4),
  gravity_1021 p 2.5e-4 -> 1.2e-8 (its fit still does not validate), the five cases this
  route named stay named; the 60 controls' 660 p-values below 0.05: 25 -> 17, below the
  threshold: 1 -> 1 (the same control). The re-runs are of the nominal model at each point,
  so every recording set at the same points shares them. The per-cell allowance of the cell
  route (sigma_form, the root-sum-square of the member departures) is *not* used here: the
  members' systematic departures are the coherent columns of U, and counting them again as
  independent per-cell variance would take most of the power of the test (measured on
  ball_diameter_variation_1012 of the benchmark: the template's GLS norm was 7.2 with
  sigma_form in ``v`` against 26 with the measurement noise alone);
* ``U``: one column per coherent departure, the same coefficient at every point:
  every form-ensemble member (its departure from the nominal, i.e. a standard deviation of
  one such member), ``traction.scale`` +/- its prior sd, the radial clearance +/- its prior
  sd, a gain error of ``GAIN_SD`` per gain-calibrated channel, the probe offsets (the
  calibration spends them), and a first-order sensor roll-off (``ROLL_OFF_HZ``, the sensor
  bandwidth is not in the recording format), left out on the channels whose recording states
  its bandwidth (``bandwidth_Hz``: every model run is seen through it there, and the null
  replicates' sensors roll off at it instead of a drawn cut-off).

The statistic of candidate e is the drop of the generalised chi^2,
Delta_e = Q(r) - min_theta Q(r - T_e(theta)), Q(x) = x^T C^-1 x (Woodbury; U has a few
dozen columns), with T_e the template ladder of :mod:`.catalogue`. Under "model + noise +
form error" Delta_e is a (half) chi^2_1; it is divided by the overdispersion
phi = max(1, Q(r) / N) so that a covariance that is too small everywhere does not make
evidence. Delta_e is the gain of the fit: it estimates theta, ranks the passing candidates
(the information criterion) and is validated on the held-out points.

Detection by shape (``DETECT_BY_SHAPE``, since 2026-12-24). What decides whether candidate e
is detected is not Delta_e but the shape statistic

    S_e = max_theta max(0, T_e(theta)^T C^-1 r)^2 / (T_e(theta)^T C^-1 T_e(theta)) / phi,

the squared projection of the residual on the direction of each rung of the ladder with the
amplitude free (a matched-subspace detector, Scharf & Friedlander 1994), calibrated by the
same bootstrap null. Delta_e asks the amplitude to be the nominal model's at the same theta.
A real bearing's amplitude is not: the sensitivity of a cell to an effect depends on the
form (clearances, traction, contact law), and where the signature also changes shape along
theta no theta fits both. Measured on misalignment_1016 of the standard set (truth 4e-4
rad): along the template at 4e-4 the training residual's GLS projection is z = 5.3 at an
amplitude of 0.48 of the nominal's; the fit at 4e-4 loses (Delta -6), the rung below (2.5e-4)
points elsewhere (z 0.3), so the profile's best is theta 2.6e-5 at Delta 2.0 (p 0.15), while
S = 38 at the rung direction of 5.25e-4 with an amplitude of 0.39 (p 4.7e-5; its null: mean
3.0, largest of 24 12.8). Prototype on the stored recordings (the same null replicates, scaled-chi^2
fit): of the 61 controls' 671 p-values 21 were below 0.05, 5 below 0.01 and none below the
threshold (Delta: 15, 1 and none); pocket_wear_1003 p 1.3e-3 -> 2.0e-4 and misalignment_1016
0.2 -> 4.7e-5 (the truth's candidates), but also misalignment at 7.7e-5 in traction_change_1010
and 2.4e-5 in cage_imbalance_13000 of the fresh set, where the fit along it does not validate
(the verdict is then "unexplained", a located mismatch that is not named). The amplitude is
not a parameter of the effect: theta is still estimated, and validated, by the fit with the
nominal amplitude (a named effect's theta is that of Delta_e). The located cells of a named
effect are the shares of its fit's Delta (where it explains the residual, as before); those of
a significant candidate whose fit does not validate, the shares of S_e at its theta and
amplitude (where it was detected). A candidate passes at ``p < ALPHA / n_candidates``
(Bonferroni).

Known property of the templates (measured, left as it is). The residual is taken against the
nominal run, r = m - c_nom, and the catalogue's rungs T_k = c(theta_k) - c_nom hold the same
chaotic realisation of the nominal run with the other sign. In a chaos-dominated cell a fit
along them explains part of the residual with itself (E|r - a T_k|^2 = s^2 (1 + a^2 + (1 -
a)^2), smallest at a = 1/2), so Delta is inflated on every recording, with or without an
effect. The bootstrap null carries the same inflation, which keeps the test valid but costs
power: on the benchmark's controls the null means of ten candidates were 7-77 against 0.5
for a half-chi^2_1. Rebasing the rungs on the mean of the chaos re-runs (|c(theta_k)| minus
that mean, in magnitudes) removes it: those null means fell to 0.8-15, and the p-values of
the five effects this route names fell by 0-9 decades (misalignment_1016 4e-7 -> 3e-15,
traction_change_1011 3e-10 -> 2e-19). But the controls' p-values then fell below the null's
quantiles too often (p < 0.01 in 4.7 % of 660, 12 below the Bonferroni threshold against 0.6
expected; mostly misalignment, traction change, cage imbalance and gravity). Not adopted,
because it would make the reported p-values anti-conservative without naming any more cases
(same benchmark: 15/22 named, one control named). Most of the cause, as measured, is the
integrator, the one form difference of the benchmark's truth outside the null's tolerances
(its strips, clearances, traction and sensor roll-off are inside them). The null replicates
are computed at the nominal run's tolerance (rtol 1e-6) and share its numerical error, which
a recording of an exact process does not. Measured on 20 controls with the rebased rungs and
fresh null draws (other seeds than the route's): with the replicates at rtol 1e-6, 8.6 % of
the 220 p-values were below 0.05, 3.6 % below 0.01, 3 below the threshold; with them at rtol
1e-7, 6.4 %, 0.91 % and none (one draw set each). Both together (rebased rungs, null
replicates at rtol 1e-7), measured with 2 chaos re-runs on the 11 effect cases of the
benchmark that reach this route: the five it names stay named and no other is named.
traction_change_1010 becomes the best candidate (p 1e-5, theta -0.39 against -0.35) but
fails leave-one-point-out (-22.9: the two 10000 rpm points, where the nominal whirl is in
another regime than the truth's, get worse); gravity_1021 goes from p 2.5e-4 to 1.2e-3 and
pocket_wear_1003 from 1.5e-3 to 4.5e-3. Not adopted: it names nothing more and its controls
were not re-measured.

Null replicates at a tighter tolerance (``NULL_RTOL`` 1e-7, since 2026-12-24). A recording is
of an exact process. The nominal prediction, its templates and its chaos re-runs are at the
engine's default rtol 1e-6, where at 20,000 r/min the verlet integrator steps at 1.7 of its
stability bound and amplifies round-off (the xfail of ``test_pure_thrust_symmetry``). The
replicates stand for recordings, so they are run at 1e-7 and the nominal model's numerical
error is part of the null (the rungs stay at 1e-6). Measured on a new machine, where the
standard set's 60 controls with the replicates at 1e-6 gave 6 false discoveries (0 in the
earlier machine's runs of the same seeds: the chaotic whirl makes every run depend on the
floating-point details). Over its 60 controls and the 60 of two fresh sets (seeds 51000,
53000), the p-values below 0.05 / 0.01 / the threshold went from 91 / 44 / 16 of 1320 to
54 / 21 / 5, and the false discoveries from 9 to 4. The 78 effect cases of the same three
sets that pass C4 lost two names to "unexplained": misalignment_52032 and pocket_wear_50003,
whose held-out gains of 3.9 and 9.1 two of the new replicates reach (null p 0.12). The
standard set's 24 effect cases kept every verdict and estimate. With the replicates at 1e-8
the standard controls give the same counts (27 / 11 / 2 of 660 against 27 / 10 / 2, 2 false
discoveries), so what matters is the replicate being more exact than the prediction, not its
matching the benchmark truth's own 1e-7.

A second validation on the change the form members agree on (``FORM_AGREED_RETEST``, since
2026-12-25; :func:`form_agreed_retest`). When some candidate is detected and no fit
validates, the candidate of largest Delta is tested again: the same estimates and the same
null replicates, with each cell's change multiplied by the form members' agreement on it,
max(0, 1 - U / d_0^2), the factor of the report's 'after' prediction (:mod:`.formerror`).
The nominal model's change at a held-out point can hold a response of its own whirl regime
that the form tolerances do not pin down; where the truth's regime differs, that point loses
by it while the effect is right (gravity_60020 of blind set 60000: -215.5 on the held-out
points, 53.4 of it in one cage-orbit cell). The test it replaces asked the nominal model's
whole change to carry; this one asks the part of it the model can predict within its form
tolerances, which is the prediction the report scores. The retest is a second chance: a
candidate passes if either validation passes, so its level is at most twice the one test's
(each asks the gain to beat all 24 replicates). It acts only on recordings the route
answered "unexplained". Measured by re-diagnosing those of the 17 blind sets of
benchmarks/DIAGNOSIS_RESULTS.md (31 recordings; four of them were looked at while the rule
was made): 10 become correct names (traction change 8, gravity 1, misalignment 1), one a
wrong name (traction_change_90010 named misalignment, 5e-5 rad), 20 stay "unexplained",
among them the one control. Their estimates are within 20 % of the truth in 2 of the 10
(traction change is under-estimated by 24-48 % in 7 of its 8, where traction.scale's
calibration took part of it up; gravity 16.95 for 9.81), and every 90 % interval covers the
truth. The located cells' held-out NRMSE gain of those names is 0-5 %: the agreed change
moves few cells. On the four sets run after it (92000-98000) it acted on 12 recordings and named two of
them, both correctly (traction_change_94011; gravity_98021, 13 % off), among the ten others
one control (control_97000, "unexplained" before and after).
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .compare import (GAIN_CHANNELS, OFFSET_BOUND, RADIAL_PRIOR_SD, STIFFNESS_TOLERANCE, TRACTION_PRIOR_SD,
                      Calibration, PointData, cell_gains, cell_values, form_floor, predict, residual, run_bandwidth,
                      scored_mask)
from .features import band_limits

__all__ = ["GroupTest", "NullModel", "covariance_factors", "ensure_chaos", "group_test", "null_replicates", "fit_null",
           "signature_pvalues", "form_agreed_retest"]

GAIN_SD = 0.03  #: residual sensor-gain uncertainty after the calibration [-]
ROLL_OFF_HZ = 8000.0  #: first-order sensor roll-off of one standard deviation [Hz]
ALPHA = 0.01
CHAOS_RUNS = 8  #: perturbed re-runs of the nominal model per point that estimate the chaotic variance
CHAOS_PERTURBATION = 1e-6  #: relative perturbation of traction.scale of a chaos re-run [-]
#: detect by the shape statistic (module doc, "Detection by shape"); False: by Delta
DETECT_BY_SHAPE = True


def chaos_specs(p: PointData) -> list:
    """Specs of the chaos re-runs of point ``p`` (the nominal with traction.scale x (1 + k eps))."""
    s = p.spec
    return [s.replace(**{"traction.scale": s.traction.scale * (1.0 + k * CHAOS_PERTURBATION)})
            for k in range(1, CHAOS_RUNS + 1)]


def ensure_chaos(points: list[PointData], cache_dir=None) -> None:
    """Set ``p.chaos_var`` of every point: twice the sample variance of each cell (magnitude of
    an order cell, value of a real cell) over the nominal run and its ``CHAOS_RUNS`` perturbed
    re-runs (a perturbation far below any tolerance changes only the chaotic realisation).
    A re-run that stops is left out; with none left the chaos variance is 0 (the form floor
    remains)."""
    from .compare import _vector, point_features
    from .simcache import STARTUP, simulate_channels

    for p in points:
        if p.chaos_var is not None:
            continue
        runs = [cell_values(p.nom, p.is_order)]
        for spec in chaos_specs(p):
            ch = simulate_channels(spec, p.op, p.window, STARTUP, cache_dir=cache_dir)
            if ch["_status"] == "ok":
                runs.append(cell_values(_vector(point_features(p, ch), p.cells), p.is_order))
        p.chaos_var = 2.0 * np.var(runs, axis=0, ddof=1) if len(runs) > 1 else np.zeros(len(p.cells))


def _cell_freq(p: PointData) -> np.ndarray:
    """Frequency [Hz] of every cell (order x frame speed; band centre; 0 for DC)."""
    wc = float(np.mean(p.sim_channels["cage_speed"])) / (2 * math.pi)
    ws = p.op.shaft_speed / (2 * math.pi)
    f = np.zeros(len(p.cells))
    for i, (ch, fr, o) in enumerate(p.cells):
        band = band_limits(o)
        if isinstance(o, (int, np.integer)):
            f[i] = abs(int(o)) * (wc if fr == "cage" else ws)
        elif band is not None:
            f[i] = 0.5 * (band[0] + band[1])
        elif o == "fwd1":
            f[i] = wc
    return f


def covariance_factors(points: list[PointData], cal: Calibration, roll_off: bool = True):
    """Residual r, diagonal variance v and coherent directions U (columns) over the scored
    cells of ``points`` (stacked)."""
    rs, vs, sl = [], [], []
    cols: dict = {}
    n0 = 0
    for p in points:
        mask = scored_mask(p)
        pred = predict(p, cal)
        # independent per-cell variance: noise + chaos (module doc); without a chaos estimate
        # (ensure_chaos not run) the cell route's allowance
        r, v = residual(p, pred, None if p.chaos_var is None else
                        np.maximum(p.chaos_var, form_floor(p.cells, p.nom, p.is_order) ** 2))
        rs.append(r[mask])
        vs.append(np.maximum(v[mask], 1e-300))
        n = int(mask.sum())
        sl.append(slice(n0, n0 + n))

        def put(name, vec):
            cols.setdefault(name, []).append((len(rs) - 1, vec[mask]))

        g = cell_gains(p, cal)
        for name, d in p.form_dirs.items():
            put("form:" + name, g * d)
        for name, dc in (("traction", {"traction_scale": cal.traction_scale + TRACTION_PRIOR_SD}),
                         ("radial", {"radial_change": cal.radial_change + RADIAL_PRIOR_SD})):
            put(name, predict(p, dataclasses.replace(cal, **dc)) - pred)
        ac = np.array([c[2] != "DC" for c in p.cells])
        for ch in GAIN_CHANNELS:
            sel = np.array([(c[0] == ch or (ch == "cage_y" and c[0] == "cage_orbit")) for c in p.cells]) & ac
            if sel.any():
                put("gain:" + ch, np.where(sel, GAIN_SD * pred, 0.0))
        for ch in ("cage_y", "cage_z"):
            sel = np.array([c == (ch, "stationary", "DC") for c in p.cells])
            if sel.any():
                put("offset:" + ch, np.where(sel, OFFSET_BOUND, 0.0))
        if roll_off:
            f = _cell_freq(p)
            # a channel whose bandwidth the recording states is predicted through it: no roll-off allowance
            stated = run_bandwidth(p)
            acc = np.array([(c[0].startswith("outer_ring_accel") or c[0] == "friction_torque") and c[0] not in stated
                            for c in p.cells]) & ac
            h = 1.0 / np.sqrt(1.0 + (f / ROLL_OFF_HZ) ** 2) - 1.0
            put("roll_off", np.where(acc, h * pred, 0.0))
        n0 += n
    r = np.concatenate(rs)
    v = np.concatenate(vs)
    U = np.zeros((r.size, len(cols)))
    for j, (name, parts) in enumerate(cols.items()):
        for k, vec in parts:
            U[sl[k], j] = vec
    return r, v, U


class _Gls:
    """Q(x) = x^T (diag(v) + U U^T)^-1 x by Woodbury."""

    def __init__(self, v, U):
        self.w = 1.0 / v
        self.U = U
        M = np.eye(U.shape[1]) + U.T @ (self.w[:, None] * U)
        self.Minv = np.linalg.inv(M)

    def solve(self, x):
        """C^-1 x."""
        wx = self.w * x
        return wx - self.w * (self.U @ (self.Minv @ (self.U.T @ wx)))

    def q(self, x):
        return float(x @ self.solve(x))


@dataclass
class GroupTest:
    """Result of :func:`group_test` for one candidate."""

    id: str
    theta: float
    delta: float      #: Q(r) - min Q(r - T), divided by phi: the fit's gain (selection, BIC)
    phi: float
    n: int
    grid: np.ndarray | None = None     #: theta grid of the profile
    q: np.ndarray | None = None        #: Q(r - T(theta)) / phi on the grid
    contrib: np.ndarray | None = None  #: per-cell share of Delta at the fitted theta (stacked cells)
    cells: list | None = None          #: (point label, cell) of the stacked cells
    #: shape statistic max_theta max(0, T^T C^-1 r)^2 / (T^T C^-1 T) / phi (module doc,
    #: "Detection by shape"), the theta of its maximum and the amplitude a = T^T C^-1 r /
    #: T^T C^-1 T there; None: not computed (then :attr:`stat` is ``delta``)
    shape: float | None = None
    theta_shape: float | None = None
    scale: float | None = None
    contrib_shape: np.ndarray | None = None  #: per-cell share of the shape statistic (stacked cells)

    @property
    def stat(self) -> float:
        """The detection statistic whose bootstrap null gives the p-value (:func:`signature_pvalues`)."""
        return self.shape if DETECT_BY_SHAPE and self.shape is not None else self.delta


def detection_statistic() -> str:
    """Name of the statistic the route detects by: "shape" or "Delta" (``DETECT_BY_SHAPE``)."""
    return "shape" if DETECT_BY_SHAPE else "Delta"


def _template(points, cal, eid, th, base, factors: dict | None = None):
    """Stacked change of the scored cells' prediction with candidate ``eid`` at ``th``;
    ``base``: the calibrated nominal prediction of every point (:func:`_bases`);
    ``factors``: label -> per-cell factor on the cell change (the form members' agreement,
    :func:`.formerror.agreement_factors`), None: the nominal model's change as it is."""
    from .catalogue import change

    return np.concatenate([(predict(p, cal, change(p, eid, th) * (1.0 if factors is None else factors[p.label]))
                            - b)[scored_mask(p)] for p, b in zip(points, base)])


def _bases(points, cal) -> list:
    return [predict(p, cal) for p in points]


def group_test(points: list[PointData], cal: Calibration, eids, roll_off: bool = True,
               roles=("train",), n_grid: int = 41, shares: bool = True) -> list:
    """Whole-signature test of every candidate in ``eids`` on the points with ``roles``
    (module doc). The templates must have been computed (:func:`.catalogue.compute_templates`).
    ``shares``: also the per-cell shares of Delta and of the shape statistic (``contrib``,
    ``contrib_shape``; the located cells); False leaves them None (the null replicates and
    the leave-one-point-out folds use the statistics and theta only)."""
    from .catalogue import effect, refined_profile

    use = [p for p in points if p.role in roles]
    r, v, U = covariance_factors(use, cal, roll_off)
    base = _bases(use, cal)
    G = _Gls(v, U)
    q0 = G.q(r)
    phi = max(1.0, q0 / r.size)
    cells = [(p.label, c) for p in use for c, m in zip(p.cells, scored_mask(p)) if m]
    Cr = G.solve(r)
    out = []
    for eid in eids:
        lo, hi = effect(eid).bounds
        grid = np.unique(np.concatenate([np.linspace(lo, hi, n_grid), [0.0]]))
        proj = {}  # theta -> (T^T C^-1 r, T^T C^-1 T, T)

        def q_at(th):  # Q(r - T) = Q(r) - 2 T^T C^-1 r + T^T C^-1 T
            if th == 0.0:
                return q0
            t = _template(use, cal, eid, th, base)
            c, tt = float(t @ Cr), float(t @ G.solve(t))
            proj[th] = (c, tt, t)
            return q0 - 2.0 * c + tt

        grid, q = refined_profile(grid, q_at)
        k = int(np.argmin(q))
        d = (q0 - q[k]) / phi
        # the shape statistic: the best amplitude along each rung's direction
        zs = {th: max(c, 0.0) ** 2 / tt for th, (c, tt, _) in proj.items() if tt > 0.0}
        th_s = max(zs, key=zs.get) if zs else 0.0
        shape = zs.get(th_s, 0.0) / phi
        # no rung points along the residual: no theta and no amplitude to report
        th_s, scale = (th_s, proj[th_s][0] / proj[th_s][1]) if shape > 0.0 else (0.0, 0.0)
        def share(t):  # per-cell share of Q(r) - Q(r - t)
            return t * G.solve(2.0 * r - t)

        contrib = share(proj[grid[k]][2]) if shares and grid[k] != 0.0 else None
        contrib_shape = share(scale * proj[th_s][2]) if shares and shape > 0.0 else None
        out.append(GroupTest(eid, float(grid[k]), float(d), phi, r.size, grid, q / phi, contrib, cells,
                             float(shape), float(th_s), float(scale), contrib_shape))
    return out


def point_gain(points: list[PointData], cal: Calibration, eid: str, theta: float, roll_off: bool = True,
               factors: dict | None = None) -> float:
    """Q(r) - Q(r - T(theta)) on ``points`` (any roles): > 0 when theta improves them.
    ``factors``: as :func:`_template`."""
    if theta == 0.0 or not points:
        return 0.0
    r, v, U = covariance_factors(points, cal, roll_off)
    G = _Gls(v, U)
    return G.q(r) - G.q(r - _template(points, cal, eid, theta, _bases(points, cal), factors))


def _phi(points: list[PointData], cal: Calibration, roll_off: bool = True) -> float:
    """Overdispersion max(1, Q(r) / N) of the residuals of ``points`` (as :func:`group_test`)."""
    r, v, U = covariance_factors(points, cal, roll_off)
    return max(1.0, _Gls(v, U).q(r) / r.size)


# --- parametric-bootstrap null ----------------------------------------------------------------
#
# The group statistic is far from chi^2_1 on recordings without an effect: the model-form
# error projects onto the templates more than the covariance above allows (measured on 45
# benchmark controls: Delta of 8-26 on average per candidate, against 0.5). Its null
# distribution is therefore simulated (a parametric bootstrap, Efron & Tibshirani 1993,
# ch. 6): recordings of the nominal model with its form tolerances drawn at random, sensor
# nuisances and the recording's own noise, through the same calibration and the same test.

NULL_REPLICATES = 24  #: bootstrap replicates of the null (one engine run per point each)
NULL_SEED = 20261216
#: form tolerances of a null replicate (the tool's stated model-form uncertainty)
NULL_CLEARANCE = 0.10      #: pocket, guide and radial clearance: x U(1 - c, 1 + c)
NULL_TRACTION = 0.15       #: traction.scale: x U(1 - c, 1 + c)
NULL_STRIPS = (3, 5)       #: traction integration points, drawn with equal probability
#: contact law: inner and outer race stiffness (ModelOptions.inner/outer_stiffness_scale),
#: each x U(1 - c, 1 + c), drawn independently (compare.STIFFNESS_TOLERANCE)
NULL_STIFFNESS = STIFFNESS_TOLERANCE
NULL_GAIN_SD = 0.02        #: sensor gain error [-]
NULL_OFFSET_SD = 20e-6     #: probe offset [m]
NULL_RUNOUT = (0.3e-6, 0.8e-6)  #: y-probe runout amplitude at 1x cage [m]
NULL_ROLL_OFF_HZ = (5000.0, 50000.0)  #: first-order sensor cut-off, log-uniform [Hz]
#: integrator tolerance of a null replicate's engine run: a recording is of an exact process,
#: the nominal prediction is at the engine's default rtol 1e-6, so a replicate stands for the
#: recording at a tighter tolerance and the nominal model's numerical error is in the null
NULL_RTOL = 1e-7


def null_settings():
    """The engine settings of a null replicate's run (``NULL_RTOL``, the cache's output spacing)."""
    from ..simulate import SimulationSettings
    from .simcache import OUTPUT_INTERVAL

    return SimulationSettings(rtol=NULL_RTOL, output_interval=OUTPUT_INTERVAL)


def null_spec(spec, k: int):
    """The spec of null replicate ``k``: ``spec`` with the replicate's form-tolerance draw (the
    same draw at every point, one bearing per replicate)."""
    return _null_spec(spec, np.random.default_rng([NULL_SEED, k, 0]))


def _null_spec(spec, rng):
    c, tr, ks = NULL_CLEARANCE, NULL_TRACTION, NULL_STIFFNESS
    return spec.replace(**{
        "traction.strips": int(rng.choice(NULL_STRIPS)),
        "cage.pocket_clearance": spec.cage.pocket_clearance * rng.uniform(1 - c, 1 + c),
        "cage.guide_clearance": spec.cage.guide_clearance * rng.uniform(1 - c, 1 + c),
        "geometry.radial_clearance": spec.geometry.radial_clearance * rng.uniform(1 - c, 1 + c),
        "traction.scale": spec.traction.scale * rng.uniform(1 - tr, 1 + tr),
        # drawn after the others, so that their draws are those of the replicates before
        "model.inner_stiffness_scale": spec.model.inner_stiffness_scale * rng.uniform(1 - ks, 1 + ks),
        "model.outer_stiffness_scale": spec.model.outer_stiffness_scale * rng.uniform(1 - ks, 1 + ks),
    })


def _replicate_point(p: PointData, ch: dict, nuis: dict, rng) -> PointData:
    """A copy of ``p`` whose measurement is the engine run ``ch`` through the sensor nuisances
    ``nuis`` plus white noise of the recording's stated noise_rms."""
    from .compare import _measured_features, _vector
    from .recording import Run
    from .simcache import sensor_chain

    t = ch["t"]
    # the replicate's sensors roll off at the recording's stated bandwidth, elsewhere at the drawn cut-off
    out = sensor_chain(t, ch, [n for n in p.run.channels if n in ch], 1.0 / float(t[1] - t[0]), nuis["fc"],
                       nuis["gain"], nuis["offset"], nuis["runout"], nuis["runout_phase"], p.run.noise_rms, rng,
                       fc_by_channel=p.run.bandwidth_hz)
    run = Run(p.run.name + "-null", t, out, {}, p.run.meta, p.run.conditions, noise_rms=p.run.noise_rms,
              bandwidth_hz=dict(p.run.bandwidth_hz))
    measf, _ = _measured_features(run, p.spec.geometry.n_balls, float(np.mean(ch["cage_speed"])))
    missing = [c for c in p.cells if c not in measf.value]
    if missing:
        raise ValueError(f"null replicate of {p.label} lacks cells {missing[:3]}")
    return dataclasses.replace(p, meas=_vector(measf, p.cells), sig_meas=np.array([measf.sigma[c] for c in p.cells]),
                               meas_features=measf)


def replicate_set(points: list[PointData], k: int, cache_dir=None, roll_off: bool = True, progress=None,
                  n: int | None = None):
    """Null replicate ``k`` of every point: the nominal model with the replicate's form-tolerance
    draw (one bearing, the same draw at every point), its sensor nuisances and white noise of
    each recording's stated noise_rms, as :class:`PointData` copies of ``points``; None when
    an engine run stops. Seeded by ``k``: the engine runs are cached. ``n``: the number of
    replicates, for the progress message only."""
    from .simcache import STARTUP, simulate_channels

    settings = null_settings()
    rng = np.random.default_rng([NULL_SEED, k, 1])
    nuis = {"gain": {ch: 1.0 + NULL_GAIN_SD * rng.standard_normal() for ch in GAIN_CHANNELS},
            "offset": {ch: NULL_OFFSET_SD * rng.standard_normal() for ch in ("cage_y", "cage_z")},
            "runout": rng.uniform(*NULL_RUNOUT), "runout_phase": rng.uniform(0.0, 2 * math.pi),
            "fc": float(np.exp(rng.uniform(*np.log(NULL_ROLL_OFF_HZ)))) if roll_off else 1e12}
    reps = []
    for p in points:
        if progress:
            progress(f"  null replicate {k + 1}{'' if n is None else f'/{n}'} at {p.label}")
        ch = simulate_channels(null_spec(p.spec, k), p.op, p.window, STARTUP, settings=settings, cache_dir=cache_dir)
        if ch["_status"] != "ok" or ch["t"].size != p.sim_channels["t"].size:
            return None
        reps.append(_replicate_point(p, ch, nuis, np.random.default_rng([NULL_SEED, k, 2 + len(reps)])))
    return reps


def null_replicates(points: list[PointData], eids, n: int = NULL_REPLICATES, cache_dir=None, progress=None,
                    roll_off: bool = True, keep: "HeldoutNull | None" = None) -> dict:
    """Detection statistic (:attr:`GroupTest.stat`) of every candidate in ``eids`` on ``n`` null
    replicates: {eid: array of n}.

    Each replicate draws one set of form tolerances and sensor nuisances (module constants)
    for all points, runs the engine at every point (cached: the draws are seeded, so the same
    operating points reuse the runs), calibrates on the training points like the real
    recording and runs :func:`group_test`. A replicate whose engine run stops is skipped.
    ``keep``: a :class:`HeldoutNull` of the same points, ``n`` and ``roll_off``, handed every
    replicate set built here, so that it does not build them again (22-25 s for a 6-point
    set); with the null read from the cache nothing is built and it builds them itself."""
    if keep is not None and (keep.points is not points or keep.n != n or keep.roll_off != roll_off):
        raise ValueError("null_replicates: keep must be a HeldoutNull of the same points, n and roll_off "
                         f"(got n={keep.n}, roll_off={keep.roll_off} for n={n}, roll_off={roll_off})")
    import hashlib
    import json
    from pathlib import Path

    from .catalogue import effect
    from .compare import calibrate
    from .simcache import default_cache_dir, engine_fingerprint

    # the null depends only on the points (spec, operating point, window, stated noise, role,
    # cells) and on this module's tolerances: cached beside the engine runs
    key_doc = {"points": [[p.spec.to_dict(), p.op.to_dict(), round(p.window, 9), sorted(p.run.noise_rms.items()),
                           sorted(p.run.channels), p.role, [str(c) for c in p.cells]] for p in points],
               "eids": list(eids), "n": n, "roll_off": roll_off, "engine": engine_fingerprint(), "v": 4,
               "stat": detection_statistic(),
               # each candidate's profile grid spans its bounds: a catalogue edit is a new null
               "bounds": [list(effect(e).bounds) for e in eids],
               "chaos": [CHAOS_RUNS, CHAOS_PERTURBATION, all(p.chaos_var is not None for p in points)],
               # the templates enter every replicate's test: a change of the catalogue's runs is a new null
               "templates": hashlib.sha1(b"".join(np.ascontiguousarray(r[1]).tobytes() + repr(r[0]).encode()
                                                  for p in points for e in eids
                                                  for r in p.templates.get(e, []))).hexdigest(),
               "tol": [NULL_SEED, NULL_CLEARANCE, NULL_TRACTION, NULL_STRIPS, NULL_STIFFNESS, NULL_GAIN_SD,
                       NULL_OFFSET_SD, NULL_RUNOUT, NULL_ROLL_OFF_HZ, GAIN_SD, ROLL_OFF_HZ, NULL_RTOL]}
    if any(p.run.bandwidth_hz for p in points):  # (not in the key of an unstated set: its stored nulls stay valid)
        key_doc["bandwidth_Hz"] = [sorted(p.run.bandwidth_hz.items()) for p in points]
    key = hashlib.sha1(json.dumps(key_doc, sort_keys=True, default=str).encode()).hexdigest()[:20]
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    f = cache / f"null-{key}.json"
    if f.exists():
        return {e: np.array(v) for e, v in json.loads(f.read_text()).items()}
    out = {e: [] for e in eids}
    for k in range(n):
        reps = replicate_set(points, k, cache_dir, roll_off, progress, n)
        if reps is None:
            continue
        cal = calibrate(reps)
        for g in group_test(reps, cal, eids, roll_off, shares=False):
            out[g.id].append(g.stat)
        if keep is not None:
            keep.add(reps, cal)
    cache.mkdir(parents=True, exist_ok=True)
    tmp = cache / f"null-{key}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps({e: [float(x) for x in v] for e, v in out.items()}))
    os.replace(tmp, f)
    return {e: np.array(v) for e, v in out.items()}


@dataclass
class NullModel:
    """Scaled chi^2 fitted by moments to the bootstrap null of one candidate: Delta ~ a chi^2_nu
    (Satterthwaite 1946); floored at the half-chi^2_1 moments (mean 0.5, variance 1.25)."""

    a: float
    nu: float
    n: int
    mean: float
    sd: float

    def sf(self, delta: float) -> float:
        return float(stats.chi2.sf(delta / self.a, self.nu))


def fit_null(samples: np.ndarray) -> NullModel:
    x = np.asarray(samples, float)
    m = max(float(np.mean(x)) if x.size else 0.0, 0.5)
    v = max(float(np.var(x, ddof=1)) if x.size > 1 else 0.0, 1.25)
    return NullModel(a=v / (2 * m), nu=2 * m * m / v, n=int(x.size), mean=m, sd=math.sqrt(v))


def signature_pvalues(tests: list, nulls: dict) -> dict:
    """eid -> (p, NullModel) of the observed detection statistic under the bootstrap null."""
    out = {}
    for g in tests:
        nm = fit_null(nulls[g.id])
        out[g.id] = (nm.sf(g.stat) if g.stat > 0 else 1.0, nm)
    return out


# --- held-out validation against the null -----------------------------------------------------
#
# A fit along a template lowers Q(r - T) on points it was not fitted on even without any
# effect, or raises it, by an amount that depends on the candidate and on theta: the rungs
# carry the nominal run's chaotic realisation with the other sign (the module doc), and
# subtracting a template that is not there costs its own norm. Measured on 9 of the
# benchmark's recordings, on the held-out points of the 24 null replicates at each
# candidate's fitted theta (before dividing by phi): means of -221 to +18, sd 1.7 to 87.
# "Held-out gain > 0" therefore passed or failed a fit by where zero fell in that spread:
# misalignment_1016, estimated at 3.98e-4 against a truth of 4e-4, failed at a gain of -7.1
# where the null's at that theta has a mean of -103 (sd 60, 1 replicate of 24 above -7.1).
# The held-out test compares the gain with the same gain on the null
# replicates' held-out points (their own calibration and overdispersion), the recordings
# of "model + noise + form error" that calibrate the route's p-value.
#
# The leave-one-point-out gain has the same spread and was judged by "> 0" until
# 2026-12-19: it is now compared the same way, with the replicates' gains at the recording's
# own fold estimates, each left-out training point scored at the estimate fitted without it
# (:meth:`HeldoutNull.loo_gains`). Measured on the 15 benchmark recordings (of three seed
# sets; no control among them) whose signature route had a candidate below its p threshold:
# the one case named wrongly, pocket_wear_7002 (gravity, LOO gain +1.3 that 3 of 24
# replicates reach, null p 0.16), becomes "unexplained"; the 9 named correctly stay named
# (LOO null p 0.04 in all); the 5 "unexplained" stay so. It costs about 0.5 s per candidate
# below the threshold (the replicates are already built for the held-out test).

#
# The level of both tests was 0.1 until 2026-12-24: a fit passed when at most one of the 24
# replicates reached its gain (p = 2/25 = 0.08). It is now 0.05: the fit must beat every
# replicate, on the held-out points and in leave-one-point-out (p = 1/25 = 0.04, the
# smallest these replicates can give). Measured on the three benchmark sets of 2026-12-24
# (standard, fresh seeds 13000, blind seeds 48000; 58 candidates below the p threshold): the
# named effect of every one of the 17 recordings named correctly by this route had both p
# at 0.04; the one recording named wrongly, cage_imbalance_48001 of the blind set (gas_drag,
# held-out gain +15.8 and leave-one-point-out gain -0.8, each reached by one replicate), had
# both at 0.08 and becomes "unexplained". One other candidate stops passing, land_damping in
# ball_diameter_variation_48013 (leave-one-point-out p 0.08), which was not named; that
# verdict stays. Chosen after seeing that case; the fresh blind set of seeds 49000, run once
# afterwards, is in benchmarks/DIAGNOSIS_RESULTS.md.
#
# The out-of-sample gain (since 2026-12-24, :attr:`.catalogue.Fit.loo_validates`). Every
# point scored by a fit that did not see it: the held-out points at the full estimate and
# each training point at its fold's estimate. A leave-one-point-out gain that some replicate
# reaches still validates when this total beats every replicate's total (p < 0.05) and the
# folds' gain alone beats the replicates' median (p < ``catalogue.LOO_MEDIAN_P`` = 0.5); the
# held-out test is unchanged. Four training points give noisy folds, and one of them may be
# the point that pins the effect (the cell route's rule of the same day). Measured on the 78
# effect and out-of-catalogue recordings of the nine benchmark sets whose signature route had
# a candidate below the p threshold, with every fit's folds and replicate gains recorded
# (``null_gains``), the verdicts of all other rules unchanged: six become named, all right
# (gas_drag_52012: held-out p 0.04, folds p 0.12, total p 0.04; gravity_1021, gravity_52042,
# pocket_wear_13003, _49003, _56002), no other verdict changes. The total alone (without the
# held-out test and the median) would also name four wrongly (cage_imbalance_48001 gas_drag,
# cage_imbalance_52000 land_damping, gravity_52041 cage_imbalance, outside_54023
# race_defect) and lose pocket_wear_52007 to gravity (folds p 0.60, total 0.04). Chosen
# after seeing these recordings; of the two fresh sets run once afterwards (seeds 58000 and
# 60000), the rule passed misalignment in misalignment_58016 (named, right) and three
# candidates that a right name led by Delta (gravity_60021, pocket_wear_60003).

HELDOUT_ALPHA = 0.05  #: level of the held-out and leave-one-point-out tests of a significant candidate (one-sided)
# the smallest bootstrap p, 1 / (1 + NULL_REPLICATES), must be able to pass
assert 1.0 / (1 + NULL_REPLICATES) < HELDOUT_ALPHA, "NULL_REPLICATES too few for HELDOUT_ALPHA"


class HeldoutNull:
    """Held-out gains of a fit on the null replicates: the replicates of :func:`replicate_set`
    at every point of ``points``, each calibrated on its training points like the recording;
    built on first use (or handed over by :func:`null_replicates`), shared by the candidates
    of one recording."""

    def __init__(self, points: list[PointData], n: int = NULL_REPLICATES, cache_dir=None, roll_off: bool = True):
        self.points, self.n, self.cache_dir, self.roll_off = points, n, cache_dir, roll_off
        self._sets = None

    def add(self, reps: list[PointData], cal: Calibration) -> None:
        """Keep replicate set ``reps`` calibrated as ``cal`` (replicates are added in order k)."""
        if self._sets is None:
            self._sets = []
        train = [q for q in reps if q.role == "train"]
        held = [q for q in reps if q.role == "heldout"]
        if held and train:
            self._sets.append((train, held, cal, _phi(train, cal, self.roll_off)))

    def _replicates(self) -> list:
        from .compare import calibrate

        if self._sets is None:
            self._sets = []
            for k in range(self.n):
                reps = replicate_set(self.points, k, self.cache_dir, self.roll_off)
                if reps is not None:
                    self.add(reps, calibrate(reps))
        return self._sets

    def gains(self, eid: str, theta: float, factors: dict | None = None) -> np.ndarray:
        """Held-out gain Q(r) - Q(r - T(theta)) over phi on each replicate (``factors``: as
        :func:`_template`, the recording's, for the same prediction)."""
        return np.array([point_gain(held, cal, eid, theta, self.roll_off, factors) / phi
                         for _, held, cal, phi in self._replicates()])

    def loo_gains(self, eid: str, thetas: list, factors: dict | None = None) -> np.ndarray:
        """Leave-one-point-out gain of each replicate at the recording's fold estimates:
        sum over training point i of Q(r_i) - Q(r_i - T(thetas[i])), over phi (``thetas`` in
        the order of the training points; ``factors`` as in :meth:`gains`)."""
        return np.array([sum(point_gain([q], cal, eid, th, self.roll_off, factors) for q, th in zip(train, thetas))
                         / phi for train, _, cal, phi in self._replicates()])


def heldout_pvalue(observed: float, null_gains: np.ndarray) -> float | None:
    """One-sided bootstrap p-value of a held-out gain: (1 + #{G_k >= G}) / (1 + n) over the
    null replicates' gains G_k (Davison & Hinkley 1997, Sec. 4.2); None without replicates."""
    g = np.asarray(null_gains, float)
    if g.size == 0:
        return None
    return float((1 + np.sum(g >= observed)) / (1 + g.size))


# --- the validation on the change the form members agree on ---------------------------------

#: test the leading detected candidate again on the change the form members agree on when no
#: candidate's fit validates on the nominal model's change (:func:`form_agreed_retest`)
FORM_AGREED_RETEST = True


def form_agreed_retest(points: list[PointData], cal: Calibration, f, phi: float, hnull: HeldoutNull,
                       cache_dir=None, workers: int | None = None):
    """The held-out and leave-one-point-out tests of the signature-route fit ``f`` run again
    with each cell's change multiplied by the form members' agreement on it
    (:func:`.formerror.agreement_factors` at f.theta: the 'after' prediction's factor), the
    same estimates (f.theta, the folds' thetas) and the same null replicates, which get the
    same prediction. Returns ``f`` with those figures, the nominal change's kept in
    ``nominal_validation``, or None when the members' runs cannot be made.

    Why: the nominal model's change at a point can hold a response of its own whirl regime
    that the form tolerances do not pin down (the form members disagree on it by as much as
    the change), and a held-out point where the truth's regime differs then loses by it
    while the effect is right. The 'after' prediction the report scores leaves such cells
    unchanged (:mod:`.formerror`); this tests that prediction. Measured on gravity_60020 of
    blind set 60000 (truth 9.81 m/s^2, fit 17.1): the held-out points lose 215.5 with the
    nominal change, 53.4 of it in the cage orbit's 2x at 15000 r/min / 1200 N, where the
    template predicts +7.4 noise levels and the residual is -3.8; of its 1146 changed cells
    the members agree on 38."""
    from .formerror import agreement_factors, form_member_points

    members = form_member_points(points, f.id, f.theta, cache_dir=cache_dir, workers=workers)
    fac = agreement_factors(points, f.id, members)
    if fac is None:
        return None
    factors = {lab: x for lab, (x, _) in fac.items()}
    train = [p for p in points if p.role == "train"]
    held = [p for p in points if p.role == "heldout"]
    if len(f.loo_folds) != len(train) or any(d["left_out"] != p.label for d, p in zip(f.loo_folds, train)):
        raise ValueError(f"form_agreed_retest: the folds of {f.id} are not those of the training points")
    hg = point_gain(held, cal, f.id, f.theta, factors=factors) / phi
    nh = hnull.gains(f.id, f.theta, factors)
    folds = [dict(d, gain=float(point_gain([p], cal, f.id, d["theta"], factors=factors) / phi))
             for d, p in zip(f.loo_folds, train)]
    loo = sum(d["gain"] for d in folds)
    nl = hnull.loo_gains(f.id, [d["theta"] for d in folds], factors)
    before = {"heldout_gain": f.heldout_gain, "heldout_null_p": f.heldout_p, "loo_gain": f.loo_gain,
              "loo_null_p": f.loo_p, "out_of_sample_null_p": f.oos_p}
    return dataclasses.replace(f, heldout_gain=float(hg), heldout_p=heldout_pvalue(hg, nh), loo_gain=float(loo),
                               loo_p=heldout_pvalue(loo, nl), oos_p=heldout_pvalue(loo + hg, nl + nh),
                               loo_folds=folds, null_gains={"heldout": [float(x) for x in nh],
                                                            "loo": [float(x) for x in nl]},
                               nominal_validation=before)


def _retest_text(f) -> str:
    """How a fit validated on the form members' agreed change did on the nominal change."""
    n = f.nominal_validation
    if n is None:
        return ""
    p = (lambda x: "" if x is None else f" (null p {x:.2g})")
    return (f"; validated on the change the form members agree on (with the nominal model's whole change: held-out "
            f"gain {n['heldout_gain']:.1f}{p(n['heldout_null_p'])}, leave-one-point-out gain {n['loo_gain']:.1f}"
            f"{p(n['loo_null_p'])})")


# --- the signature route of the verdict -------------------------------------------------------

#: cells reported as "located" for a signature verdict (largest shares of Delta)
SIGNATURE_CELLS = 8


def signature_route(points: list[PointData], cal: Calibration, cache_dir=None, progress=None,
                    workers: int | None = None):
    """Whole-signature test of every catalogue candidate, for a recording in which no cell is
    significant on its own (the verdict was "none").

    A candidate passes when the bootstrap-calibrated p of its detection statistic (the shape
    statistic, module doc) < ALPHA / (number of candidates) (Bonferroni), its fitted theta
    improves the held-out points (GLS chi^2) more than it improves the null replicates'
    held-out points (bootstrap p < ``HELDOUT_ALPHA``) and the leave-one-training-point-out
    fits improve the left-out points more than the same fold estimates improve the null
    replicates' (the same level). Of the passing candidates the
    one of largest Delta chi^2 is named when it leads the next by ``catalogue.STRONG_BIC``
    and no detected candidate that fails the validation fits better by as much
    (:func:`.catalogue.outfitting`), else they are ambiguous: the p-value detects, the
    information criterion selects (until
    2026-12-23 the smallest p was named when it led by a decade; p-values far below the
    threshold are extrapolations of each candidate's own fitted null and ranked
    ball_diameter_variation_1013 of the standard set, Delta 338, behind thermal_contraction,
    Delta 174). A candidate below the p threshold whose fits do not validate still locates a
    mismatch: with no candidate passing, the verdict is then "unexplained". Returns ``(verdict, located, info)``: a
    :class:`.catalogue.Verdict` "named" / "ambiguous" / "unexplained" / "none" whose fits
    are this route's (``route`` "signature"), the located cells (largest shares of Delta of
    the named or tied candidates, or of the significant ones) and a dict for the report."""
    from .catalogue import (EFFECT_IDS, STRONG_BIC, Fit, Verdict, _separating, compute_templates, effect,
                            jackknife_widen, ladder_jobs, outfitting, profile_interval, tied_with)

    say = progress or (lambda m: None)
    eids = list(EFFECT_IDS)
    if workers and workers > 1:
        from .simcache import prefetch

        jobs = ladder_jobs(points, eids)
        ns = null_settings()
        for p in points:
            jobs += [(null_spec(p.spec, k), p.op, p.window, ns) for k in range(NULL_REPLICATES)]
            jobs += [(s, p.op, p.window) for s in chaos_specs(p)]
        say(f"signature route: candidate templates and null replicates on {workers} processes")
        prefetch(jobs, cache_dir, workers)
    for eid in eids:
        compute_templates(points, eid, cache_dir=cache_dir)
    say("signature route: chaos re-runs of the nominal model")
    ensure_chaos(points, cache_dir=cache_dir)
    tests = group_test(points, cal, eids)
    say(f"signature route: {NULL_REPLICATES} null replicates")
    hnull = HeldoutNull(points, cache_dir=cache_dir)
    nulls = null_replicates(points, eids, cache_dir=cache_dir, keep=hnull)
    pv = signature_pvalues(tests, nulls)
    thr = ALPHA / len(eids)
    train = [p for p in points if p.role == "train"]
    held = [p for p in points if p.role == "heldout"]
    fits = []
    for g in tests:
        pval, nm = pv[g.id]
        # profile interval in the null's dispersion: Q <= Qmin + 2.71 a (quasi-likelihood)
        interval = profile_interval(g.grid, g.q, g.q.min() + 2.71 * nm.a)
        hg = point_gain(held, cal, g.id, g.theta) / g.phi
        hp = None
        loo = 0.0
        lp = op = None
        folds, null_gains = [], {}
        if pval < thr and held:
            say(f"signature route: held-out test of {g.id} on the null replicates")
            null_gains["heldout"] = hnull.gains(g.id, g.theta)
            hp = heldout_pvalue(hg, null_gains["heldout"])
        if pval < thr and len(train) >= 2:
            th_loo = []
            for p_out in train:
                g2 = group_test([q for q in train if q is not p_out], cal, [g.id], shares=False)[0]
                th_loo.append(g2.theta)
                gain = point_gain([p_out], cal, g.id, g2.theta) / g.phi
                loo += gain
                folds.append({"left_out": p_out.label, "theta": float(g2.theta), "gain": float(gain)})
            # as the cell route: the profile interval widened by the jackknife spread
            interval = jackknife_widen(interval, g.theta, th_loo, effect(g.id).bounds)
            if held:
                null_gains["loo"] = hnull.loo_gains(g.id, th_loo)
                lp = heldout_pvalue(loo, null_gains["loo"])
                if "heldout" in null_gains:
                    op = heldout_pvalue(loo + hg, null_gains["loo"] + null_gains["heldout"])
        f = Fit(g.id, g.theta, interval, float(g.q.min()), float(g.q[g.grid == 0.0][0]), g.n, float(g.delta),
                float(loo), float(hg), [], 0.0, float(nm.a), route="signature", signature_p=float(pval),
                signature_threshold=thr, heldout_p=hp, heldout_threshold=HELDOUT_ALPHA, loo_p=lp, oos_p=op,
                loo_folds=folds, null_gains={k: [float(x) for x in v] for k, v in null_gains.items()})
        fits.append(f)
    fits.sort(key=lambda f: f.signature_p)
    passing = [f for f in fits if f.passes]
    significant = [f for f in fits if f.signature_p < thr]
    retest = None
    if not passing and significant and held and len(train) >= 2 and FORM_AGREED_RETEST:
        # the leading detected candidate (largest Delta) tested again on the change the form
        # members agree on (form_agreed_retest)
        b = max(significant, key=lambda f: f.delta_bic)
        say(f"signature route: {b.id} tested again on the change the form members agree on")
        retest = form_agreed_retest(points, cal, b, next(t for t in tests if t.id == b.id).phi, hnull,
                                    cache_dir=cache_dir, workers=workers)
        if retest is not None and retest.passes:
            fits[fits.index(b)] = retest
            passing = [retest]
    info = {"replicates": int(min(len(v) for v in nulls.values())), "threshold_p": thr,
            "statistic": detection_statistic(),
            "null": {e: {"mean": fit_null(v).mean, "sd": fit_null(v).sd} for e, v in nulls.items()},
            "p": {f.id: f.signature_p for f in fits},
            # the shape statistic of each candidate, the rung theta of its maximum and the
            # amplitude there relative to the nominal model's (1: as the model predicts)
            "shape": {g.id: {"statistic": g.shape, "theta": g.theta_shape, "amplitude": g.scale}
                      for g in tests if g.shape is not None}}

    def cells_of(sel, detected=False):
        """The located cells: the largest shares of each selected candidate's Delta (a named or
        tied fit: where it explains the residual) or, ``detected``, of its detection statistic
        (a significant candidate whose fit does not validate: where it was detected)."""
        out = []
        for f in sel:
            g = next(t for t in tests if t.id == f.id)
            w = g.contrib_shape if detected and DETECT_BY_SHAPE and g.contrib_shape is not None else g.contrib
            if w is None:
                continue
            for i in np.argsort(-w)[:SIGNATURE_CELLS]:
                lab, c = g.cells[i]
                out.append({"channel": c[0], "frame": c[1], "order": c[2], "operating_point": lab,
                            "role": "train", "p": f.signature_p, "via": f"signature of {f.id}",
                            "share_of_delta": float(w[i] / max(np.sum(w), 1e-300))})
        return out

    if not passing:
        if significant:
            # the null "model + noise + form error" is rejected along these directions, but
            # no fit along them carries to the points it was not fitted on: a mismatch is
            # located and the catalogue does not explain it
            why = ("signature route: the recording departs from the nominal model along "
                   + ", ".join(f"{f.id} ({info['statistic']} p {f.signature_p:.2g} < {thr:.2g})" for f in significant)
                   + f", but no fit along {'it' if len(significant) == 1 else 'them'} validates ("
                   + "; ".join(f"{f.id}: held-out gain {f.heldout_gain:.1f}{_hp(f)}, leave-one-point-out "
                               f"gain {f.loo_gain:.1f}{_loo_text(f)}" for f in significant) + ")")
            if retest is not None:
                why += (f"; {retest.id} tested again on the change the form members agree on: held-out gain "
                        f"{retest.heldout_gain:.1f}{_hp(retest)}, leave-one-point-out gain {retest.loo_gain:.1f}"
                        f"{_loo_text(retest)}")
            if not held:
                why += "; with fewer than 4 operating points no point is held out"
            return Verdict("unexplained", None, fits, why), cells_of(significant, detected=True), dict(info, reason=why)
        b = fits[0]
        why = (f"signature route: no candidate passes (best {b.id}: {info['statistic']} p {b.signature_p:.2g} against "
               f"{thr:.2g}, held-out gain {b.heldout_gain:.1f}, leave-one-point-out gain {b.loo_gain:.1f})")
        if not held:
            why += "; with fewer than 4 operating points no point is held out, and this route names nothing"
        return Verdict("none", None, fits, why), [], dict(info, reason=why)
    # detected by the calibrated p, selected by the information criterion: every candidate has
    # one parameter, so the order of Delta chi^2 (``delta_bic`` of these fits) is that of BIC
    passing.sort(key=lambda f: f.delta_bic, reverse=True)
    best = passing[0]
    tied = tied_with(best, passing)
    rivals = outfitting(best, fits)
    located = cells_of([best] + tied + rivals)
    why = (f"signature route (no single cell significant): {best.id} {info['statistic']} p {best.signature_p:.2g} "
           f"< {thr:.2g} (bootstrap null of {info['replicates']} replicates), Delta chi^2 {best.delta_bic:.1f}, "
           f"held-out gain {best.heldout_gain:.1f}{_hp(best)}, leave-one-point-out gain "
           f"{best.loo_gain:.1f}{_loo_text(best)}{_retest_text(best)}")
    if len(passing) > 1 and not tied:
        nxt = passing[1]
        why += f"; next passing {nxt.id}: Delta chi^2 {nxt.delta_bic:.1f} (p {nxt.signature_p:.2g})"
    if tied:
        why += (f"; tied within Delta chi^2 {STRONG_BIC:g}: "
                + ", ".join(f"{t.id} Delta chi^2 {t.delta_bic:.1f} (p {t.signature_p:.2g})" for t in tied))
    if rivals:
        why += "; " + "; ".join(f"{r.id} fits better by Delta chi^2 {r.delta_bic - best.delta_bic:.1f} (>= {STRONG_BIC:g}; "
                                f"{info['statistic']} p {r.signature_p:.2g}) and does not validate (held-out gain "
                                f"{r.heldout_gain:.1f}{_hp(r)}, leave-one-point-out gain {r.loo_gain:.1f}{_loo_text(r)})"
                                for r in rivals)
    info = dict(info, reason=why, tied=[best.id] + [t.id for t in tied + rivals])
    if tied or rivals:
        return (Verdict("ambiguous", None, fits, why, info["tied"],
                        _separating(points, cal, best, (tied + rivals)[0])), located, info)
    return Verdict("named", best.id, fits, why), located, info


def _loo_text(f) -> str:
    """The leave-one-point-out test's figures for the reason: its null p and, where it did not
    beat every replicate, that of the out-of-sample gain (Fit.loo_validates)."""
    out = _hp(f, "loo_p")
    if f.loo_p is not None and f.loo_p >= f.heldout_threshold and f.oos_p is not None:
        from .catalogue import LOO_MEDIAN_P

        ok = f.oos_p < f.heldout_threshold
        out += (f"; out-of-sample gain (with the held-out points) {f.loo_gain + f.heldout_gain:.1f} (null p "
                f"{f.oos_p:.2g} {'<' if ok else '>='} {f.heldout_threshold:g}"
                + (f", the folds' p {'<' if f.loo_p < LOO_MEDIAN_P else '>='} {LOO_MEDIAN_P:g})" if ok else ")"))
    return out


def _hp(f, which: str = "heldout_p") -> str:
    """' (null p 0.04 < 0.05)' for a fit's held-out (``which`` "heldout_p") or leave-one-point-out
    ("loo_p") test against the null replicates, '' when it was not run."""
    p = getattr(f, which)
    if p is None:
        return ""
    return f" (null p {p:.2g} {'<' if p < f.heldout_threshold else '>='} {f.heldout_threshold:g})"
