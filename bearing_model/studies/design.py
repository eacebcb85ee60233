"""Design question beyond the paper: which radial clearance and gap ratio keep the cage most
stable over a whole load envelope?

The paper varies one design parameter at a time at one operating point (Fa 2000 N, Fr 800 N,
20,000 r/min) and finds sigma_v lowest near Pd = 0.06 mm (Section 5.4) and at a pocket/guide
gap ratio of 0.2 (Sections 5.5-5.6). A designer needs the pair that is best for every load the
bearing will see. :func:`design_question` runs the cartesian product

    design plane (geometry.radial_clearance x cage.gap_ratio)  x  load envelope
    (operating.axial_load x operating.radial_load)

and ranks every design cell by a criterion over its envelope points: ``"worst"`` (the
largest sigma_v: robust design, the default) or ``"mean"``. A cell with a failed point is not
ranked (its envelope is not known to be stable) and is marked in the figure; so is a cell
with a run that stopped early (``result_status`` other than ``"ok"``, e.g. diverged).

The gap ratio follows Section 5.6: the guide gap is held (0.40 mm by default) and the pocket
gap is ratio x guide gap (``cage.gap_ratio_holds = "guide_clearance"``); Section 5.5's
alternative (pocket held at 0.24 mm) would need guide gaps up to 1.2 mm, beyond the 1.03 mm
that fits inside the ball circle of the 7204AC at ratio 0.2.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .definition import Grid, Study, load_study
from .runner import StudyResult, run_study

__all__ = ["design_study", "analyse_design", "design_question", "DesignAnswer", "DESIGN_AXES"]

DESIGN_AXES = ("geometry.radial_clearance", "cage.gap_ratio")

#: Default design plane and load envelope (SI: m, -, N).
DEFAULT_CLEARANCES = (0.03e-3, 0.06e-3, 0.09e-3, 0.12e-3)
DEFAULT_GAP_RATIOS = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2)
DEFAULT_AXIAL = (1000.0, 2000.0, 3000.0)
DEFAULT_RADIAL = (0.0, 800.0, 1600.0)


def design_study(radial_clearances: Sequence[float] = DEFAULT_CLEARANCES,
                 gap_ratios: Sequence[float] = DEFAULT_GAP_RATIOS,
                 axial_loads: Sequence[float] = DEFAULT_AXIAL, radial_loads: Sequence[float] = DEFAULT_RADIAL,
                 *, base: dict[str, Any] | None = None, run: dict[str, Any] | None = None,
                 model: str = "bearing", name: str = "design_envelope") -> Study:
    """The design-plane x load-envelope study (clearance [m], gap ratio [-], loads [N])."""
    b = {"operating.shaft_speed_rpm": 20000.0, "cage.guide_clearance": 0.40e-3,
         "cage.gap_ratio_holds": "guide_clearance"}
    b.update(base or {})
    return Study(name=name, model=model, base=b, run=dict(run or {"duration": 0.3, "output_interval": 1e-4}),
                 description="design plane (radial clearance x gap ratio) over a load envelope",
                 variations=(Grid({"geometry.radial_clearance": list(radial_clearances),
                                   "cage.gap_ratio": list(gap_ratios)}),
                             Grid({"operating.axial_load": list(axial_loads),
                                   "operating.radial_load": list(radial_loads)})))


@dataclass
class DesignAnswer:
    """Answer of the design question.

    Attributes:
        x, y: design-axis values (``design[0]`` along x, ``design[1]`` along y), SI.
        value: criterion per cell, shape (len(y), len(x)); NaN where not ranked.
        failed: failed-point count per cell.
        n_envelope: envelope points per cell.
        best: (x, y) of the most stable cell; None if no cell could be ranked.
        best_value: criterion at ``best``.
        criterion, output, design: what was ranked and how.
        figure: path of the design-plane figure (or None).
        table: path of ``design_plane.csv`` (or None).
    """

    x: np.ndarray
    y: np.ndarray
    value: np.ndarray
    failed: np.ndarray
    n_envelope: np.ndarray
    best: tuple[float, float] | None
    best_value: float
    criterion: str
    output: str
    design: tuple[str, str]
    figure: Path | None = None
    table: Path | None = None
    envelope: list[str] = field(default_factory=list)
    result: StudyResult | None = None  #: the study behind the answer

    def ranking(self) -> list[tuple[float, float, float]]:
        """Ranked cells ``(x, y, value)``, most stable first (unranked cells left out)."""
        cells = [(float(self.x[j]), float(self.y[i]), float(self.value[i, j]))
                 for i in range(self.value.shape[0]) for j in range(self.value.shape[1])
                 if np.isfinite(self.value[i, j])]
        return sorted(cells, key=lambda c: c[2])

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"design": list(self.design), "criterion": self.criterion, "output": self.output,
                "envelope": self.envelope, "x": self.x.tolist(), "y": self.y.tolist(),
                "value": [[None if not np.isfinite(v) else float(v) for v in row] for row in self.value],
                "failed": self.failed.tolist(), "n_envelope": self.n_envelope.tolist(),
                "best": None if self.best is None else list(self.best),
                "best_value": None if not np.isfinite(self.best_value) else float(self.best_value),
                "figure": None if self.figure is None else str(self.figure),
                "table": None if self.table is None else str(self.table)}

    def __str__(self) -> str:
        if self.best is None:
            return f"no design cell could be ranked ({int(self.failed.sum())} failed points)"
        text = (f"most stable: {self.design[0]} = {self.best[0]:.6g}, {self.design[1]} = {self.best[1]:.6g} "
                f"({self.criterion} {self.output} over {int(self.n_envelope.max())} envelope points = "
                f"{self.best_value:.4g})")
        rank = self.ranking()
        if len(rank) > 1:
            x, y, v = rank[1]
            text += f"; runner-up {self.design[0]} = {x:.6g}, {self.design[1]} = {y:.6g} ({v:.4g})"
        n_bad = int((self.failed > 0).sum())
        if n_bad:
            text += f"; {n_bad} cell(s) not ranked (failed or stopped runs)"
        return text


def analyse_design(result: StudyResult, design: Sequence[str] = DESIGN_AXES, criterion: str = "worst",
                   output: str = "sigma_v", figure: str | Path | None = None) -> DesignAnswer:
    """Rank the design cells of a finished study by ``criterion`` of ``output`` over the envelope.

    Every varied parameter that is not a design axis belongs to the envelope. Raises
    ``ValueError`` if a design axis is not varied or the criterion is unknown.
    """
    if criterion not in ("worst", "mean"):
        raise ValueError(f"criterion = {criterion!r}; allowed 'worst' (max over the envelope) or 'mean'")
    design = tuple(design)
    if len(design) != 2:
        raise ValueError(f"design = {design!r}; allowed: two parameter paths")
    for d in design:
        if d not in result.varied:
            raise ValueError(f"design axis {d!r} is not varied by the study; varied: {result.varied}")
    if output not in result.outputs:
        raise ValueError(f"output {output!r} is not kept by the study; outputs {result.outputs}")
    envelope = [p for p in result.varied if p not in design]
    rows = result.rows()
    xs = sorted({r[design[0]] for r in rows})
    ys = sorted({r[design[1]] for r in rows})
    cells: dict[tuple[int, int], list[float]] = {}
    failed = np.zeros((len(ys), len(xs)), int)
    count = np.zeros((len(ys), len(xs)), int)
    for r in rows:
        i, j = ys.index(r[design[1]]), xs.index(r[design[0]])
        count[i, j] += 1
        v = r.get(output)
        if (r["status"] != "done" or v is None or not math.isfinite(float(v))
                or r.get("result_status") not in (None, "ok")):  # a diverged run is not a stable design
            failed[i, j] += 1
        else:
            cells.setdefault((i, j), []).append(float(v))
    value = np.full((len(ys), len(xs)), np.nan)
    for (i, j), vals in cells.items():
        if failed[i, j] == 0:
            value[i, j] = max(vals) if criterion == "worst" else float(np.mean(vals))
    best = None
    best_value = math.nan
    if np.any(np.isfinite(value)):
        i, j = np.unravel_index(np.nanargmin(value), value.shape)
        best = (float(xs[j]), float(ys[i]))
        best_value = float(value[i, j])
    ans = DesignAnswer(x=np.array(xs, float), y=np.array(ys, float), value=value, failed=failed, n_envelope=count,
                       best=best, best_value=best_value, criterion=criterion, output=output, design=design,
                       envelope=envelope)
    if figure is not None:
        from .figures import plot_design_plane

        units = result.units
        label = f"{criterion} {output} over the load envelope"
        if units.get(output) not in ("", "-", None):
            label += f" [{units[output]}]"
        plot_design_plane(ans.x, ans.y, value, design[0], units.get(design[0], ""), design[1],
                          units.get(design[1], ""), label, best=best, path=figure, failed=failed > 0,
                          title=f"{result.manifest['study']['study']['name']}: envelope "
                                + " x ".join(envelope))
        ans.figure = Path(figure)
    return ans


def _write_plane_csv(ans: DesignAnswer, path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([ans.design[0], ans.design[1], f"{ans.criterion}_{ans.output}", "failed_points", "envelope_points"])
        for i, y in enumerate(ans.y):
            for j, x in enumerate(ans.x):
                v = ans.value[i, j]
                w.writerow([x, y, "" if not np.isfinite(v) else v, ans.failed[i, j], ans.n_envelope[i, j]])


def design_question(out_dir: str | Path, study: "Study | str | Path | None" = None, *,
                    radial_clearances: Sequence[float] = DEFAULT_CLEARANCES,
                    gap_ratios: Sequence[float] = DEFAULT_GAP_RATIOS,
                    axial_loads: Sequence[float] = DEFAULT_AXIAL, radial_loads: Sequence[float] = DEFAULT_RADIAL,
                    criterion: str = "worst", duration: float | None = None, model: str | None = None,
                    scheduler: Any = None, workers: int | None = None, resume: bool = True,
                    progress: bool = True, runner: Any = None) -> DesignAnswer:
    """Run the design study (a file or the keyword grids) and answer it.

    Writes, next to the study folder contents, ``design_plane.png`` (sigma_v criterion over the
    design plane, best cell starred), ``design_plane.csv`` and ``design_answer.json``.
    ``duration`` [s] and ``model`` override the study's run duration and point model;
    ``runner`` is an open executor to use (see :func:`run_study`).
    """
    if study is None:
        st = design_study(radial_clearances, gap_ratios, axial_loads, radial_loads, model=model or "bearing")
    else:
        st = load_study(study)
        if model is not None:
            st = st.with_changes(model=model)
    if duration is not None:
        st = st.with_changes(run={**dict(st.run), "duration": duration})
    res = run_study(st, out_dir, scheduler=scheduler, workers=workers, resume=resume, progress=progress,
                    runner=runner)
    out = Path(out_dir)
    ans = analyse_design(res, criterion=criterion, figure=out / "design_plane.png")
    ans.result = res
    ans.table = out / "design_plane.csv"
    _write_plane_csv(ans, ans.table)
    (out / "design_answer.json").write_text(json.dumps(ans.to_dict(), indent=1))
    return ans
