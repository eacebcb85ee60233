"""Study figures (matplotlib, Agg backend): any output against any parameter; the design plane."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["plot_output", "plot_design_plane", "axis_label"]

# Display scaling of SI values: metres of clearance read better in mm, speeds in r/min.
_DISPLAY = {
    "m": (1e3, "mm"),
    "rad/s": (60.0 / (2.0 * math.pi), "r/min"),
}


def _figure():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _display(unit: str) -> tuple[float, str]:
    return _DISPLAY.get(unit, (1.0, unit))


def axis_label(name: str, unit: str) -> str:
    """``name [unit]`` in display units (m shown as mm, rad/s as r/min)."""
    _, u = _display(unit)
    return f"{name} [{u}]" if u and u != "-" else (f"{name} [-]" if u == "-" else name)


def plot_output(study_result, output: str, parameter: str, by: str | None = None,
                path: str | Path | None = None, ax=None):
    """Plot ``output`` of the done points against ``parameter``; one line per value of ``by``.

    A text output (``orbit_class``) is drawn on a categorical axis. Returns the Figure; with
    ``path`` it is also saved (PNG/PDF/SVG by suffix). Raises ``ValueError`` for an unknown
    output or parameter, naming the known ones.
    """
    plt = _figure()
    rows = [r for r in study_result.rows() if r["status"] == "done"]
    if output not in study_result.outputs:
        raise ValueError(f"unknown output {output!r}; outputs {study_result.outputs}")
    known_params = set().union(*(r.keys() for r in rows)) if rows else set()
    for name in (parameter, by):
        if name is not None and name not in known_params:
            raise ValueError(f"unknown parameter {name!r}; varied parameters {study_result.varied}")
    units = study_result.units
    xs, xu = _display(units.get(parameter, ""))
    ys, _ = _display(units.get(output, ""))
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.0, 4.0), dpi=110)
    else:
        fig = ax.figure
    groups: dict[Any, list] = {}
    for r in rows:
        groups.setdefault(r.get(by) if by else None, []).append(r)
    cats: list[str] = []
    for key, grp in sorted(groups.items(), key=lambda kv: (kv[0] is None, kv[0])):
        grp.sort(key=lambda r: r[parameter])
        x = np.array([float(r[parameter]) for r in grp]) * xs
        yv = [r.get(output) for r in grp]
        if any(isinstance(v, str) for v in yv):
            for v in yv:
                if v not in cats:
                    cats.append(v)
            y = np.array([cats.index(v) for v in yv], dtype=float)
        else:
            y = np.array([math.nan if v is None else float(v) for v in yv]) * ys
        bs, bu = _display(units.get(by, "")) if by else (1.0, "")
        label = None if by is None else f"{by} = {float(key) * bs:g} {bu}".rstrip()
        ax.plot(x, y, "o-", label=label)
    if cats:
        ax.set_yticks(range(len(cats)), cats)
    ax.set_xlabel(axis_label(parameter, units.get(parameter, "")))
    ax.set_ylabel(axis_label(output, units.get(output, "")))
    ax.set_title(f"{study_result.manifest['study']['study']['name']}: {output} vs {parameter}", fontsize=10)
    ax.grid(True, alpha=0.3)
    if by is not None:
        ax.legend(fontsize=8)
    n_failed = len(study_result.failed)
    if n_failed:
        ax.text(0.99, 0.01, f"{n_failed} failed point(s) not shown", transform=ax.transAxes, ha="right",
                va="bottom", fontsize=7, color="crimson")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
    return fig


def plot_design_plane(x: Sequence[float], y: Sequence[float], z: np.ndarray, x_name: str, x_unit: str,
                      y_name: str, y_unit: str, z_label: str, best: tuple[float, float] | None = None,
                      path: str | Path | None = None, title: str = "", failed: np.ndarray | None = None):
    """Colour map of ``z[i, j]`` at ``(x[j], y[i])`` with the best cell marked.

    Cells with NaN (no valid point) are left blank; cells in ``failed`` are hatched.
    """
    plt = _figure()
    xs, _ = _display(x_unit)
    ys, _ = _display(y_unit)
    xv = np.asarray(x, float) * xs
    yv = np.asarray(y, float) * ys
    z = np.asarray(z, float)
    fig, ax = plt.subplots(figsize=(6.4, 4.6), dpi=110)

    def edges(v):
        if v.size == 1:
            return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else np.array([v[0] * 0.9, v[0] * 1.1])
        mid = 0.5 * (v[1:] + v[:-1])
        return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])

    ex, ey = edges(xv), edges(yv)
    ax.set_facecolor("0.85")  # unranked (masked) cells show grey
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(z), cmap="viridis_r", shading="flat")
    fig.colorbar(mesh, ax=ax, label=z_label)
    finite = z[np.isfinite(z)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            if np.isfinite(z[i, j]):
                light = (z[i, j] - lo) <= 0.5 * (hi - lo)  # viridis_r: low values are light
                ax.text(xv[j], yv[i], f"{z[i, j]:.3g}", ha="center", va="center", fontsize=7,
                        color="k" if light else "w")
            elif failed is not None and failed[i, j]:
                ax.text(xv[j], yv[i], "failed", ha="center", va="center", fontsize=7, color="crimson")
    if best is not None:
        from matplotlib.patches import Rectangle

        j = int(np.argmin(np.abs(xv - best[0] * xs)))
        i = int(np.argmin(np.abs(yv - best[1] * ys)))
        ax.add_patch(Rectangle((ex[j], ey[i]), ex[j + 1] - ex[j], ey[i + 1] - ey[i], fill=False, ec="crimson",
                               lw=2.5, label="most stable"))
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, 1.13), fontsize=8, frameon=False)
    ax.set_xlabel(axis_label(x_name, x_unit))
    ax.set_ylabel(axis_label(y_name, y_unit))
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
    return fig
