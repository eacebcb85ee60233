"""The five cage-stability studies of the paper's Section 5, their trend table and figures.

What is here
------------
* :data:`STUDIES` - the five studies as data (:class:`PaperStudy`): the varied parameter and
  its values (SI), the base case shared by all points, the figure numbers.
* :data:`TRENDS` - the paper's trends as data (:class:`Trend`), each with the words and the
  section it comes from.
* :func:`run_study` - one study on the study runner of :mod:`bearing_model.studies`
  (process pool, manifest, per-point ``summary.json`` + ``result.npz``); points whose
  parameters are impossible in this model are recorded as failed before anything runs and
  the rest go on; points that diverge are recorded by the runner.
* :func:`evaluate_trend` / :func:`evaluate_trends` - does this model reproduce a trend?
  Spearman rank correlation for monotone trends, the location of the minimum for "best at",
  the relative spread for "roughly independent" (rules below, thresholds as constants).
* :func:`study_figures` - the orbit grid (as Figs. 12, 14, 16, 18, 20) and the sigma_v /
  maximum-force figure (as Figs. 13, 15, 17, 19, 21).
* :func:`run_paper` - everything, as ``bearing-sim paper`` runs it: per study a folder with
  the figures and ``table.csv``; ``trends.md`` and ``trends.json`` at the top.

All values SI (m, N, s, rad/s); figures and tables show mm and N where the paper does.

Study choices the paper leaves open (written here, repeated in trends.md)
-------------------------------------------------------------------------
* All studies at 20,000 r/min. Sections 5.4-5.6 at Fa 2000 N, Fr 800 N.
* Radial clearance (Sec. 5.4): the paper does not list its values; we take 0.03, 0.045, 0.06,
  0.075, 0.09 and 0.12 mm (diametral, Harris), around the 0.06 mm optimum and the 0.091 mm
  nominal. With the grooves fixed the free contact angle follows the clearance (14-29 deg).
* Gap ratio = pocket gap / guide gap, both diametral. Sec. 5.5 holds the pocket gap at
  0.24 mm (guide = 0.24 mm / ratio); Sec. 5.6 holds the guide gap at 0.40 mm (pocket = 0.40 mm x
  ratio). In this model's cage geometry a guide gap above ~1.03 mm is impossible (the cage bore
  would pass the ball-retention limit), so ratio 0.2 of Sec. 5.5 (guide 1.2 mm) is recorded as
  an invalid point, and ratio 0.25 (guide 0.96 mm, the smallest feasible near 0.2) is added;
  the "best at 0.2" verdict of Sec. 5.5 is then judged at 0.25 and says so.
* A point whose cage centre does not move at all (mean whirl speed < ``V_REST``; the ideal
  bearing under pure axial load is axisymmetric) has no meaningful sigma_v (std/mean of
  round-off); it is reported as "at rest" and left out of the sigma_v trends.
* Each point starts from the static equilibrium; the first 30 % of the simulated time is
  discarded as the start-up transient (``stability.summarize``'s default); sigma_v, the
  maxima and the orbit class are over the rest.
"""
from __future__ import annotations

import csv
import json
import math
import textwrap
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = [
    "PaperStudy", "Trend", "StudyTable", "PointRow", "STUDIES", "TRENDS", "REFERENCE_RPM",
    "DEFAULT_DURATION", "DEFAULT_OUTPUT_INTERVAL", "QUICK_DURATION", "QUICK_OUTPUT_INTERVAL",
    "RHO_REPRODUCED", "RHO_PARTLY", "MIN_PARTLY_FACTOR", "FLAT_REPRODUCED", "FLAT_PARTLY", "V_REST", "SIGMA_BLOCKS",
    "study_by_key", "quick_study", "run_study", "evaluate_trend", "evaluate_trends", "spearman",
    "study_figures", "write_table", "trends_markdown", "run_paper",
]

REFERENCE_RPM = 20000.0  #: shaft speed of every Section 5 study [r/min]
#: Simulated time per point of ``bearing-sim paper`` [s]. Long because the axisymmetric
#: Fr = 0 cases start with the cage centred and the whirl instability needs ~0.5 s to grow
#: from round-off (Fa 400 N: centred until ~0.45 s, on the land from ~0.6 s); the first 30 %
#: is discarded, so 3 s leaves a settled 2.1 s (~280 cage revolutions) for the measures.
DEFAULT_DURATION = 3.0
DEFAULT_OUTPUT_INTERVAL = 1.0e-4  #: sampling of the stored series [s] (~75 samples per cage revolution)
QUICK_DURATION = 0.01  #: ``--quick``: simulated time per point [s] (a smoke test, not physics)
QUICK_OUTPUT_INTERVAL = 5.0e-5  #: ``--quick`` sampling [s]

