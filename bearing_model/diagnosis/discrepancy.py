"""Unexplained systematic residual: a fitted correction term, not a named effect.

When no catalogue candidate explains the located cells, each located cell's residual is
concentrated first (the synchronously averaged order amplitude of the cell, i.e. the
debiased measured amplitude minus the calibrated nominal prediction at each operating
point, divided by the channel's calibrated sensor gain; diagnosis.md: "concentrate the
signature first, then regress") and then regressed on a small physics-shaped library of the
operating conditions (diagnosis.md: avoid collinear trigonometric polynomial libraries):

    g(op) in {1, w_c / w_ref, (w_c / w_ref)^2, F_a / F_ref}

(w_c the measured mean cage speed; w_ref = 600 rad/s, F_ref = 1000 N): a constant (sensor- or
geometry-like), a linear and a quadratic speed term (damping-like, inertial / m e w^2-like)
and a load term (stiffness-like), each in two forms: *relative*, Delta = xi |c_nom(op)| g(op),
in proportion to the cell's calibrated nominal amplitude c_nom at that point (the nominal
model's own vibration level in that cell, which grows with speed), and *absolute*,
Delta = xi g(op) (a new excitation). The relative form is the default (measured below); the
absolute one is an option (``forms``).

One scaling law for all located cells: an effect left out of the model has one scaling law
across its signature cells (as every catalogue effect has), so the support, the library
terms used, is shared by the cells and each cell keeps its own coefficient (group
best-subset selection). The support is the one, among the empty one and those of at most
max(1, n_train - 3) terms (one term with three or four training points, the benchmark's
four among them; more only where every leave-one-out fit keeps two degrees of freedom),
whose fits without each training point predict
that point best, summed over the cells with noise weights 1 / var (the residual variance of
:func:`.compare.residual`: measurement noise and model-form allowance); ties go to the
smaller support (Hastie, Tibshirani & Friedman, *Elements of Statistical Learning*, 2nd ed.,
3.3.1 and 7.10).

Measured (2026-12-20) on the benchmark's out-of-catalogue effect (outer-raceway waviness of
order 2 Z + 3), the held-out located NRMSE gain of the correction, on three groups of cases
answered "unexplained": the 7 of the four seed sets (outside_1022 ... 9022) and 11 of 12
fresh seeds (outside_20000 ... 20011), both seen while choosing among the variants, then 12
of 12 further fresh seeds (outside_30000 ... 30011), run once the default was fixed:

| correction | median gain (18 seen / 12 blind) | >= 30 %, no channel > 5 % worse | held-out worse | a channel > 5 % worse |
|---|---|---|---|---|
| each cell its own support of <= 2 absolute terms (until 2026-12-20) | -0.13 / -0.12 | 0 / 0 | 15 / 11 | 14 / 8 |
| one shared term, absolute form | 0.01 / -0.09 | 3 / 0 | 9 / 7 | 12 / 6 |
| one shared term, both forms | 0.17 / - | 4 / - | 7 / - | 6 / - |
| one shared term, relative form (default) | 0.29 / 0.20 | 8 / 5 | 4 / 0 | 2 / 0 |

The shared absolute term chosen is (w_c/w_ref)^2 and carries worst; the relative one is
|c_nom| F_a/F_ref in 24 of the 30. In these cells c_nom is small: the smallest ratio over
the points of |c_nom| to the cell's model-form allowance is 0.04-1.2, so the relative
regressor carries the nominal's vibration level and its trend with speed, with that much
scatter. (A level averaged over the form members in place of |c_nom| did worse: median 0.13
/ 0.16, 2 / 2 reaching 30 %.) On the 7 catalogue-effect cases of the four sets answered
"unexplained" the default leaves 6 uncorrected (empty support) and changes none for the
worse; the per-cell fits had made 2 worse, 3 with a channel more than 5 % worse, and
improved gas_drag_1007 by 65 %.

Per-cell opt-out (2026-12-24). The shared support is chosen on the sum over the cells; a
cell whose own leave-one-point-out error on it is not below its error without correction
(the per-cell figures the report already listed) is then left uncorrected, the support
staying as chosen. Measured on the cases of the out-of-catalogue effect answered
"unexplained" with a non-empty support (the held-out located NRMSE gain, without -> with):
seen while building it, outside_1023 0.15 -> 0.12, outside_13022 0.09 -> 0.09 (no cell opted
out), outside_13023 -1.93 -> 0.21 (its friction channel had been 22 % worse on the held-out
points), and at 3 um outside_41002 0.01 -> -0.02 and outside_41003 0.18 -> 0.16; blind, 8
fresh seeds 42000-42007 at 0.6 um (5 with a support; 42006 empty, 42001 and 42002 answered
"none"): 42000 0.03 -> 0.17, 42003 -0.21 -> 0.08, 42004 0.29 -> 0.26, 42005 -0.76 -> -0.76
(no cell opted out; friction 15 % worse), 42007 0.32 -> 0.22. Over these 10: median 0.06 ->
0.14, held-out points worse 3 -> 2, a channel more than 5 % worse 3 -> 2 (41002 and 42005,
their own cross-validation keeps the cells that carry worst), at least 30 % with no channel
5 % worse 1 -> 0 (42007). The cases with an empty support are unchanged.

No extrapolation (2026-12-24). At a point where a library term's value (|c_nom| g(op), or
g(op)) lies outside the range of the cell's training points, it is clipped to that range:
the correction is not carried beyond the data it was fitted on (the training points are
inside by definition, so only the held-out points change). Seen: 12 fresh seeds 43000-43011,
where the held-out located gain of three cases was -109 %, -135 % and -214 % with the
opt-out, friction the worst channel in each (15-36 % worse). The opt-out and the clipping
were then run blind on 12 more fresh seeds (44000-44011, all answered "unexplained", 10 with
a support; without -> opt-out -> both): median -0.85 -> 0.09 -> 0.09, held-out points worse
6 -> 3 -> 3, a channel more than 5 % worse 6 -> 3 -> 3; in those three the worst channel
(friction) goes from 56, 49 and 32 % worse with the opt-out to 27, 26 and 17 % with both,
the worst case's gain from -7.1 to -4.7. Over all 32 cases with a support (seen and blind):
median 0.02 -> 0.10 -> 0.11, worse 15 -> 8 -> 7; the clipping changed 10 of them, none for
the worse. In all 7 that stay worse friction is the worst channel and
friction_torque|cage|21x is among the corrected cells: cross-validation on four training
points keeps its term, and the held-out points show that it does not carry.

A support chosen per cell on four points is chosen by the noise. Four points are still few:
the result is reported, with its cross-validation errors, as a description of the training
residual that the held-out rows of the NRMSE table test, not as a validated model. pysindy
is not used: it is not installed here and the library is small, so the L0 problem that its
thresholded solvers approximate is solved exactly. The result is reported as a *fitted
term*, clearly labelled as not a named physical effect.
"""
from __future__ import annotations

