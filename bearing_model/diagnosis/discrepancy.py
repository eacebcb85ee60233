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
and a load term (stiffness-like). The solver is a sequentially thresholded least squares
(STLSQ, Brunton, Proctor & Kutz, PNAS 113:3932, 2016) written here; pysindy is not used
(it is not installed in this environment and the regression is 4 columns). Terms whose
normalised coefficient falls below ``THRESHOLD`` of the largest are removed and the fit is
repeated. The result is reported as a *fitted term*, clearly labelled as not a named
physical effect.
"""
from __future__ import annotations

import numpy as np

from .compare import Calibration, PointData, measured, predict

__all__ = ["stlsq", "fit_discrepancy", "LIBRARY"]

LIBRARY = ("1", "w_c/w_ref", "(w_c/w_ref)^2", "F_a/F_ref")
W_REF = 600.0  #: [rad/s]
F_REF = 1000.0  #: [N]
THRESHOLD = 0.1


def stlsq(theta: np.ndarray, y: np.ndarray, threshold: float = THRESHOLD, iters: int = 10) -> np.ndarray:
    """Sequentially thresholded least squares: min ||Theta xi - y|| with small |xi| set to 0.

    Columns are normalised to unit norm before thresholding (relative threshold on the
    normalised coefficients)."""
    nrm = np.linalg.norm(theta, axis=0)
    nrm[nrm == 0] = 1.0
    A = theta / nrm
    xi = np.linalg.lstsq(A, y, rcond=None)[0]
    for _ in range(iters):
        small = np.abs(xi) < threshold * np.max(np.abs(xi)) if np.any(xi) else np.ones_like(xi, bool)
        if small.all():
            return np.zeros_like(xi)
        xi[small] = 0.0
        big = ~small
        xi[big] = np.linalg.lstsq(A[:, big], y, rcond=None)[0]
    return xi / nrm


def _row(p: PointData) -> np.ndarray:
    wc = p.meas_features.meta["cage_speed_mean"] / W_REF
    return np.array([1.0, wc, wc * wc, p.op.axial_load / F_REF])


def fit_discrepancy(points: list[PointData], cal: Calibration, loc, max_cells: int = 12) -> dict:
    """Fit a correction to every located cell (at most ``max_cells``, strongest first).

    Returns a dict with ``label`` ("fitted correction term, not a named physical effect"),
    ``solver``, ``library``, ``terms`` (per cell: coefficients and a readable expression) and
    ``extra`` (label -> complex cell change, to show the fit before/after)."""
    from .locate import cell_name, summarize_cells

    train = [p for p in points if p.role == "train"]
    cells = [(d["channel"], d["frame"], d["order"]) for d in summarize_cells(loc, top=max_cells)]
    extra = {p.label: np.zeros(len(p.cells), complex) for p in points}
    terms = []
    for cell in cells:
        X, y = [], []
        for p in train:
            if cell not in p.cells:
                continue
            i = p.index(cell)
            m = measured(p)[i]
            if p.is_order[i]:
                m = np.sqrt(max(m * m - p.sig_meas[i] ** 2, 0.0))
            X.append(_row(p))
            y.append(m - predict(p, cal)[i])
        if len(y) < 2:
            continue
        X, y = np.array(X), np.array(y)
        xi = stlsq(X[:, :min(X.shape[1], len(y))], y) if len(y) < X.shape[1] else stlsq(X, y)
        xi = np.concatenate([xi, np.zeros(X.shape[1] - xi.size)])
        expr = " + ".join(f"{c:.3g}*{n}" for c, n in zip(xi, LIBRARY) if c != 0.0) or "0"
        terms.append({"cell": cell_name(cell), "coefficients": dict(zip(LIBRARY, map(float, xi))),
                      "expression": f"Delta|{cell_name(cell)}| = {expr}"})
        for p in points:
            if cell not in p.cells:
                continue
            i = p.index(cell)
            d = float(_row(p) @ xi)
            c = p.nom[i] + (cal.traction_scale - p.spec.traction.scale) * p.J_traction[i]
            if p.J_radial is not None:
                c = c + cal.radial_change * p.J_radial[i]
            if p.is_order[i]:
                extra[p.label][i] = c * (d / abs(c)) if abs(c) > 0 else d
            else:
                extra[p.label][i] = d
    return {"label": "fitted correction term, not a named physical effect",
            "solver": "STLSQ (own implementation; pysindy not installed)", "library": list(LIBRARY),
            "reference": {"w_ref_rad_s": W_REF, "F_ref_N": F_REF}, "terms": terms, "extra": extra}