#: A monotone trend is "reproduced" when the Spearman rank correlation has the paper's sign
#: and |rho| >= RHO_REPRODUCED (0.8: about the one-sided 5 % critical value for n = 6), "partly"
#: when |rho| >= RHO_PARTLY with the right sign, else "not reproduced".
RHO_REPRODUCED = 0.8
RHO_PARTLY = 0.4
#: A "minimum at x0" trend is "reproduced" when the lowest value is at the grid point x0,
#: "partly" when the value at x0 is the second lowest and within this factor of the lowest,
#: else "not reproduced".
MIN_PARTLY_FACTOR = 1.10
#: A "roughly independent" trend: relative spread (max - min) / mean <= FLAT_REPRODUCED is
#: "reproduced", <= FLAT_PARTLY "partly", else "not reproduced".
FLAT_REPRODUCED = 0.30
FLAT_PARTLY = 0.60
#: Mean whirl speed [m/s] below which the cage centre is at rest (a point orbit held by the
#: model's symmetry): sigma_v = std/mean is then a ratio of round-off and is left out of the
#: trends (reported as "at rest"). Typical whirl speeds here are 1e-3 to 1e-1 m/s.
V_REST = 1.0e-6
#: The analysis window is also cut into this many consecutive blocks; the scatter of sigma_v
#: over the blocks (std / sqrt(blocks)) is its standard error, to tell a trend from noise.
SIGMA_BLOCKS = 4

_MM = 1e3
_COMMON = {"operating.shaft_speed_rpm": REFERENCE_RPM}
_COMBINED = {**_COMMON, "operating.axial_load": 2000.0, "operating.radial_load": 800.0}


# ------------------------------------------------------------------------------------------
# definitions (data)
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PaperStudy:
    """One Section 5 study.

    Attributes:
        key: folder and table name.
        section: paper section ("5.2" ...).
        title: figure title.
        parameter: dotted path varied (a :mod:`bearing_model.studies` path, SI value).
        values: the values of ``parameter`` [SI].
        base: dotted overrides shared by every point (SI).
        label: symbol for panel titles ("Fa").
        x_label: axis label of the trend figure (display unit).
        x_factor: SI -> display unit factor (1e3 for m -> mm).
        x_unit: display unit ("N", "mm", "").
        orbit_figure, trend_figure: the paper's figure numbers.
    """

    key: str
    section: str
    title: str
    parameter: str
    values: tuple[float, ...]
    base: Mapping[str, Any]
    label: str
    x_label: str
    x_factor: float
    x_unit: str
    orbit_figure: int
    trend_figure: int

    def display(self, value: float) -> float:
        """``value`` [SI] in the display unit."""
        return float(value) * self.x_factor

    def point_label(self, value: float) -> str:
        """Panel title of one point, e.g. ``Fa = 50 N``."""
        u = f" {self.x_unit}" if self.x_unit else ""
        return f"{self.label} = {self.display(value):g}{u}"


STUDIES: tuple[PaperStudy, ...] = (
    PaperStudy("axial_load", "5.2", "Axial load (20,000 r/min, Fr = 0 N)", "operating.axial_load",
               (50.0, 75.0, 100.0, 200.0, 300.0, 400.0), {**_COMMON, "operating.radial_load": 0.0},
               "Fa", "axial load Fa [N]", 1.0, "N", 12, 13),
    PaperStudy("radial_load", "5.3", "Radial load (20,000 r/min, Fa = 2000 N)", "operating.radial_load",
               (0.0, 400.0, 800.0, 1200.0, 1600.0, 2000.0), {**_COMMON, "operating.axial_load": 2000.0},
               "Fr", "radial load Fr [N]", 1.0, "N", 14, 15),
    PaperStudy("radial_clearance", "5.4", "Radial internal clearance (pocket 0.24 mm, guide 0.40 mm, "
               "Fa 2000 N, Fr 800 N)", "geometry.radial_clearance",
               (0.03e-3, 0.045e-3, 0.06e-3, 0.075e-3, 0.09e-3, 0.12e-3),
               {**_COMBINED, "cage.pocket_clearance": 0.24e-3, "cage.guide_clearance": 0.40e-3},
               "Pd", "radial internal clearance Pd [mm]", _MM, "mm", 16, 17),
    PaperStudy("gap_ratio_pocket", "5.5", "Gap ratio, pocket gap 0.24 mm (guide = 0.24 mm / ratio)",
               "cage.gap_ratio", (0.2, 0.25, 0.4, 0.6, 0.8, 1.0, 1.2),
               {**_COMBINED, "cage.gap_ratio_holds": "pocket_clearance", "cage.pocket_clearance": 0.24e-3},
               "ratio", "gap ratio pocket/guide [-]", 1.0, "", 18, 19),
    PaperStudy("gap_ratio_guide", "5.6", "Gap ratio, guide gap 0.40 mm (pocket = 0.40 mm x ratio)",
               "cage.gap_ratio", (0.2, 0.4, 0.6, 0.8, 1.0, 1.2),
               {**_COMBINED, "cage.gap_ratio_holds": "guide_clearance", "cage.guide_clearance": 0.40e-3},
               "ratio", "gap ratio pocket/guide [-]", 1.0, "", 20, 21),
)


@dataclass(frozen=True)
class Trend:
    """One of the paper's trends.

    Attributes:
        key: identifier.
        study: :attr:`PaperStudy.key` of the study it is read from.
        output: summary output (``sigma_v``, ``max_land_force``).
        kind: ``"decreasing"``, ``"increasing"``, ``"minimum_at"`` or ``"flat"``.
        statement: the trend in words.
        source: where the paper says it.
        at: for ``minimum_at``, the parameter value of the minimum [SI].
        at_fallback: for ``minimum_at``: when the point at ``at`` is impossible in this model
            (rejected by the parameter validation, not a failed run), judge the trend at the
            smallest usable value instead and say so ("best at the smallest ratio").
    """

    key: str
    study: str
    output: str
    kind: str
    statement: str
    source: str
    at: float | None = None
    at_fallback: bool = False


