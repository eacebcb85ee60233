"""Study definition: a base case plus grid, list and Latin-hypercube variations.

A study is data: a name, the point model that evaluates one point (``"bearing"`` by
default), a base case of dotted parameter overrides, run settings, a sequence of
variation blocks and the outputs to keep. The points are the cartesian product of the
blocks; inside a block

* :class:`Grid` is the cartesian product of its parameters' values,
* :class:`Zipped` pairs its parameters' values position by position (equal lengths),
* :class:`LatinHypercube` draws ``samples`` seeded Latin-hypercube points
  (:class:`scipy.stats.qmc.LatinHypercube`) inside ``[lo, hi]`` per parameter, uniform or
  log-uniform.

Parameter paths are those of :meth:`BearingSpec.replace` (``"cage.pocket_clearance"``,
``"materials.cage.elastic_modulus"``), plus ``operating.<field>`` of
:class:`~bearing_model.parameters.OperatingPoint` (and ``operating.shaft_speed_rpm``),
``run.<setting>`` and the derived ``cage.gap_ratio`` (see :mod:`.models`). All values SI.

:meth:`Study.validate` rejects a study before anything runs: unknown keys or paths, empty
values, mismatched list lengths and out-of-range values (every point's ``BearingSpec`` and
``OperatingPoint`` are built, so their own validation runs); each error names the entry.

Study file (TOML)::

    [study]
    name = "axial_load"
    model = "bearing"                  # or "surrogate", or "package.module:object" (model or function)
    outputs = ["sigma_v", "max_land_force"]

    [run]                              # -> run.* parameters
    duration = 0.2                     # simulated time per point [s]
    output_interval = 1e-4             # sampling of the stored series [s]

    [base]                             # dotted overrides applied to every point
    "operating.shaft_speed_rpm" = 20000
    "operating.radial_load" = 0.0

    [[vary]]
    kind = "grid"                      # grid | list | lhs
    "operating.axial_load" = [50, 75, 100, 200, 300, 400]

    [[vary]]
    kind = "lhs"
    samples = 16
    seed = 1
    log = ["cage.land_damping"]
    [vary.ranges]
    "geometry.radial_clearance" = [0.03e-3, 0.12e-3]

A grid or list value may also be ``{start = a, stop = b, num = n}`` (linspace) or
``{start = a, stop = b, num = n, scale = "log"}`` (geomspace). Unquoted dotted keys
(``operating.axial_load = ...``) are TOML nested tables; they are flattened to the same
paths.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

__all__ = ["Grid", "Zipped", "LatinHypercube", "Study", "Point", "load_study", "flatten",
           "params_hash"]

_RANGE_KEYS = {"start", "stop", "num", "scale"}


def flatten(d: Mapping[str, Any], prefix: str = "", where: str = "") -> dict[str, Any]:
    """Flatten nested tables to dotted paths: ``{"cage": {"width": 1}} -> {"cage.width": 1}``.

    A table whose keys are a subset of ``{start, stop, num, scale}`` is a range leaf and
    is kept whole.
    """
    out: dict[str, Any] = {}
    for k, v in d.items():
        path = f"{prefix}{k}"
        if isinstance(v, Mapping) and not (v and set(v) <= _RANGE_KEYS):
            out.update(flatten(v, prefix=path + ".", where=where))
        else:
            out[path] = v
    return out


def _jsonable(v: Any) -> Any:
    """Plain JSON types (numpy scalars to Python, tuples to lists)."""
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        try:
            return v.item()
        except (TypeError, ValueError):
            pass
    return v


def params_hash(params: Mapping[str, Any]) -> str:
    """Short stable hash of a parameter dict (identifies a point across resumes)."""
    text = json.dumps(_jsonable(dict(params)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _expand_values(where: str, v: Any) -> list[Any]:
    """Values of one grid/list entry: a non-empty list, or a {start, stop, num[, scale]} range."""
    if isinstance(v, Mapping):
        missing = {"start", "stop", "num"} - set(v)
        if missing:
            raise ValueError(f"{where} = {dict(v)!r}: a range needs keys start, stop, num "
                             f"(missing {sorted(missing)})")
        num = v["num"]
        if not isinstance(num, int) or isinstance(num, bool) or num < 1:
            raise ValueError(f"{where}.num = {num!r}; allowed: an integer >= 1")
        scale = v.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise ValueError(f"{where}.scale = {scale!r}; allowed 'linear' or 'log'")
        a, b = v["start"], v["stop"]
        for key, x in (("start", a), ("stop", b)):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise ValueError(f"{where}.{key} = {x!r}; allowed: a finite number")
        if scale == "log" and (a <= 0 or b <= 0):
            raise ValueError(f"{where}: a log range needs start > 0 and stop > 0, got {a!r}, {b!r}")
        if num == 1:
            return [float(a)]
        if scale == "log":
            la, lb = math.log(a), math.log(b)
            return [math.exp(la + (lb - la) * i / (num - 1)) for i in range(num)]
        return [a + (b - a) * i / (num - 1) for i in range(num)]
    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
        raise ValueError(f"{where} = {v!r}; allowed: a non-empty list of values or "
                         "{start, stop, num[, scale]}")
    vals = list(v)
    if not vals:
        raise ValueError(f"{where} is an empty list; a variation needs at least one value")
    return [_jsonable(x) for x in vals]


@dataclass(frozen=True)
class Grid:
    """Cartesian product of the values of each parameter.

    ``values`` maps a dotted path to a list of values (or a ``{start, stop, num}`` range).
    """

    values: Mapping[str, Any]

    def rows(self, where: str = "grid") -> list[dict[str, Any]]:
        """The points of this block as dicts of dotted path -> value."""
        if not self.values:
            raise ValueError(f"{where} has no parameters; a grid needs at least one")
        cols = {p: _expand_values(f"{where}.{p}", v) for p, v in self.values.items()}
        names = list(cols)
        return [dict(zip(names, combo)) for combo in itertools.product(*(cols[n] for n in names))]

    def to_dict(self) -> dict[str, Any]:
        """TOML/JSON form of the block."""
        return {"kind": "grid", **_jsonable(dict(self.values))}


@dataclass(frozen=True)
class Zipped:
    """Position-by-position pairing of equally long value lists ("list" in study files)."""

    values: Mapping[str, Any]

    def rows(self, where: str = "list") -> list[dict[str, Any]]:
        """The points of this block as dicts of dotted path -> value."""
        if not self.values:
            raise ValueError(f"{where} has no parameters; a list variation needs at least one")
        cols = {p: _expand_values(f"{where}.{p}", v) for p, v in self.values.items()}
        lengths = {p: len(v) for p, v in cols.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"{where}: list variations need equal lengths; got "
                             + ", ".join(f"{p} has {n}" for p, n in lengths.items()))
        n = next(iter(lengths.values()))
        return [{p: cols[p][i] for p in cols} for i in range(n)]

    def to_dict(self) -> dict[str, Any]:
        """TOML/JSON form of the block."""
        return {"kind": "list", **_jsonable(dict(self.values))}


@dataclass(frozen=True)
class LatinHypercube:
    """Seeded Latin-hypercube sample of ``samples`` points in ``[lo, hi]`` per parameter.

    ``ranges`` maps a dotted path to ``(lo, hi)``; paths listed in ``log`` are sampled
    log-uniformly (``lo > 0``). Same seed, same points.
    """

    ranges: Mapping[str, Sequence[float]]
    samples: int
    seed: int = 0
    log: tuple[str, ...] = ()

    def rows(self, where: str = "lhs") -> list[dict[str, Any]]:
        """The points of this block as dicts of dotted path -> value."""
        if not self.ranges:
            raise ValueError(f"{where} has no ranges; a Latin hypercube needs at least one parameter")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise ValueError(f"{where}.samples = {self.samples!r}; allowed: an integer >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"{where}.seed = {self.seed!r}; allowed: an integer >= 0")
        for p in self.log:
            if p not in self.ranges:
                raise ValueError(f"{where}.log names {p!r}, which has no range; ranges: {sorted(self.ranges)}")
        names = list(self.ranges)
        bounds = []
        for p in names:
            r = self.ranges[p]
            if isinstance(r, (str, bytes)) or not isinstance(r, Sequence) or len(r) != 2:
                raise ValueError(f"{where}.ranges.{p} = {r!r}; allowed: [lo, hi]")
            lo, hi = r
            for x in (lo, hi):
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                    raise ValueError(f"{where}.ranges.{p} = {list(r)!r}; lo and hi must be finite numbers")
            if not lo < hi:
                raise ValueError(f"{where}.ranges.{p} = {list(r)!r}; allowed: lo < hi")
            if p in self.log and lo <= 0:
                raise ValueError(f"{where}.ranges.{p} = {list(r)!r}; a log range needs lo > 0")
            bounds.append((float(lo), float(hi)))
        from scipy.stats import qmc

        try:
            sampler = qmc.LatinHypercube(d=len(names), rng=self.seed)
        except TypeError:  # scipy < 1.15
            sampler = qmc.LatinHypercube(d=len(names), seed=self.seed)
        u = sampler.random(self.samples)
        rows = []
        for k in range(self.samples):
            row = {}
            for j, p in enumerate(names):
                lo, hi = bounds[j]
                if p in self.log:
                    row[p] = math.exp(math.log(lo) + u[k, j] * (math.log(hi) - math.log(lo)))
                else:
                    row[p] = lo + u[k, j] * (hi - lo)
            rows.append(row)
        return rows

    def to_dict(self) -> dict[str, Any]:
        """TOML/JSON form of the block."""
        return {"kind": "lhs", "samples": self.samples, "seed": self.seed, "log": list(self.log),
                "ranges": _jsonable({p: list(r) for p, r in self.ranges.items()})}


Variation = Grid | Zipped | LatinHypercube


@dataclass(frozen=True)
class Point:
    """One point of a study.

    Attributes:
        id: folder name, ``p00000`` ... in study order.
        params: every dotted override of this point (base, run settings and variations).
        varied: the dotted paths set by the variations (the table's parameter columns).
        hash: :func:`params_hash` of ``params``.
    """

    id: str
    params: dict[str, Any]
    varied: tuple[str, ...]
    hash: str


def _variation_from_dict(d: Mapping[str, Any], where: str) -> Variation:
    d = dict(d)
    kind = d.pop("kind", None)
    if kind in ("grid", "list"):
        vals = flatten(d)
        return Grid(vals) if kind == "grid" else Zipped(vals)
    if kind == "lhs":
        allowed = {"samples", "seed", "log", "ranges"}
        extra = set(d) - allowed
        if extra:
            raise ValueError(f"{where}: unknown key(s) {sorted(extra)} in an lhs block; allowed {sorted(allowed)} "
                             "(put the parameters under [vary.ranges])")
        if "samples" not in d:
            raise ValueError(f"{where}: an lhs block needs 'samples'")
        log = d.get("log", [])
        if isinstance(log, str) or not isinstance(log, Sequence):
            raise ValueError(f"{where}.log = {log!r}; allowed: a list of dotted paths")
        ranges = d.get("ranges", {})
        if not isinstance(ranges, Mapping):
            raise ValueError(f"{where}.ranges = {ranges!r}; allowed: a table of path = [lo, hi]")
        return LatinHypercube(ranges=flatten(ranges), samples=d["samples"], seed=d.get("seed", 0),
                              log=tuple(log))
    raise ValueError(f"{where}.kind = {kind!r}; allowed 'grid', 'list' or 'lhs'")


@dataclass(frozen=True)
class Study:
    """A parametric study: base case, run settings, variations and outputs.

    Attributes:
        name: used in file names and the progress bar (letters, digits, ``-_.``).
        base: dotted overrides applied to every point (SI values).
        variations: blocks whose points are combined as a cartesian product; none means
            the single base point.
        run: run settings, e.g. ``{"duration": 0.2, "output_interval": 1e-4}`` [s]; stored
            as ``run.<key>`` parameters (a variation may vary them too).
        outputs: summary outputs kept in the table (default all of the model's).
        model: point model: ``"bearing"``, ``"surrogate"`` or ``"package.module:object"``.
        description: free text.
    """

    name: str
    base: Mapping[str, Any] = field(default_factory=dict)
    variations: tuple[Variation, ...] = ()
    run: Mapping[str, Any] = field(default_factory=dict)
    outputs: tuple[str, ...] | None = None
    model: str = "bearing"
    description: str = ""

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "study") -> "Study":
        """Build from the nested dict of a study file; unknown keys raise ``ValueError``."""
        known = {"study", "run", "base", "vary"}
        extra = set(d) - known
        if extra:
            raise ValueError(f"{source}: unknown top-level table(s) {sorted(extra)}; allowed {sorted(known)}")
        head = dict(d.get("study", {}))
        head_known = {"name", "model", "outputs", "description"}
        extra = set(head) - head_known
        if extra:
            raise ValueError(f"{source}: unknown key(s) {sorted(extra)} in [study]; allowed {sorted(head_known)}")
        if "name" not in head:
            raise ValueError(f"{source}: [study] needs a 'name'")
        vary = d.get("vary", [])
        if isinstance(vary, Mapping):
            vary = [vary]
        variations = tuple(_variation_from_dict(v, f"vary[{i}]") for i, v in enumerate(vary))
        outputs = head.get("outputs")
        return cls(name=head["name"], base=flatten(d.get("base", {})), variations=variations,
                   run=flatten(d.get("run", {})), outputs=None if outputs is None else tuple(outputs),
                   model=head.get("model", "bearing"), description=head.get("description", ""))

    @classmethod
    def from_toml(cls, path: str | Path) -> "Study":
        """Read a study file (TOML)."""
        p = Path(path)
        try:
            with open(p, "rb") as f:
                data = tomllib.load(f)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{p}: not valid TOML: {e}") from None
        return cls.from_dict(data, source=str(p))

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict in the study-file layout (round-trips through :meth:`from_dict`)."""
        head: dict[str, Any] = {"name": self.name, "model": self.model, "description": self.description}
        if self.outputs is not None:
            head["outputs"] = list(self.outputs)
        return {"study": head, "run": _jsonable(dict(self.run)), "base": _jsonable(dict(self.base)),
                "vary": [v.to_dict() for v in self.variations]}

    def with_changes(self, **changes: Any) -> "Study":
        """Copy with fields replaced (``dataclasses.replace``)."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ points
    def points(self) -> list[Point]:
        """Expand the variations into points (no model validation; see :meth:`validate`)."""
        self._check_header()
        blocks = []
        varied: list[str] = []
        for i, v in enumerate(self.variations):
            if not isinstance(v, (Grid, Zipped, LatinHypercube)):
                raise ValueError(f"vary[{i}] = {v!r}; allowed Grid, Zipped or LatinHypercube")
            rows = v.rows(f"vary[{i}]")
            for p in rows[0]:
                if p in varied:
                    raise ValueError(f"vary[{i}].{p}: parameter already varied by an earlier block")
                varied.append(p)
            blocks.append(rows)
        base = {**{f"run.{k}": _jsonable(v) for k, v in self.run.items()}, **_jsonable(dict(self.base))}
        pts = []
        for i, combo in enumerate(itertools.product(*blocks) if blocks else [()]):
            params = dict(base)
            for row in combo:
                params.update(row)
            pts.append(Point(id=f"p{i:05d}", params=params, varied=tuple(varied), hash=params_hash(params)))
        return pts

    def _check_header(self) -> None:
        import re

        if not isinstance(self.name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", self.name):
            raise ValueError(f"study.name = {self.name!r}; allowed: letters, digits, '-', '_', '.' "
                             "(it names files)")
        for k in self.run:
            if "." in k:
                raise ValueError(f"run.{k}: run settings are flat keys (duration, output_interval, ...)")

    def validate(self, model=None) -> list[Point]:
        """Expand and check every point with the point model; return the points.

        Raises ``ValueError`` naming the offending entry: the variation block and path, or
        the point id with its varied values and the parameter's own error.
        """
        from .models import resolve_model

        model = model or resolve_model(self.model)
        pts = self.points()
        any_output = getattr(model, "accepts_any_output", False)
        if any_output and self.outputs is None:
            raise ValueError(f"study.outputs: model {self.model!r} is a plain function; list the outputs to keep")
        outputs = self.outputs if self.outputs is not None else tuple(model.outputs)
        if not outputs:
            raise ValueError("study.outputs is empty; name at least one output")
        for o in outputs:
            if not any_output and o not in model.outputs:
                raise ValueError(f"study.outputs: unknown output {o!r}; known: {list(model.outputs)}")
        # Paths first, with the entry that names them.
        for path in self.base:
            model.check_path(path, where=f"base.{path}")
        for k in self.run:
            model.check_path(f"run.{k}", where=f"run.{k}")
        for i, v in enumerate(self.variations):
            names = v.ranges if isinstance(v, LatinHypercube) else v.values
            for path in names:
                model.check_path(path, where=f"vary[{i}].{path}")
        for pt in pts:
            try:
                model.check(pt.params)
            except ValueError as e:
                vals = ", ".join(f"{p}={pt.params[p]!r}" for p in pt.varied)
                raise ValueError(f"point {pt.id} ({vals or 'base case'}): {e}") from None
        return pts

    @property
    def output_names(self) -> tuple[str, ...] | None:
        """The outputs asked for (None: all of the model's)."""
        return self.outputs


def load_study(path_or_study: "str | Path | Study | Mapping[str, Any]") -> Study:
    """A :class:`Study` from a TOML path, a nested dict, or a Study (returned as is)."""
    if isinstance(path_or_study, Study):
        return path_or_study
    if isinstance(path_or_study, Mapping):
        return Study.from_dict(path_or_study)
    return Study.from_toml(path_or_study)


def _iter_paths(study: Study) -> Iterable[str]:
    yield from study.base
    for v in study.variations:
        yield from (v.ranges if isinstance(v, LatinHypercube) else v.values)
