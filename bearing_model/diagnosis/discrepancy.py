"""Unexplained systematic residual: a fitted correction term, not a named effect.

When no catalogue candidate explains the located cells, each located cell's residual is
concentrated first (the synchronously averaged order amplitude of the cell, i.e. the
debiased measured amplitude minus the calibrated nominal prediction at each operating
point; diagnosis.md: "concentrate the signature first, then regress") and then regressed on
a small physics-shaped library of the operating conditions (diagnosis.md: avoid collinear
trigonometric polynomial libraries):

    Delta(op) = xi_0 + xi_1 (w_c / w_ref) + xi_2 (w_c / w_ref)^2 + xi_3 (F_a / F_ref)

(w_c the measured mean cage speed; w_ref = 600 rad/s, F_ref = 1000 N): a constant (sensor- or
geometry-like), a linear and a quadratic speed term (damping-like, inertial / m e w^2-like)
and a load term (stiffness-like).

Sparse regression by best-subset selection with leave-one-point-out cross-validation
(Hastie, Tibshirani & Friedman, *Elements of Statistical Learning*, 2nd ed., 3.3.1 and
7.10): every support of at most ``n_train - 2`` library terms, the empty one included, is
fitted by least squares weighted by the cell's noise (1 / (sigma_meas^2 + sigma_form^2) at
each point), and the support whose fits without each training point predict that point best
is kept. With four training points and four terms a full fit interpolates them exactly and
says nothing about any other point (measured on the benchmark's out-of-catalogue cases: the
held-out NRMSE of the located cells of outside_1022 went from 0.89 to 1.74 with the
interpolating fit, and to 1.17 with the cross-validated one); the cross-validated support
keeps a term only where it predicts a training point it was not fitted on, and leaves the
cell uncorrected (the empty support) where nothing does. Four points are few for
cross-validation: on the benchmark's unexplained cases the correction still makes the held-out
located cells worse; it is reported, with its cross-validation errors, as a description of
the training residual, not as a validated model. pysindy is not used: it is not installed
here and the library has four columns, so the L0 problem that its thresholded solvers
approximate is solved exactly. The result is reported as a *fitted term*, clearly labelled
as not a named physical effect.
"""
from __future__ import annotations

from itertools import combinations

import numpy as np

from .compare import Calibration, PointData, calibrated_cells, predict, residual

__all__ = ["best_subset_loo", "fit_discrepancy", "LIBRARY"]

LIBRARY = ("1", "w_c/w_ref", "(w_c/w_ref)^2", "F_a/F_ref")
W_REF = 600.0  #: [rad/s]
F_REF = 1000.0  #: [N]


def _wls(X: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    sw = np.sqrt(w)
    return np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]


def best_subset_loo(X: np.ndarray, y: np.ndarray, w: np.ndarray | None = None,
                    max_terms: int | None = None) -> tuple[np.ndarray, float, float]:
    """Sparse coefficients xi (zeros off the support) of y ~ X xi, the support chosen by
    weighted leave-one-out prediction error among all supports of at most ``max_terms``
    columns (default ``len(y) - 2``), the empty one included; ties go to the smaller support.

    Returns ``(xi, loo, loo_empty)``: the coefficients fitted on all rows, the chosen
    support's leave-one-out error sum w_i (y_i - yhat_-i)^2 and that of no correction,
    sum w_i y_i^2."""
    X, y = np.asarray(X, float), np.asarray(y, float)
    n, m = X.shape
    w = np.ones(n) if w is None else np.asarray(w, float)
    kmax = max(0, min(m, n - 2 if max_terms is None else max_terms, n - 1))
    empty = float(np.sum(w * y * y))
    best, best_sup = empty, ()
    for k in range(1, kmax + 1):
        for sup in combinations(range(m), k):
            cols = list(sup)
            err = 0.0
            for i in range(n):
                keep = np.arange(n) != i
                xi = _wls(X[keep][:, cols], y[keep], w[keep])
                err += w[i] * (y[i] - X[i, cols] @ xi) ** 2
            if err < best * (1.0 - 1e-9):
                best, best_sup = float(err), sup
    xi = np.zeros(m)
    if best_sup:
        xi[list(best_sup)] = _wls(X[:, list(best_sup)], y, w)
    return xi, best, empty


def _row(p: PointData) -> np.ndarray:
    wc = p.meas_features.meta["cage_speed_mean"] / W_REF
    return np.array([1.0, wc, wc * wc, p.op.axial_load / F_REF])


def fit_discrepancy(points: list[PointData], cal: Calibration, cells: list, max_cells: int = 12) -> dict:
    """Fit a correction to every located cell of ``cells`` ((channel, frame, order), strongest
    first; at most ``max_cells``).

    Returns a dict with ``label`` ("fitted correction term, not a named physical effect"),
    ``solver``, ``library``, ``terms`` (per cell: coefficients and a readable expression) and
    ``extra`` (label -> complex cell change, to show the fit before/after)."""
    from .locate import cell_name

    train = [p for p in points if p.role == "train"]
    cells = list(dict.fromkeys(tuple(c) for c in cells))[:max_cells]
    extra = {p.label: np.zeros(len(p.cells), complex) for p in points}
    terms = []
    # the debiased residual of every training point's cells against the calibrated nominal
    resid = {p.label: residual(p, predict(p, cal))[0] for p in train}
    base = {p.label: calibrated_cells(p, cal) for p in points}
    for cell in cells:
        X, y, w = [], [], []
        for p in train:
            if cell not in p.cells:
                continue
            i = p.index(cell)
            X.append(_row(p))
            y.append(resid[p.label][i])
            w.append(1.0 / max(p.sig_meas[i] ** 2 + p.sig_form[i] ** 2, 1e-300))
        if len(y) < 3:
            continue
        xi, loo, loo0 = best_subset_loo(np.array(X), np.array(y), np.array(w))
        expr = " + ".join(f"{c:.3g}*{n}" for c, n in zip(xi, LIBRARY) if c != 0.0) or "0"
        terms.append({"cell": cell_name(cell), "coefficients": dict(zip(LIBRARY, map(float, xi))),
                      "expression": f"Delta|{cell_name(cell)}| = {expr}",
                      "loo_weighted_sse": loo, "loo_weighted_sse_uncorrected": loo0})
        if not np.any(xi):
            continue
        for p in points:
            if cell not in p.cells:
                continue
            i = p.index(cell)
            d = float(_row(p) @ xi)
            c = base[p.label][i]
            if p.is_order[i]:
                extra[p.label][i] = c * (d / abs(c)) if abs(c) > 0 else d
            else:
                extra[p.label][i] = d
    return {"label": "fitted correction term, not a named physical effect",
            "solver": "best-subset regression, support by leave-one-point-out cross-validation (own "
                      "implementation; pysindy not installed)", "library": list(LIBRARY),
            "reference": {"w_ref_rad_s": W_REF, "F_ref_N": F_REF}, "terms": terms, "extra": extra}