TRENDS: tuple[Trend, ...] = (
    Trend("sigma_v_vs_axial", "axial_load", "sigma_v", "decreasing",
          "sigma_v decreases with axial load (Fr = 0)", "Sec. 5.2, Conclusion (2)"),
    Trend("land_force_vs_axial", "axial_load", "max_land_force", "decreasing",
          "max cage-land force decreases with axial load", "Sec. 5.2"),
    Trend("sigma_v_vs_radial", "radial_load", "sigma_v", "increasing",
          "sigma_v increases with radial load (Fa = 2000 N)", "Sec. 5.3, Conclusion (2)"),
    Trend("sigma_v_vs_clearance", "radial_clearance", "sigma_v", "minimum_at",
          "sigma_v is lowest near radial clearance 0.06 mm", "Sec. 5.4, Conclusion (3)", at=0.06e-3),
    Trend("land_force_vs_clearance", "radial_clearance", "max_land_force", "flat",
          "max cage-land force roughly independent of radial clearance", "Sec. 5.4"),
    Trend("sigma_v_vs_ratio_pocket", "gap_ratio_pocket", "sigma_v", "minimum_at",
          "sigma_v is best (lowest) at gap ratio 0.2, pocket gap 0.24 mm", "Sec. 5.5, Conclusion (4)", at=0.2,
          at_fallback=True),
    Trend("sigma_v_vs_ratio_guide", "gap_ratio_guide", "sigma_v", "minimum_at",
          "sigma_v is best (lowest) at gap ratio 0.2, guide gap 0.40 mm", "Sec. 5.6, Conclusion (4)", at=0.2),
)

_KINDS = ("decreasing", "increasing", "minimum_at", "flat")


def study_by_key(key: str) -> PaperStudy:
    """The study named ``key``; ValueError listing the keys otherwise."""
    for s in STUDIES:
        if s.key == key:
            return s
    raise ValueError(f"unknown study {key!r}; allowed {[s.key for s in STUDIES]}")


