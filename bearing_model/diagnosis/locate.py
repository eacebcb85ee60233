"""Locate the mismatch: every (channel, frame, order/band, operating point) cell scored
against its noise level, with Benjamini-Hochberg false-discovery control.

p-values (two-sided, per cell):

* order cells: with sigma_tot^2 = sigma_meas^2 + 2 sigma_form^2 (complex noise power),
  2|c_meas|^2 / sigma_tot^2 follows a non-central chi-square with 2 degrees of freedom and
  non-centrality 2|c_pred|^2 / sigma_tot^2 under "model + noise" (Rice);
* DC and band cells: (m - pred) / sqrt(sigma_meas^2 + sigma_form^2) against Student t with
  the Welch-Satterthwaite degrees of freedom (sigma_meas is a 4-block batch-means estimate,
  3 degrees of freedom, for a band carried through the removal of the sensor noise's power,
  :func:`.compare.band_sigma`; sigma_form is taken as known): 3 when the measurement noise
  dominates, tending to the normal when the model-form allowance does.

Benjamini & Hochberg (JRSS-B 57:289, 1995) at level ``q`` over all scored cells of all
points gives the located cells. Figures: a heat map of -log10 p by cell and point,
before/after spectra (:func:`plot_spectra`) and the located cells' residuals in noise levels
before and after (:func:`plot_located_cells`: DC and band cells, the signatures of gas drag,
traction or gravity, are not in an order spectrum).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .compare import Calibration, PointData, cell_z, measured, predict, scored_mask

__all__ = ["Located", "cell_pvalues", "benjamini_hochberg", "locate", "plot_heatmap", "plot_spectra",
           "plot_located_cells", "cell_name", "cell_of"]

FDR_Q = 0.01  #: BH level


def cell_of(d: dict) -> tuple:
    """The cell ``(channel, frame, order)`` of a located entry (a dict of :attr:`Located.discoveries`
    or of a verdict's ``located`` list)."""
    return (d["channel"], d["frame"], d["order"])


def cell_name(cell) -> str:
    ch, fr, o = cell
    if isinstance(o, (int, np.integer)):
        o = f"{int(o):+d}x" if ch == "cage_orbit" else f"{int(o)}x"
    return f"{ch}|{fr}|{o}"


def cell_pvalues(p: PointData, pred: np.ndarray) -> np.ndarray:
    """Two-sided p-value of every cell of a point given the predicted values."""
    m = measured(p)
    out = np.ones(len(p.cells))
    for i in range(len(p.cells)):
        if p.is_order[i]:
            s2 = p.sig_meas[i] ** 2 + 2.0 * p.sig_form[i] ** 2
            if s2 <= 0:
                continue
            x = 2.0 * m[i] ** 2 / s2
            nc = 2.0 * pred[i] ** 2 / s2
            if nc < 1e-8:
                up, lo = stats.chi2.sf(x, 2), stats.chi2.cdf(x, 2)
            else:
                up, lo = stats.ncx2.sf(x, 2, nc), stats.ncx2.cdf(x, 2, nc)
            out[i] = min(1.0, 2.0 * min(up, lo))
        else:
            s = math.hypot(p.sig_meas[i], p.sig_form[i])
            if s <= 0:
                continue
            tt = (m[i] - pred[i]) / s
            nu = 3.0 * (s * s / max(p.sig_meas[i] ** 2, 1e-300)) ** 2  # Welch-Satterthwaite
            out[i] = min(1.0, 2.0 * stats.t.sf(abs(tt), min(nu, 1e6)))
    return out


def benjamini_hochberg(pvals: np.ndarray, q: float) -> np.ndarray:
    """Boolean mask of discoveries at FDR level q (Benjamini-Hochberg step-up)."""
    p = np.asarray(pvals, float)
    n = p.size
    if n == 0:
        return np.zeros(0, bool)
    o = np.argsort(p)
    thr = q * np.arange(1, n + 1) / n
    ok = p[o] <= thr
    k = int(np.max(np.nonzero(ok)[0])) + 1 if ok.any() else 0
    mask = np.zeros(n, bool)
    mask[o[:k]] = True
    return mask


@dataclass
class Located:
    """Result of :func:`locate`."""

    cells: list            #: union of cells over points
    labels: list           #: point labels
    roles: list            #: point roles
    logp: np.ndarray       #: -log10 p, shape (points, cells); nan where not scored
    z: np.ndarray          #: signed effect direction (+1 measured above prediction)
    discoveries: list      #: dicts channel, frame, order, operating_point, p, ratio
    q: float

    def located_cells(self, roles=("train",)) -> set:
        """Set of cells discovered at any point of the given roles."""
        return {cell_of(d) for d in self.discoveries if d["role"] in roles}


def locate(points: list[PointData], cal: Calibration, q: float = FDR_Q, roles=("train", "heldout"),
           extra: dict | None = None) -> Located:
    """Score every cell of every point; BH over all scored cells of the points with ``roles``.

    ``extra`` maps a point label to a complex array added to the nominal prediction (a fitted
    effect), to locate what is left after a fit."""
    cells = []
    for p in points:
        for c in p.cells:
            if c not in cells:
                cells.append(c)
    col = {c: j for j, c in enumerate(cells)}
    logp = np.full((len(points), len(cells)), np.nan)
    sgn = np.zeros_like(logp)
    allp, where = [], []
    for i, p in enumerate(points):
        pred = predict(p, cal, None if extra is None else extra.get(p.label))
        pv = cell_pvalues(p, pred)
        m = measured(p)
        mask = scored_mask(p)
        for k, c in enumerate(p.cells):
            if not mask[k]:
                continue
            logp[i, col[c]] = -math.log10(max(pv[k], 1e-300))
            sgn[i, col[c]] = np.sign(m[k] - pred[k])
            if p.role in roles:
                allp.append(pv[k])
                where.append((i, k, m[k], pred[k]))
    disc = benjamini_hochberg(np.array(allp), q)
    out = []
    for d, (i, k, m, pr), pv in zip(disc, where, allp):
        if d:
            c = points[i].cells[k]
            out.append({"channel": c[0], "frame": c[1], "order": c[2], "operating_point": points[i].label,
                        "role": points[i].role, "p": float(pv), "measured": float(m), "predicted": float(pr)})
    out.sort(key=lambda r: r["p"])
    return Located(cells, [p.label for p in points], [p.role for p in points], logp, sgn, out, q)


def summarize_cells(loc: Located, top: int | None = 10) -> list:
    """Located cells aggregated over points: (cell, number of points, summed -log10 p),
    strongest first; the ``top`` strongest (all with None)."""
    agg: dict = {}
    for d in loc.discoveries:
        k = cell_of(d)
        n, s = agg.get(k, (0, 0.0))
        agg[k] = (n + 1, s - math.log10(max(d["p"], 1e-300)))
    rows = sorted(agg.items(), key=lambda kv: -kv[1][1])
    return [{"channel": k[0], "frame": k[1], "order": k[2], "n_points": v[0], "sum_log10p": v[1]}
            for k, v in rows[:top]]


def plot_heatmap(loc: Located, path, max_cells: int = 60, title: str = "located mismatch") -> None:
    """Heat map of -log10 p (cells x points), strongest cells first; discoveries outlined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    score = np.nanmax(np.nan_to_num(loc.logp, nan=0.0), axis=0)
    order = np.argsort(-score)[:max_cells]
    data = np.nan_to_num(loc.logp[:, order], nan=0.0).T
    fig, ax = plt.subplots(figsize=(4.5 + 0.9 * len(loc.labels), 2.0 + 0.18 * len(order)))
    im = ax.imshow(np.minimum(data, 20.0), aspect="auto", cmap="magma_r", vmin=0, vmax=20)
    ax.set_yticks(range(len(order)))
    ax.set_yticklabels([cell_name(loc.cells[j]) for j in order], fontsize=6)
    ax.set_xticks(range(len(loc.labels)))
    ax.set_xticklabels([f"{l}\n({r})" for l, r in zip(loc.labels, loc.roles)], fontsize=6, rotation=45, ha="right")
    disc = {(d["operating_point"], cell_of(d)) for d in loc.discoveries}
    for yi, j in enumerate(order):
        for xi, lab in enumerate(loc.labels):
            if (lab, loc.cells[j]) in disc:
                ax.add_patch(plt.Rectangle((xi - 0.5, yi - 0.5), 1, 1, fill=False, ec="cyan", lw=1.2))
    fig.colorbar(im, ax=ax, label="-log10 p (clipped at 20)")
    ax.set_title(f"{title} (BH q = {loc.q:g}; outlined = discovery)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")  # long cell labels are not clipped
    plt.close(fig)


def plot_spectra(points: list[PointData], cal: Calibration, path, channel: str, frame: str = "cage",
                 extra: dict | None = None) -> None:
    """Order spectra of one channel at every point: measured, nominal (before), fitted (after)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(points)
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.6 * n + 0.6), sharex=True, squeeze=False)
    for ax, p in zip(axes[:, 0], points):
        idx = [i for i, c in enumerate(p.cells) if c[0] == channel and c[1] == frame
               and isinstance(c[2], (int, np.integer))]
        if not idx:
            continue
        k = np.array([p.cells[i][2] for i in idx], float)
        m = measured(p)[idx]
        b = predict(p, cal)[idx]
        ax.semilogy(k, np.maximum(m, 1e-30), "ko", ms=3, label="measured")
        ax.semilogy(k - 0.12, np.maximum(b, 1e-30), "s", color="tab:red", ms=3, label="nominal (before)")
        if extra is not None and p.label in extra:
            a = predict(p, cal, extra[p.label])[idx]
            ax.semilogy(k + 0.12, np.maximum(a, 1e-30), "^", color="tab:blue", ms=3, label="fitted (after)")
        ax.semilogy(k, np.maximum(p.sig_meas[idx], 1e-30), ":", color="0.5", lw=0.8, label="noise level")
        ax.set_ylabel(p.label, fontsize=7)
    axes[0, 0].legend(fontsize=6, ncol=4)
    axes[-1, 0].set_xlabel(f"{frame} order")
    fig.suptitle(f"{channel}: {frame}-frame order amplitudes", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: largest number of located cells drawn by :func:`plot_located_cells`
LOCATED_PLOT_CELLS = 16


def located_residuals(points: list[PointData], cal: Calibration, located: list, extra: dict | None = None) -> list:
    """``[(name, z_before, z_after)]`` of the located cells (``verdict.json``'s ``located``
    entries, at most ``LOCATED_PLOT_CELLS``): the signed residual of each, measured minus
    predicted, in units of its total noise level (:func:`.compare.cell_z`: measurement noise
    and the model-form allowance) with the nominal model and with ``extra`` (``z_after``
    None without it). A cell of no point of ``points`` is skipped, and a cell listed again
    (the whole-signature route locates cells for each detected candidate) is drawn once."""
    by_label = {p.label: p for p in points}
    z = {}  # label -> the point's residuals in noise levels, (before, after or None), once per point

    def residuals(p):
        if p.label not in z:
            after = extra.get(p.label) if extra is not None else None
            z[p.label] = (cell_z(p, predict(p, cal)),
                          None if after is None else cell_z(p, predict(p, cal, after)))
        return z[p.label]

    out, seen = [], set()
    for d in located:
        if len(out) == LOCATED_PLOT_CELLS:
            break
        p = by_label.get(d["operating_point"])
        c = (d["channel"], d["frame"], d["order"])
        if p is None or c not in p.cells or (p.label, c) in seen:
            continue
        seen.add((p.label, c))
        i = p.cells.index(c)
        zb, za = residuals(p)
        out.append((f"{cell_name(c)} @ {p.label} ({p.role})", float(zb[i]), None if za is None else float(za[i])))
    return out


def after_label(rows: list) -> str:
    """Legend of the 'after' bars of :func:`plot_located_cells`: "fitted (after)", or, when the
    fitted term changes none of the drawn cells (an "unexplained" verdict whose correction
    keeps no term), a label that says so."""
    if all(r[2] is None or r[2] == r[1] for r in rows):
        return "after: unchanged (no fitted term)"
    return "fitted (after)"


def plot_located_cells(points: list[PointData], cal: Calibration, located: list, path,
                       extra: dict | None = None) -> bool:
    """Horizontal bars of :func:`located_residuals`, before (nominal) and after (``extra``);
    returns False (and writes nothing) when no located cell is found in ``points``."""
    rows = located_residuals(points, cal, located, extra)
    if not rows:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    y = np.arange(len(rows))[::-1]
    fig, ax = plt.subplots(figsize=(7, 0.32 * len(rows) + 1.2))
    ax.barh(y + 0.2, [r[1] for r in rows], height=0.38, color="tab:red", label="nominal (before)")
    if any(r[2] is not None for r in rows):
        ax.barh(y - 0.2, [0.0 if r[2] is None else r[2] for r in rows], height=0.38, color="tab:blue",
                label=after_label(rows))
    ax.axvline(0.0, color="k", lw=0.6)
    for v in (-3.0, 3.0):
        ax.axvline(v, color="0.6", lw=0.6, ls=":")
    ax.set_yticks(y)
    ax.set_yticklabels([r[0] for r in rows], fontsize=6)
    ax.set_xlabel("residual, measured - predicted [noise levels incl. model-form allowance]", fontsize=7)
    # above the bars, which fill the axes' width
    ax.legend(fontsize=6, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, frameon=False)
    ax.set_title("located cells before and after the fit (dotted: +/- 3)", fontsize=8, pad=16)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return True