from itertools import combinations

import numpy as np

from .compare import Calibration, PointData, calibrated_cells, cell_gains, predict, residual

__all__ = ["applied_change", "best_subset_loo", "shared_support_loo", "fit_discrepancy", "LIBRARY"]

#: the library's scaling laws; the relative form multiplies each by the cell's |c_nom|
TERMS = ("1", "w_c/w_ref", "(w_c/w_ref)^2", "F_a/F_ref")
FORMS = ("absolute", "relative")
LIBRARY = TERMS + tuple("|c_nom|" if t == "1" else f"|c_nom|*{t}" for t in TERMS)
W_REF = 600.0  #: [rad/s]
#: a located cell whose own leave-one-point-out error on the shared support is not below its
#: error without correction is left uncorrected (module doc)
CELL_OPT_OUT = True
#: the library's values at a point outside the training points' range are clipped to it
#: (module doc)
CLIP_TO_TRAINING = True
F_REF = 1000.0  #: [N]


def _wls(X: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    sw = np.sqrt(w)
    return np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]


def _loo_error(X: np.ndarray, y: np.ndarray, w: np.ndarray, cols: list) -> float:
    """sum_i w_i (y_i - yhat_-i)^2, yhat_-i fitted on the columns ``cols`` without row i."""
    if not cols:
        return float(np.sum(w * y * y))
    n = len(y)
    err = 0.0
    for i in range(n):
        keep = np.arange(n) != i
        xi = _wls(X[keep][:, cols], y[keep], w[keep])
        err += w[i] * (y[i] - X[i, cols] @ xi) ** 2
    return float(err)