def quick_study(study: PaperStudy) -> PaperStudy:
    """The ``--quick`` version: first, middle and last value only."""
    v = study.values
    idx = sorted({0, len(v) // 2, len(v) - 1})
    return PaperStudy(**{**asdict(study), "values": tuple(v[i] for i in idx)})


# ------------------------------------------------------------------------------------------
# running
# ------------------------------------------------------------------------------------------
@dataclass
class PointRow:
    """One point of a study table (SI values; ``None`` where not available)."""

    value: float
    status: str  #: "done", "failed" (run error) or "invalid" (parameters rejected before running)
    point_id: str | None = None
    result_status: str | None = None
    sigma_v: float | None = None
    max_land_force: float | None = None
    max_pocket_force: float | None = None
    orbit_class: str | None = None
    mean_cage_slip: float | None = None
    mean_orbit_radius_rel: float | None = None
    mean_whirl_speed: float | None = None
    t_start: float | None = None
    t_end: float | None = None
    elapsed: float | None = None
    error: str | None = None
    sigma_v_blocks: list[float] | None = None  #: sigma_v of each of SIGMA_BLOCKS consecutive sub-windows
    sigma_v_scatter: float | None = None  #: std of the block values / sqrt(blocks): standard error of sigma_v

    @property
    def usable(self) -> bool:
        """True when the point ran to the end (its numbers enter the trends)."""
        return self.status == "done" and self.result_status == "ok"

    @property
    def at_rest(self) -> bool:
        """True when the cage centre did not move (mean whirl speed < :data:`V_REST`)."""
        return self.mean_whirl_speed is not None and self.mean_whirl_speed < V_REST


@dataclass
class StudyTable:
    """The outcome of one study: rows in the order of :attr:`PaperStudy.values`."""

    study: PaperStudy
    rows: list[PointRow]
    out_dir: Path
    duration: float
    output_interval: float
    results: dict[float, Any] = field(default_factory=dict, repr=False)  #: value -> Result (loaded lazily)

    def series(self, output: str, usable_only: bool = True) -> tuple[list[float], list[float | None]]:
        """(x [SI], y) of ``output`` over the points (only usable points by default)."""
        xs, ys = [], []
        for r in self.rows:
            if usable_only and not r.usable:
                continue
            if output in ("sigma_v", "sigma_v_scatter") and r.at_rest:
                continue
            xs.append(r.value)
            ys.append(getattr(r, output))
        return xs, ys

    def at_rest(self) -> list[float]:
        """Values [SI] of the usable points whose cage centre did not move (see :data:`V_REST`)."""
        return [r.value for r in self.rows if r.usable and r.at_rest]

    def result(self, value: float):
        """The stored :class:`~bearing_model.results.Result` of the point at ``value`` (or None)."""
        if value in self.results:
            return self.results[value]
        from .studies import StudyResult

        row = next((r for r in self.rows if r.value == value), None)
        res = None
        if row is not None and row.point_id is not None and row.status == "done":
            try:
                res = StudyResult.load(self.out_dir / "runs").series(row.point_id)
            except (ValueError, OSError):
                res = None
        self.results[value] = res
        return res


_OUTPUTS = ("sigma_v", "orbit_class", "max_pocket_force", "max_land_force", "mean_cage_slip",
            "mean_orbit_radius_rel", "max_orbit_radius_rel", "mean_whirl_speed", "whirl_ratio",
            "mean_friction_torque", "t_start", "t_end", "n_samples", "result_status")


def _point_params(study: PaperStudy, value: float, duration: float, output_interval: float) -> dict[str, Any]:
    return {**study.base, study.parameter: float(value), "run.duration": float(duration),
            "run.output_interval": float(output_interval)}


def _block_sigma(res, point_id: str, t_start: float, t_end: float,
                 blocks: int = SIGMA_BLOCKS) -> tuple[list[float] | None, float | None]:
    """sigma_v (Eq. 6) in ``blocks`` consecutive sub-windows of [t_start, t_end] and its standard error."""
    from .stability import whirl_speed, whirl_speed_deviation

    try:
        r = res.series(point_id)
    except (ValueError, OSError):
        return None, None
    edges = np.linspace(t_start, t_end, blocks + 1)
    vals = []
    for a, b in zip(edges[:-1], edges[1:]):
        m = (r.t >= a) & (r.t <= b)
        if np.count_nonzero(m) < 3:
            return None, None
        v = whirl_speed(r.t[m], vy=r["cage_vy"][m], vz=r["cage_vz"][m])
        try:
            vals.append(whirl_speed_deviation(v))
        except ValueError:
            return None, None
    return vals, float(np.std(vals, ddof=1) / math.sqrt(blocks))


def run_study(study: PaperStudy, out_dir: str | Path, duration: float = DEFAULT_DURATION,
              output_interval: float = DEFAULT_OUTPUT_INTERVAL, workers: int = 2, runner=None,
              progress: bool = True) -> StudyTable:
    """Run one study into ``out_dir`` (the runner's study folder is ``out_dir/runs``).

    ``duration`` [s] simulated per point, ``output_interval`` [s] sampling of the stored series,
    ``workers`` local processes (ignored when an open ``runner`` is given). Points whose
    parameters are rejected by the model's validation are recorded as ``invalid`` with the
    message; the others run. An existing ``out_dir/runs`` of the same study is resumed (only
    missing points run); one of a different study raises ``ValueError``.
    """
    from .parameters import check_range
    from .studies import Study, StudyResult, Zipped, build_case
    from .studies import run_study as _run

    check_range("duration", duration, 0.0, 100.0, lo_open=True, unit="s")
    check_range("output_interval", output_interval, 0.0, duration / 40.0, lo_open=True,
                unit="s (at least 40 samples per run)")
    out_dir = Path(out_dir)
    rows: list[PointRow] = []
    valid: list[float] = []
    for v in study.values:
        try:
            build_case(_point_params(study, v, duration, output_interval))
        except ValueError as e:
            rows.append(PointRow(value=float(v), status="invalid", error=str(e)))
            continue
        valid.append(float(v))
        rows.append(PointRow(value=float(v), status="pending"))
    if valid:
        st = Study(name=study.key, base={**study.base}, run={"duration": float(duration),
                                                             "output_interval": float(output_interval)},
                   variations=(Zipped({study.parameter: list(valid)}),), outputs=_OUTPUTS,
                   description=f"paper Section {study.section}: {study.title}")
        res = _run(st, out_dir / "runs", workers=None if runner is not None else workers, progress=progress,
                   runner=runner)
        res = StudyResult.load(out_dir / "runs")
        by_value = {}
        for r in res.rows():
            by_value[float(r[study.parameter])] = r
        for row in rows:
            if row.status != "pending":
                continue
            r = by_value.get(row.value)
            if r is None:  # pragma: no cover - the runner writes every point
                row.status, row.error = "failed", "point missing from the study folder"
                continue
            row.point_id = r["id"]
            row.status = r["status"]
            row.elapsed = r.get("elapsed")
            if row.status == "done":
                for k in ("result_status", "sigma_v", "max_land_force", "max_pocket_force", "orbit_class",
                          "mean_cage_slip", "mean_orbit_radius_rel", "mean_whirl_speed", "t_start", "t_end"):
                    setattr(row, k, r.get(k))
                if row.result_status != "ok":
                    row.error = row.result_status
                elif row.t_start is not None and row.t_end is not None:
                    row.sigma_v_blocks, row.sigma_v_scatter = _block_sigma(
                        res, row.point_id, row.t_start, row.t_end)
            else:
                row.error = res.failed.get(row.point_id) or "failed"
    table = StudyTable(study=study, rows=rows, out_dir=out_dir, duration=float(duration),
                       output_interval=float(output_interval))
    return table


# ------------------------------------------------------------------------------------------
# trends
# ------------------------------------------------------------------------------------------
def spearman(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Spearman rank correlation (ties get average ranks); None for n < 3 or a constant series."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size != y.size:
        raise ValueError(f"spearman: len(x) = {x.size} differs from len(y) = {y.size}")
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    from scipy.stats import rankdata

    rx, ry = rankdata(x), rankdata(y)
    return float(np.corrcoef(rx, ry)[0, 1])


def _fmt(v: float | None, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{nd}g}"


def evaluate_trend(trend: Trend, x: Sequence[float], y: Sequence[float | None],
                   all_x: Sequence[float] | None = None, invalid_x: Sequence[float] = (),
                   at_rest_x: Sequence[float] = (), x_factor: float = 1.0, x_unit: str = "",
                   y_err: Sequence[float | None] | None = None) -> dict:
    """Verdict on one trend from the study's values ``x`` [SI] and outputs ``y``.

    ``y`` entries that are None are left out. ``all_x`` are the study's planned values (to say
    which are missing), ``invalid_x`` those rejected by the parameter validation (impossible in
    this model; used by :attr:`Trend.at_fallback`), ``at_rest_x`` those left out because the
    cage centre did not move (sigma_v undefined, see :data:`V_REST`). ``y_err`` (aligned with ``x``)
    are standard errors of ``y`` (sigma_v's block scatter); they do not change the verdict but
    the evidence says whether the differences it rests on exceed twice the combined error.

    Rules (thresholds are the module constants):

    * ``decreasing`` / ``increasing``: Spearman rho with the paper's sign >= RHO_REPRODUCED:
      reproduced; >= RHO_PARTLY: partly; else (also a constant output) not reproduced.
    * ``minimum_at``: the lowest value at ``at``: reproduced; the value at ``at`` second lowest
      and within MIN_PARTLY_FACTOR x the lowest: partly; else not reproduced.
    * ``flat``: (max - min)/mean <= FLAT_REPRODUCED: reproduced; <= FLAT_PARTLY: partly; else not.
    * fewer than 3 usable points (1 for ``minimum_at``), or no usable point at ``at``: not testable.

    Returns a JSON-ready dict: ``verdict``, ``evidence`` (one line with the numbers),
    ``spearman_rho``, the values used and the measure behind the verdict.
    """
    if trend.kind not in _KINDS:
        raise ValueError(f"trend {trend.key}: kind = {trend.kind!r}; allowed {_KINDS}")
    x = list(x)
    errs_in = list(y_err) if y_err is not None else [None] * len(x)
    trip = sorted(((float(a), float(b), e) for a, b, e in zip(x, y, errs_in)
                   if b is not None and math.isfinite(float(b))), key=lambda p: p[0])
    xs = [p[0] for p in trip]
    ys = [p[1] for p in trip]
    es = [p[2] for p in trip]
    planned = sorted(float(v) for v in (all_x if all_x is not None else x))
    invalid = [float(v) for v in invalid_x]
    at_rest = [float(v) for v in at_rest_x]
    missing = [v for v in planned if v not in xs and v not in at_rest]
    u = f" {x_unit}" if x_unit else ""

    def show(v: float) -> str:
        return f"{v * x_factor:g}{u}"

    out: dict[str, Any] = {
        "key": trend.key, "study": trend.study, "output": trend.output, "kind": trend.kind,
        "statement": trend.statement, "source": trend.source,
        "x": xs, "x_display": [v * x_factor for v in xs], "x_unit": x_unit, "y": ys,
        "missing_x": missing, "invalid_x": invalid, "at_rest_x": at_rest, "n": len(xs),
        "spearman_rho": spearman(xs, ys) if len(xs) >= 3 else None,
    }
    rho = out["spearman_rho"]
    verdict, evidence = "not testable", ""
    if trend.kind in ("decreasing", "increasing"):
        sign = -1.0 if trend.kind == "decreasing" else 1.0
        if len(xs) < 3:
            evidence = f"{len(xs)} usable point(s); need >= 3"
        elif rho is None:  # constant output
            verdict = "not reproduced"
            evidence = f"{trend.output} constant at {_fmt(ys[0])} over {show(xs[0])} .. {show(xs[-1])}"
        else:
            s = sign * rho
            verdict = "reproduced" if s >= RHO_REPRODUCED else "partly" if s >= RHO_PARTLY else "not reproduced"
            out["relative_change_first_to_last"] = (ys[-1] - ys[0]) / abs(ys[0]) if ys[0] != 0 else None
            evidence = (f"Spearman rho = {rho:+.2f} (paper: {trend.kind}); {trend.output} "
                        + ", ".join(f"{_fmt(b)} @ {show(a)}" for a, b in zip(xs, ys)))
            if all(e is not None for e in es):
                out["median_error"] = float(np.median(es))
                evidence += f"; median block error of {trend.output} +-{_fmt(out['median_error'], 2)}"
    elif trend.kind == "minimum_at":
        x0 = float(trend.at)
        out["at"] = x0
        if not xs:
            evidence = "no usable point"
        else:
            i_min = int(np.argmin(ys))
            out["argmin_x"] = xs[i_min]
            out["min_y"] = ys[i_min]
            judged_at, note = x0, ""
            x0_invalid = any(math.isclose(v, x0, rel_tol=1e-9) for v in invalid)
            if trend.at_fallback and x0_invalid and xs:
                judged_at = xs[0]
                note = (f" ({show(x0)} is impossible in this model's geometry: judged at the smallest "
                        f"feasible value {show(judged_at)})")
            out["judged_at"] = judged_at
            near = [i for i, v in enumerate(xs) if math.isclose(v, judged_at, rel_tol=1e-9, abs_tol=1e-15)]
            if not near:
                evidence = f"no usable point at {show(judged_at)}; lowest {trend.output} {_fmt(ys[i_min])} at {show(xs[i_min])}"
            else:
                y0 = ys[near[0]]
                out["y_at"] = y0
                ratio = y0 / ys[i_min] if ys[i_min] > 0 else (1.0 if y0 == ys[i_min] else math.inf)
                out["y_at_over_min"] = ratio
                rank = 1 + sum(1 for v in ys if v < y0)
                verdict = ("reproduced" if near[0] == i_min or rank == 1 else
                           "partly" if rank == 2 and ratio <= MIN_PARTLY_FACTOR else "not reproduced")
                evidence = (f"lowest {trend.output} {_fmt(ys[i_min])} at {show(xs[i_min])}; at {show(judged_at)}: "
                            f"{_fmt(y0)} ({ratio:.2f} x the lowest, rank {rank} of {len(ys)}){note}")
                if len(ys) >= 2 and all(e is not None for e in es):
                    # the difference the verdict rests on: lowest vs next lowest (reproduced), or
                    # the judged point vs the lowest (otherwise)
                    order = sorted(range(len(ys)), key=lambda i: ys[i])
                    i_a, i_b = (order[0], order[1]) if rank == 1 else (order[0], near[0])
                    d = ys[i_b] - ys[i_a]
                    comb = math.hypot(es[i_a], es[i_b])
                    out["margin"] = d
                    out["margin_error"] = comb
                    out["margin_significant"] = bool(d > 2.0 * comb)
                    evidence += (f"; margin {_fmt(d, 2)} vs 2 x block error {_fmt(2 * comb, 2)}: "
                                 + ("significant" if d > 2.0 * comb else "NOT significant"))
            evidence += "; " + ", ".join(f"{_fmt(b)} @ {show(a)}" for a, b in zip(xs, ys))
    else:  # flat
        if len(xs) < 3:
            evidence = f"{len(xs)} usable point(s); need >= 3"
        else:
            mean = float(np.mean(ys))
            spread = (max(ys) - min(ys)) / abs(mean) if mean != 0 else (0.0 if max(ys) == min(ys) else math.inf)
            out["relative_spread"] = spread
            verdict = ("reproduced" if spread <= FLAT_REPRODUCED else "partly" if spread <= FLAT_PARTLY
                       else "not reproduced")
            evidence = (f"(max - min)/mean = {spread:.2f}" + (f", Spearman rho {rho:+.2f}" if rho is not None else "")
                        + f"; {trend.output} " + ", ".join(f"{_fmt(b)} @ {show(a)}" for a, b in zip(xs, ys)))
    if at_rest:
        evidence += "; cage centre at rest (sigma_v undefined) at " + ", ".join(show(v) for v in at_rest)
    if missing:
        evidence += "; not usable (invalid/failed/diverged): " + ", ".join(show(v) for v in missing)
    out["verdict"] = verdict
    out["evidence"] = evidence
    return out


def evaluate_trends(tables: Mapping[str, StudyTable], trends: Sequence[Trend] = TRENDS) -> list[dict]:
    """Verdicts of ``trends`` on the study tables (keyed by study key); studies not run give
    ``not testable``."""
    out = []
    for tr in trends:
        tab = tables.get(tr.study)
        if tab is None:
            out.append({"key": tr.key, "study": tr.study, "output": tr.output, "kind": tr.kind,
                        "statement": tr.statement, "source": tr.source, "verdict": "not testable",
                        "evidence": "study not run", "n": 0, "spearman_rho": None})
            continue
        x, y = tab.series(tr.output)
        err = None
        if tr.output == "sigma_v":
            _, err = tab.series("sigma_v_scatter")
            if any(e is None for e in err):
                err = None
        at_rest = tab.at_rest() if tr.output == "sigma_v" else []
        out.append(evaluate_trend(tr, x, y, all_x=[r.value for r in tab.rows],
                                  invalid_x=[r.value for r in tab.rows if r.status == "invalid"],
                                  at_rest_x=at_rest, x_factor=tab.study.x_factor, x_unit=tab.study.x_unit,
                                  y_err=err))
    return out


# ------------------------------------------------------------------------------------------
# outputs
# ------------------------------------------------------------------------------------------
_TABLE_COLS = ("value_display", "value_SI", "status", "result_status", "sigma_v", "sigma_v_block_error",
               "max_land_force_N",
               "max_pocket_force_N", "orbit_class", "mean_cage_slip", "mean_orbit_radius_rel",
               "mean_whirl_speed_m_s", "t_start_s", "t_end_s", "wall_time_s", "point_id", "error")


def write_table(table: StudyTable, path: str | Path) -> Path:
    """One CSV row per point; the first column in the display unit (header names it)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    st = table.study
    head = list(_TABLE_COLS)
    head[0] = f"{st.parameter} [{st.x_unit or '-'}]"
    head[1] = f"{st.parameter} [SI]"
    with open(p, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for r in table.rows:
            w.writerow([f"{st.display(r.value):g}", repr(r.value), r.status, r.result_status or "",
                        "" if r.sigma_v is None else r.sigma_v,
                        "" if r.sigma_v_scatter is None else r.sigma_v_scatter,
                        "" if r.max_land_force is None else r.max_land_force,
                        "" if r.max_pocket_force is None else r.max_pocket_force,
                        r.orbit_class or "", "" if r.mean_cage_slip is None else r.mean_cage_slip,
                        "" if r.mean_orbit_radius_rel is None else r.mean_orbit_radius_rel,
                        "" if r.mean_whirl_speed is None else r.mean_whirl_speed,
                        "" if r.t_start is None else r.t_start, "" if r.t_end is None else r.t_end,
                        "" if r.elapsed is None else f"{r.elapsed:.2f}", r.point_id or "",
                        (r.error or "").splitlines()[0] if r.error else ""])
    return p


def _ring_guide_circle(ax, res, t_start: float | None) -> None:
    """Dashed guide-clearance circle about the mean inner-ring centre (the land rides on the ring)."""
    gc = res.meta.get("guide_clearance")
    if not gc or "ring_y" not in res or res.t.size == 0:
        return
    m = res.t >= (t_start if t_start is not None else res.t[0])
    yc, zc = float(np.mean(res["ring_y"][m])) * _MM, float(np.mean(res["ring_z"][m])) * _MM
    th = np.linspace(0.0, 2.0 * np.pi, 361)
    r = 0.5 * float(gc) * _MM
    ax.plot(yc + r * np.cos(th), zc + r * np.sin(th), ls="-.", lw=0.8, color="C1",
            label="guide clearance/2 about the inner ring")
    ax.plot([yc], [zc], "+", color="C1", ms=6)


def study_figures(table: StudyTable, out_dir: str | Path) -> dict[str, str]:
    """Write the orbit grid and the sigma_v / force figure of one study; return their paths.

    Orbits are drawn over the analysis window (after the start-up transient) of each point
    that has a stored series; circles: guide and pocket clearance/2 about the bearing axis
    (as :func:`bearing_model.plots.plot_orbit`) and the guide clearance/2 about the mean
    inner-ring centre (dash-dot; under radial load the ring, and the land with it, is off the axis).
    """
    from . import plots

    out_dir = Path(out_dir)
    st = table.study
    files: dict[str, str] = {}
    cases, starts = [], []
    for r in table.rows:
        res = table.result(r.value) if r.status == "done" else None
        if res is None or res.t.size < 2:
            continue
        t0 = r.t_start if r.t_start is not None else float(res.t[0])
        t1 = r.t_end if r.t_end is not None else float(res.t[-1])
        try:
            w = res.window(t0, t1)
        except ValueError:
            w = res
        label = st.point_label(r.value) + ("" if r.usable else " (diverged)")
        cases.append((label, w))
        starts.append(t0)
    bad = [st.point_label(r.value) + f" ({r.status})" for r in table.rows if r.status in ("invalid", "failed")]
    title = f"Fig. {st.orbit_figure} analogue - {st.title}"
    if bad:
        title += "\nnot run / failed: " + "; ".join(bad)
    if cases:
        ncols = min(3, len(cases))
        title = "\n".join(textwrap.fill(part, width=34 * ncols) for part in title.split("\n"))
        fig = plots.plot_orbit_grid(cases, ncols=ncols, title=title)
        for ax, (_, w), t0 in zip(fig.axes, cases, starts):
            _ring_guide_circle(ax, w, None)
        fig.axes[0].legend(fontsize=5, loc="lower left")
        p = plots.save(fig, out_dir / f"fig{st.orbit_figure:02d}_orbits.png")
        files["orbits"] = str(p)
    xs = [st.display(r.value) for r in table.rows]
    ys = {"sigma_v": [r.sigma_v if r.usable and not r.at_rest else None for r in table.rows],
          "max_land_force": [r.max_land_force if r.usable else None for r in table.rows],
          "max_pocket_force": [r.max_pocket_force if r.usable else None for r in table.rows]}
    fig = plots.plot_trend(xs, ys, st.x_label, right_keys=("max_land_force", "max_pocket_force"),
                           ylabel_right="max force [N]",
                           title=textwrap.fill(f"Fig. {st.trend_figure} analogue - {st.title}", width=72))
    p = plots.save(fig, out_dir / f"fig{st.trend_figure:02d}_sigma_v_force.png")
    files["trend"] = str(p)
    return files


def trends_markdown(rows: Sequence[Mapping[str, Any]], tables: Mapping[str, StudyTable] | None = None,
                    meta: Mapping[str, Any] | None = None) -> str:
    """The trend table (Markdown), followed by the per-study numbers when ``tables`` are given."""
    lines = ["# Section 5 trends: does this model reproduce them?", ""]
    if meta:
        lines += [f"- {k}: {v}" for k, v in meta.items()] + [""]
    lines += ["| trend (paper) | source | verdict | evidence | orbit classes along the sweep |",
              "|---|---|---|---|---|"]
    for r in rows:
        orbits = "-"
        tab = (tables or {}).get(r["study"])
        if tab is not None:
            orbits = ", ".join(f"{tab.study.display(p.value):g}: " + (p.orbit_class or p.status)
                               + (" (at rest)" if p.usable and p.at_rest else "") for p in tab.rows)
        lines.append(f"| {r['statement']} | {r['source']} | **{r['verdict']}** | {r['evidence']} | {orbits} |")
    lines += ["", "Rules: monotone trends by Spearman rank correlation (reproduced |rho| >= "
              f"{RHO_REPRODUCED}, partly >= {RHO_PARTLY}, with the paper's sign); 'lowest at x0' reproduced "
              f"when the minimum is at x0, partly when the value at x0 is second lowest and within "
              f"{MIN_PARTLY_FACTOR:.2f} x the minimum; 'roughly independent' by (max - min)/mean (reproduced <= {FLAT_REPRODUCED}, partly <= "
              f"{FLAT_PARTLY}); a constant output does not reproduce a monotone trend. Only points that ran to "
              f"the end enter; sigma_v of a cage at rest (mean whirl speed < {V_REST:g} m/s) is undefined and "
              "left out.",
              ""]
    if tables:
        for key, tab in tables.items():
            st = tab.study
            lines += [f"## {st.section} {st.title}", "",
                      f"| {st.label} [{st.x_unit or '-'}] | status | sigma_v +- block error | max land force [N] | "
                      "max pocket force [N] | orbit class | cage slip | wall [s] |",
                      "|---|---|---|---|---|---|---|---|"]
            for r in tab.rows:
                status = r.status if r.status != "done" else (r.result_status or "")
                if r.usable and r.at_rest:
                    status += " (cage at rest)"
                if r.status != "done" and r.error:
                    status += ": " + r.error.splitlines()[0][:140]
                sv = _fmt(r.sigma_v) + (f" +-{_fmt(r.sigma_v_scatter, 2)}" if r.sigma_v_scatter is not None else "")
                lines.append(f"| {st.display(r.value):g} | {status} | {sv} | {_fmt(r.max_land_force)} "
                             f"| {_fmt(r.max_pocket_force)} | {r.orbit_class or '-'} | {_fmt(r.mean_cage_slip)} "
                             f"| {_fmt(r.elapsed)} |")
            lines.append("")
    return "\n".join(lines) + "\n"


def _jsonable(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, Path):
        return str(o)
    return o


def run_paper(out_dir: str | Path, duration: float | None = None, workers: int = 2, quick: bool = False,
              output_interval: float | None = None, studies: Sequence[str] | None = None,
              progress: bool = True) -> dict:
    """Run the Section 5 studies into ``out_dir``; write figures, tables, trends.md/.json.

    ``duration`` [s] per point (default :data:`DEFAULT_DURATION`, or :data:`QUICK_DURATION` with
    ``quick``), ``output_interval`` [s], ``workers`` processes, ``studies`` a subset of keys
    (default all five). ``quick`` runs three values per study for a smoke test. Returns the
    summary dict that the CLI writes to ``summary.json``.
    """
    from .parameters import check_range
    from .studies import LocalPool

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r}; allowed: an integer >= 1")
    duration = (QUICK_DURATION if quick else DEFAULT_DURATION) if duration is None else float(duration)
    check_range("duration", duration, 0.0, 100.0, lo_open=True, unit="s")
    if output_interval is None:
        output_interval = QUICK_OUTPUT_INTERVAL if quick else DEFAULT_OUTPUT_INTERVAL
        output_interval = min(output_interval, duration / 200.0)
    chosen = [study_by_key(k) for k in studies] if studies else list(STUDIES)
    if quick:
        chosen = [quick_study(s) for s in chosen]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tables: dict[str, StudyTable] = {}
    files: dict[str, dict[str, str]] = {}
    n_run = sum(1 for s in chosen for _ in s.values)
    pool = LocalPool(min(workers, max(1, n_run)))
    with pool:
        for st in chosen:
            tab = run_study(st, out_dir / st.key, duration=duration, output_interval=output_interval,
                            runner=pool, progress=progress)
            tables[st.key] = tab
            f = study_figures(tab, out_dir / st.key)
            f["table"] = str(write_table(tab, out_dir / st.key / "table.csv"))
            f["runs"] = str(out_dir / st.key / "runs")
            files[st.key] = f
            tab.results.clear()  # free the series
    wall = time.perf_counter() - t0
    rows = evaluate_trends(tables)
    meta = {"speed": f"{REFERENCE_RPM:g} r/min", "duration per point": f"{duration:g} s",
            "analysis window": "last 70 % of each run (first 30 % discarded as start-up transient)",
            "output interval": f"{output_interval:g} s", "workers": workers, "quick": quick,
            "wall time of this call": f"{wall:.0f} s",
            "simulation wall time, sum over points": f"{sum(r.elapsed or 0.0 for t in tables.values() for r in t.rows):.0f} s"}
    md = trends_markdown(rows, tables, meta)
    (out_dir / "trends.md").write_text(md)
    trends_json = {"meta": meta, "trends": rows,
                   "studies": {k: {"section": t.study.section, "title": t.study.title,
                                   "parameter": t.study.parameter, "base": dict(t.study.base),
                                   "points": [asdict(r) for r in t.rows]} for k, t in tables.items()}}
    (out_dir / "trends.json").write_text(json.dumps(_jsonable(trends_json), indent=1))
    n_points = sum(len(t.rows) for t in tables.values())
    n_bad = sum(1 for t in tables.values() for r in t.rows if not r.usable)
    return _jsonable({
        "command": "paper", "status": "ok" if n_bad == 0 else f"{n_bad} of {n_points} point(s) not usable",
        "duration_s": duration, "output_interval_s": output_interval, "workers": workers, "quick": quick,
        "wall_time_s": wall, "points": n_points, "points_not_usable": n_bad,
        "trends": [{k: r.get(k) for k in ("key", "statement", "verdict", "evidence", "spearman_rho")} for r in rows],
        "files": {"trends_md": str(out_dir / "trends.md"), "trends_json": str(out_dir / "trends.json"),
                  "studies": files},
    })
