"""Figures of the paper's kind from Result objects (matplotlib, Agg backend).

* :func:`plot_orbit` - cage-centre orbit with the guide and pocket clearance circles (mm).
* :func:`plot_displacement` - cage y and z displacement against time (paper Fig. 11).
* :func:`plot_orbit_grid` - one orbit panel per case, common scale (Figs. 12, 14, 16, 18, 20).
* :func:`plot_trend` - sigma_v on the left axis, max cage-land force on the right axis
  against a study parameter (Figs. 13, 15, 17, 19, 21).
* :func:`save` - write a figure to PNG (or any matplotlib format) and close it.

Lengths are drawn in mm, times in ms, forces in N; the data stay SI.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # headless; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .results import Result  # noqa: E402

__all__ = ["plot_orbit", "plot_displacement", "plot_orbit_grid", "plot_trend", "save", "TREND_LABELS"]

MM = 1e3  # m -> mm
MS = 1e3  # s -> ms

#: Legend text for the summarize() keys usually plotted by plot_trend.
TREND_LABELS = {
    "sigma_v": r"$\sigma_v$ (Eq. 6)",
    "max_land_force": "max cage-land force",
    "max_pocket_force": "max ball-pocket force",
}


def _orbit_data(data: Result | tuple[Any, Any]) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(data, Result):
        return np.asarray(data["cage_y"], float), np.asarray(data["cage_z"], float)
    try:
        y, z = data
    except (TypeError, ValueError):
        raise ValueError("orbit data must be a Result or a (y, z) pair of arrays in m") from None
    y, z = np.asarray(y, float), np.asarray(z, float)
    if y.ndim != 1 or y.shape != z.shape:
        raise ValueError(f"y and z must be 1-D of equal length, got shapes {y.shape} and {z.shape}")
    return y, z


def _clearance(value: Any, name: str) -> float | None:
    if value is None:
        return None
    c = float(value)
    if not math.isfinite(c) or c <= 0:
        raise ValueError(f"{name} = {value!r} m; allowed: finite and > 0 (diametral)")
    return c


def _circle(ax, radius_mm: float, centre_mm: tuple[float, float], **kw) -> None:
    th = np.linspace(0.0, 2.0 * np.pi, 361)
    ax.plot(centre_mm[0] + radius_mm * np.cos(th), centre_mm[1] + radius_mm * np.sin(th), **kw)


def plot_orbit(data: Result | tuple[Any, Any], pocket_clearance: float | None = None,
               guide_clearance: float | None = None, ax=None, title: str | None = None,
               label: str | None = None, show_clearances: bool = True, lw: float = 0.6) -> Figure:
    """Cage-centre orbit z against y [mm], equal axes.

    ``data`` is a Result (uses cage_y, cage_z; clearances default to
    ``meta["pocket_clearance"]`` / ``meta["guide_clearance"]``) or a ``(y, z)`` pair [m].
    Clearances [m] are diametral; the circles drawn have radius clearance/2 about the bearing
    axis: the guide circle is the cage's radial free play on the land, the pocket circle the
    free play of the cage against the ball set. Returns the figure (new one when ``ax`` is None).
    """
    y, z = _orbit_data(data)
    if isinstance(data, Result):
        pocket_clearance = data.meta.get("pocket_clearance") if pocket_clearance is None else pocket_clearance
        guide_clearance = data.meta.get("guide_clearance") if guide_clearance is None else guide_clearance
    pc = _clearance(pocket_clearance, "pocket_clearance")
    gc = _clearance(guide_clearance, "guide_clearance")
    if ax is None:
        fig, ax = plt.subplots(figsize=(4.2, 4.2), constrained_layout=True)
    else:
        fig = ax.figure
    ax.plot(y * MM, z * MM, lw=lw, color="C0", label=label)
    if y.size:
        ax.plot(y[-1] * MM, z[-1] * MM, "o", ms=3, color="C3")
    if show_clearances:
        if gc is not None:
            _circle(ax, 0.5 * gc * MM, (0.0, 0.0), ls="--", lw=0.8, color="0.35", label="guide clearance/2")
        if pc is not None:
            _circle(ax, 0.5 * pc * MM, (0.0, 0.0), ls=":", lw=0.8, color="C2", label="pocket clearance/2")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("cage centre y [mm]")
    ax.set_ylabel("cage centre z [mm]")
    ax.grid(True, lw=0.3, alpha=0.5)
    if title:
        ax.set_title(title, fontsize=9)
    if show_clearances and (gc is not None or pc is not None):
        ax.legend(fontsize=7, loc="upper right")
    return fig


def plot_displacement(result: Result, ax=None, title: str | None = "Cage centroid displacement") -> Figure:
    """Cage centre y (curve 1) and z (curve 2) [mm] against time [ms], as paper Fig. 11."""
    if not isinstance(result, Result):
        raise ValueError(f"result must be a Result, got {type(result).__name__}")
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 3.4), constrained_layout=True)
    else:
        fig = ax.figure
    t = result.t * MS
    ax.plot(t, result["cage_y"] * MM, lw=0.8, label="1: y")
    ax.plot(t, result["cage_z"] * MM, lw=0.8, label="2: z")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("cage centre displacement [mm]")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=8, ncols=2, loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False)
    if title:
        ax.set_title(title, fontsize=10, loc="left")
    return fig


def plot_orbit_grid(cases: Sequence[tuple[str, Result]], ncols: int = 3, title: str | None = None,
                    show_clearances: bool = True) -> Figure:
    """One orbit panel per ``(label, Result)`` case, same mm scale in all panels.

    The common axis limit covers every orbit and every guide clearance circle, so the orbit
    sizes compare at a glance (as in Figs. 12, 14, 16, 18, 20).
    """
    cases = list(cases)
    if not cases:
        raise ValueError("cases is empty; give at least one (label, Result) pair")
    if ncols < 1:
        raise ValueError(f"ncols = {ncols!r}; allowed >= 1")
    ncols = min(ncols, len(cases))
    nrows = math.ceil(len(cases) / ncols)
    lim = 0.0
    for label, res in cases:
        if not isinstance(res, Result):
            raise ValueError(f"case {label!r}: expected a Result, got {type(res).__name__}")
        y, z = _orbit_data(res)
        if y.size:
            lim = max(lim, float(np.max(np.hypot(y, z))))
        if show_clearances and res.meta.get("guide_clearance"):
            lim = max(lim, 0.5 * float(res.meta["guide_clearance"]))
    lim = 1.1 * lim * MM if lim > 0 else 1.0
    fig, axes = plt.subplots(nrows, ncols, figsize=(2.6 * ncols, 2.6 * nrows + 0.3),
                             squeeze=False, constrained_layout=True)
    for i, ax in enumerate(axes.flat):
        if i >= len(cases):
            ax.set_visible(False)
            continue
        label, res = cases[i]
        plot_orbit(res, ax=ax, title=str(label), show_clearances=show_clearances)
        if ax.get_legend():
            ax.get_legend().remove()
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)
        if i % ncols:
            ax.set_ylabel("")
        if i < len(cases) - ncols:
            ax.set_xlabel("")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_trend(x: Sequence[float], ys: Mapping[str, Sequence[float]], xlabel: str,
               right_keys: Sequence[str] = ("max_land_force",),
               ylabel_left: str = r"$\sigma_v$ [-]", ylabel_right: str = "max cage-land force [N]",
               labels: Mapping[str, str] | None = None, title: str | None = None) -> Figure:
    """Study trend: the series in ``ys`` against ``x``, two y axes.

    Keys in ``right_keys`` (default ``max_land_force`` [N]) go on the right axis, all others
    (typically ``sigma_v`` [-]) on the left, as Figs. 13, 15, 17, 19, 21. ``None`` values
    (e.g. sigma_v of a point orbit) are left as gaps. ``labels`` maps keys to legend text
    (defaults: :data:`TREND_LABELS`, else the key).
    """
    xv = np.asarray(x, dtype=float)
    if xv.ndim != 1 or xv.size == 0:
        raise ValueError(f"x must be a non-empty 1-D sequence, got shape {xv.shape}")
    if not ys:
        raise ValueError("ys is empty; give at least one series, e.g. {'sigma_v': [...]}")
    labels = {**TREND_LABELS, **(labels or {})}
    fig, ax = plt.subplots(figsize=(5.6, 3.6), constrained_layout=True)
    ax2 = None
    handles = []
    markers = "osD^v<>"
    for i, (key, vals) in enumerate(ys.items()):
        v = np.array([np.nan if val is None else float(val) for val in vals], dtype=float)
        if v.shape != xv.shape:
            raise ValueError(f"ys[{key!r}] has {v.size} values, x has {xv.size}")
        target = ax
        if key in right_keys:
            if ax2 is None:
                ax2 = ax.twinx()
            target = ax2
        h, = target.plot(xv, v, marker=markers[i % len(markers)], ms=4, lw=1.2, color=f"C{i}",
                         ls="--" if target is ax2 else "-", label=labels.get(key, key))
        handles.append(h)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel_left)
    if ax2 is not None:
        ax2.set_ylabel(ylabel_right)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(handles=handles, fontsize=8, loc="best")
    if title:
        ax.set_title(title, fontsize=10)
    return fig


def save(fig: Figure, path: str | Path, dpi: int = 150) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix, PNG if none), close it, return the path."""
    p = Path(path)
    if not p.suffix:
        p = p.with_suffix(".png")
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    plt.close(fig)
    return p