def shared_support_loo(blocks: list, max_terms: int, opt_out: bool = False) -> tuple[tuple, list, float, float]:
    """Group best-subset regression: one support (set of columns) shared by every block
    ``(X, y, w)`` of ``blocks`` (same columns), each block its own coefficients.

    Among the empty support and all supports of at most ``max_terms`` columns, the one with
    the least summed weighted leave-one-row-out error; ties go to the smaller support.
    With ``opt_out``, a block whose own leave-one-row-out error on that support is not below
    its error without correction keeps no coefficients (the support is chosen as without).
    Returns ``(support, xis, loo, loo_empty)``: the support, every block's coefficients
    fitted on all its rows (zeros off the support and for a block opted out), the summed
    leave-one-out error of the blocks as corrected (an opted-out block counts its sum w y^2)
    and that of no correction, sum w y^2."""
    m = blocks[0][0].shape[1] if blocks else 0
    empty = float(sum(np.sum(w * y * y) for _, y, w in blocks))
    best, best_sup, best_own = empty, (), []
    kmax = max(0, min(m, max_terms, *(len(y) - 1 for _, y, _ in blocks))) if blocks else 0
    for k in range(1, kmax + 1):
        for sup in combinations(range(m), k):
            own = [_loo_error(X, y, w, list(sup)) for X, y, w in blocks]
            err = sum(own)
            if err < best * (1.0 - 1e-9):
                best, best_sup, best_own = float(err), sup, own
    xis = []
    for b, (X, y, w) in enumerate(blocks):
        xi = np.zeros(m)
        if best_sup and opt_out:
            own, none = best_own[b], float(np.sum(w * y * y))
            if not own < none:
                best += none - own
                xis.append(xi)
                continue
        if best_sup:
            xi[list(best_sup)] = _wls(X[:, list(best_sup)], y, w)
        xis.append(xi)
    return best_sup, xis, best, empty


def best_subset_loo(X: np.ndarray, y: np.ndarray, w: np.ndarray | None = None,
                    max_terms: int | None = None) -> tuple[np.ndarray, float, float]:
    """Sparse coefficients xi (zeros off the support) of y ~ X xi, the support chosen by
    weighted leave-one-out prediction error among all supports of at most ``max_terms``
    columns (default ``len(y) - 2``), the empty one included; ties go to the smaller support.
    (:func:`shared_support_loo` with one block.)

    Returns ``(xi, loo, loo_empty)``: the coefficients fitted on all rows, the chosen
    support's leave-one-out error sum w_i (y_i - yhat_-i)^2 and that of no correction,
    sum w_i y_i^2."""
    X, y = np.asarray(X, float), np.asarray(y, float)
    w = np.ones(len(y)) if w is None else np.asarray(w, float)
    _, xis, loo, empty = shared_support_loo([(X, y, w)], len(y) - 2 if max_terms is None else max_terms)
    return xis[0], loo, empty


def applied_change(row: np.ndarray, train_rows: np.ndarray, xi: np.ndarray) -> tuple[float, bool]:
    """``(change, held)``: the correction ``row @ xi`` at a point whose library row is ``row``,
    each term clipped to its range over the cell's training rows ``train_rows`` (with
    ``CLIP_TO_TRAINING``; module doc), so that the correction is not extrapolated beyond the
    points it was fitted on; ``held``: a term of the correction (``xi`` != 0) was clipped."""
    held = False
    if CLIP_TO_TRAINING and len(train_rows):
        clipped = np.clip(row, np.min(train_rows, axis=0), np.max(train_rows, axis=0))
        held = bool(np.any((clipped != row) & (xi != 0.0)))
        row = clipped
    return float(row @ xi), held


def _terms(p: PointData) -> np.ndarray:
    wc = p.meas_features.meta["cage_speed_mean"] / W_REF
    return np.array([1.0, wc, wc * wc, p.op.axial_load / F_REF])


def _row(p: PointData, c_nom: complex) -> np.ndarray:
    """Library row of one cell at one point: the absolute terms, then the relative ones."""
    g = _terms(p)
    return np.concatenate([g, abs(c_nom) * g])


def fit_discrepancy(points: list[PointData], cal: Calibration, cells: list, max_cells: int = 12,
                    forms: tuple = ("relative",)) -> dict:
    """Fit a correction to every located cell of ``cells`` ((channel, frame, order), strongest
    first; at most ``max_cells``), with one support shared by the cells (module doc), from the
    library's ``forms`` ("relative", "absolute" or both; the relative one by default, module doc).

    Returns a dict with ``label`` ("fitted correction term, not a named physical effect"),
    ``solver``, ``library``, ``support`` (the shared terms), ``loo_weighted_sse`` and
    ``loo_weighted_sse_uncorrected`` (summed over the cells), ``terms`` (per cell:
    coefficients and a readable expression) and ``extra`` (label -> complex cell change, to
    show the fit before/after)."""
    from .locate import cell_name

    train = [p for p in points if p.role == "train"]
    cells = list(dict.fromkeys(tuple(c) for c in cells))[:max_cells]
    extra = {p.label: np.zeros(len(p.cells), complex) for p in points}
    nominal = {p.label: calibrated_cells(p, cal) for p in points}
    gains = {p.label: cell_gains(p, cal) for p in points}
    # the debiased residual of every training point's cells against the calibrated nominal,
    # and its variance (measurement noise and model-form allowance), before the sensor gain
    resid = {p.label: residual(p, predict(p, cal)) for p in train}
    fitted, blocks = [], []
    for cell in cells:
        X, y, w = [], [], []
        for p in train:
            if cell not in p.cells:
                continue
            i = p.index(cell)
            g = gains[p.label][i]
            r, var = resid[p.label][0][i], resid[p.label][1][i]
            X.append(_row(p, nominal[p.label][i]))
            y.append(r / g)
            w.append(g * g / max(var, 1e-300))
        if len(y) >= 3:
            fitted.append(cell)
            blocks.append((np.array(X), np.array(y), np.array(w)))
    cols = [j for j in range(len(LIBRARY)) if FORMS[j // len(TERMS)] in forms]
    blocks = [(X[:, cols], y, w) for X, y, w in blocks]
    n_min = min((len(b[1]) for b in blocks), default=0)
    support, xis, loo, loo0 = (shared_support_loo(blocks, max(1, n_min - 3), opt_out=CELL_OPT_OUT) if blocks
                               else ((), [], 0.0, 0.0))
    terms = []
    lib = [LIBRARY[j] for j in cols]
    for cell, (X, y, w), xi_c in zip(fitted, blocks, xis):
        xi = np.zeros(len(LIBRARY))
        xi[cols] = xi_c
        expr = " + ".join(f"{c:.3g}*{n}" for c, n in zip(xi, LIBRARY) if c != 0.0) or "0"
        terms.append({"cell": cell_name(cell), "coefficients": dict(zip(LIBRARY, map(float, xi))),
                      "expression": f"Delta|{cell_name(cell)}| = {expr}",
                      "loo_weighted_sse": _loo_error(X, y, w, list(support)),
                      "loo_weighted_sse_uncorrected": float(np.sum(w * y * y)),
                      "corrected": bool(np.any(xi))})
        if not np.any(xi):
            continue
        rows = np.array([_row(p, nominal[p.label][p.index(cell)]) for p in train if cell in p.cells])
        for p in points:
            if cell not in p.cells:
                continue
            i = p.index(cell)
            c = nominal[p.label][i]
            d, held = applied_change(_row(p, c), rows, xi)
            if held:
                terms[-1].setdefault("held_at_training_range", []).append(p.label)
            if p.is_order[i]:
                d = max(d, -abs(c))  # an amplitude is not negative
                extra[p.label][i] = c * (d / abs(c)) if abs(c) > 0 else d
            else:
                extra[p.label][i] = d
    return {"label": "fitted correction term, not a named physical effect",
            "solver": "group best-subset regression: one support shared by the located cells, chosen by "
                      "leave-one-point-out cross-validation (own implementation; pysindy not installed)",
            "library": lib, "support": [lib[j] for j in support],
            "loo_weighted_sse": loo, "loo_weighted_sse_uncorrected": loo0,
            "reference": {"w_ref_rad_s": W_REF, "F_ref_N": F_REF}, "terms": terms, "extra": extra}
