"""Simulation result container: time series with units, parameters and status.

A :class:`Result` is what the dynamics engine returns and what the stability metrics
(:mod:`bearing_model.stability`), the plots (:mod:`bearing_model.plots`) and the CLI consume.
Everything is SI; every per-ball array is 0-based in the ball index ``j`` (shape ``(n, Z)``).

Storage format (``Result.save``): one self-contained ``<path>.npz`` holding the arrays
(``t`` and ``series__<name>``) and a JSON document under the key ``__meta__`` with
``units``, ``descriptions``, ``params``, ``status`` and ``meta``. Loading needs no pickle.
"""
from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, NamedTuple

import numpy as np

__all__ = ["SeriesSpec", "SERIES", "Result", "FORMAT_NAME", "FORMAT_VERSION"]

FORMAT_NAME = "bearing_model.Result"
FORMAT_VERSION = 1

_SERIES_PREFIX = "series__"
_META_KEY = "__meta__"

SCALAR = "scalar"
PER_BALL = "per_ball"


class SeriesSpec(NamedTuple):
    """Unit, description and shape kind of a standard series.

    ``kind`` is ``"scalar"`` (shape ``(n,)``) or ``"per_ball"`` (shape ``(n, Z)``).
    """

    unit: str
    description: str
    kind: str


# Standard series the engine fills. Axis convention: x is the bearing axis, y and z radial;
# positions are measured from the bearing axis in the inertial frame.
SERIES: dict[str, SeriesSpec] = {
    "cage_x": SeriesSpec("m", "cage centre axial position", SCALAR),
    "cage_y": SeriesSpec("m", "cage centre radial position y, from the bearing axis", SCALAR),
    "cage_z": SeriesSpec("m", "cage centre radial position z, from the bearing axis", SCALAR),
    "cage_vy": SeriesSpec("m/s", "cage centre velocity y", SCALAR),
    "cage_vz": SeriesSpec("m/s", "cage centre velocity z", SCALAR),
    "cage_speed": SeriesSpec("rad/s", "cage angular speed about the bearing axis", SCALAR),
    "cage_slip": SeriesSpec("-", "cage slip 1 - cage_speed/epicyclic_cage_speed", SCALAR),
    "cage_tilt_y": SeriesSpec("rad", "cage tilt angle about y", SCALAR),
    "cage_tilt_z": SeriesSpec("rad", "cage tilt angle about z", SCALAR),
    "ball_orbital_speed": SeriesSpec("rad/s", "ball orbital (revolution) speed about the bearing axis", PER_BALL),
    "ball_spin_speed": SeriesSpec("rad/s", "ball spin speed about its own centre (magnitude)", PER_BALL),
    "Qi": SeriesSpec("N", "ball-inner raceway normal contact force", PER_BALL),
    "Qo": SeriesSpec("N", "ball-outer raceway normal contact force", PER_BALL),
    "alpha_i": SeriesSpec("rad", "inner raceway contact angle", PER_BALL),
    "alpha_o": SeriesSpec("rad", "outer raceway contact angle", PER_BALL),
    "pocket_force": SeriesSpec("N", "ball-cage pocket normal force", PER_BALL),
    "pocket_friction": SeriesSpec("N", "ball-cage pocket friction force", PER_BALL),
    "land_force": SeriesSpec("N", "cage-guide land (inner ring) normal force", SCALAR),
    "land_friction": SeriesSpec("N", "cage-guide land friction force", SCALAR),
    "friction_torque": SeriesSpec("N m", "friction torque on the outer ring about the bearing axis", SCALAR),
    "drive_torque": SeriesSpec("N m", "torque needed to drive the inner ring about the bearing axis", SCALAR),
    "ring_Fx": SeriesSpec("N", "bearing reaction force on the inner ring, axial x", SCALAR),
    "ring_Fy": SeriesSpec("N", "bearing reaction force on the inner ring, radial y", SCALAR),
    "ring_Fz": SeriesSpec("N", "bearing reaction force on the inner ring, radial z", SCALAR),
    "ring_My": SeriesSpec("N m", "bearing reaction moment on the inner ring about y", SCALAR),
    "ring_Mz": SeriesSpec("N m", "bearing reaction moment on the inner ring about z", SCALAR),
    "ring_x": SeriesSpec("m", "inner ring centre axial displacement", SCALAR),
    "ring_y": SeriesSpec("m", "inner ring centre radial displacement y", SCALAR),
    "ring_z": SeriesSpec("m", "inner ring centre radial displacement z", SCALAR),
    "ring_ty": SeriesSpec("rad", "inner ring tilt about y", SCALAR),
    "ring_tz": SeriesSpec("rad", "inner ring tilt about z", SCALAR),
    "shaft_speed": SeriesSpec("rad/s", "inner ring (shaft) angular speed", SCALAR),
    "work_in": SeriesSpec("J", "cumulative work done by the drive on the inner ring", SCALAR),
    "work_dissipated": SeriesSpec("J", "cumulative energy dissipated by friction and damping", SCALAR),
    "kinetic_energy": SeriesSpec("J", "kinetic energy of balls and cage", SCALAR),
    "potential_energy": SeriesSpec("J", "elastic energy stored in the contacts", SCALAR),
}


def _to_jsonable(obj: Any, where: str) -> Any:
    """Convert numpy scalars/arrays, tuples and paths to plain JSON types (recursively).

    Raises ValueError naming the offending key path when something cannot be converted.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, float)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return _to_jsonable(obj.tolist(), where)
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise ValueError(f"{where}: key {k!r} must be a str for JSON storage")
            out[k] = _to_jsonable(v, f"{where}[{k!r}]")
        return out
    if isinstance(obj, (list, tuple)):
        return [_to_jsonable(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise ValueError(f"{where} = {obj!r} (type {type(obj).__name__}) is not JSON-serialisable; "
                     "allowed: None, bool, int, float, str, list, dict and numpy scalars/arrays")


def _npz_path(path: str | Path) -> Path:
    p = Path(path)
    return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")


@dataclass
class Result:
    """Time history of one simulation run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Output times [s], strictly increasing.
    series : dict[str, ndarray]
        Named series, each of shape ``(n,)`` or ``(n, Z)`` (per ball). Standard names, units
        and shapes are listed in :data:`SERIES`.
    units : dict[str, str]
        Unit of each series; filled from :data:`SERIES` for standard names. A non-standard
        series must be given a unit here.
    descriptions : dict[str, str]
        Description of each series; filled from :data:`SERIES` for standard names.
    params : dict
        Nested, JSON-serialisable run parameters (geometry, loads, speeds, ...).
    status : str
        ``"ok"`` or a message, e.g. ``"diverged at t=1.2e-3 s: ..."``; the arrays then hold
        the samples up to the failure.
    meta : dict
        JSON-serialisable scalars, e.g. ``epicyclic_cage_speed`` [rad/s],
        ``pocket_clearance`` [m, diametral], ``guide_clearance`` [m, diametral],
        ``n_balls``, ``shaft_speed`` [rad/s], ``wall_time`` [s].
    """

    t: np.ndarray
    series: dict[str, np.ndarray] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    descriptions: dict[str, str] = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    status: str = "ok"
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1:
            raise ValueError(f"t must be 1-D, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValueError("t must be finite (found NaN or inf)")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            i = int(np.argmin(np.diff(t)))
            raise ValueError(f"t must be strictly increasing; t[{i}]={t[i]!r} >= t[{i + 1}]={t[i + 1]!r}")
        self.t = t
        n = t.size
        series = {}
        for name, arr in self.series.items():
            a = np.asarray(arr)
            if a.ndim not in (1, 2) or a.shape[0] != n:
                raise ValueError(f"series {name!r} has shape {a.shape}; allowed (n,) or (n, Z) with n = len(t) = {n}")
            spec = SERIES.get(name)
            if spec is not None:
                want = 1 if spec.kind == SCALAR else 2
                if a.ndim != want:
                    raise ValueError(f"series {name!r} has shape {a.shape}; standard kind {spec.kind!r} "
                                     f"needs {'(n,)' if want == 1 else '(n, Z)'}")
            series[name] = a
        self.series = series
        units = dict(self.units)
        descriptions = dict(self.descriptions)
        for name in series:
            spec = SERIES.get(name)
            if name not in units:
                if spec is None:
                    raise ValueError(f"series {name!r} is not a standard series; give its unit in units[{name!r}]")
                units[name] = spec.unit
            if name not in descriptions:
                descriptions[name] = spec.description if spec is not None else ""
        self.units = units
        self.descriptions = descriptions
        if not isinstance(self.status, str):
            raise ValueError(f"status must be a str, got {self.status!r}")

    # ------------------------------------------------------------------ access
    def __getitem__(self, name: str) -> np.ndarray:
        """Series ``name`` (``"t"`` gives the time vector)."""
        if name == "t":
            return self.t
        try:
            return self.series[name]
        except KeyError:
            raise KeyError(f"no series {name!r} in this result; available: {sorted(self.series)}") from None

    def __contains__(self, name: object) -> bool:
        return name == "t" or name in self.series

    @property
    def names(self) -> list[str]:
        """Names of the series held, in insertion order."""
        return list(self.series)

    @property
    def ok(self) -> bool:
        """True when the run finished normally (``status == "ok"``)."""
        return self.status == "ok"

    def unit(self, name: str) -> str:
        """Unit of series ``name`` (``"s"`` for ``"t"``)."""
        if name == "t":
            return "s"
        self[name]  # raises KeyError with the list of names
        return self.units[name]

    # ------------------------------------------------------------------ slicing
    def window(self, t0: float, t1: float) -> "Result":
        """New Result with the samples ``t0 <= t <= t1`` [s] (arrays copied).

        ``meta`` gains ``window_start`` and ``window_end`` [s]. Raises ValueError when
        ``t0 >= t1`` or when no sample lies in the window.
        """
        t0 = float(t0)
        t1 = float(t1)
        if not (math.isfinite(t0) and math.isfinite(t1)) or t0 >= t1:
            raise ValueError(f"window needs finite t0 < t1, got t0={t0!r}, t1={t1!r}")
        mask = (self.t >= t0) & (self.t <= t1)
        if not np.any(mask):
            span = (float(self.t[0]), float(self.t[-1])) if self.t.size else None
            raise ValueError(f"window [{t0!r}, {t1!r}] s holds no sample; result spans {span} s")
        meta = copy.deepcopy(self.meta)
        meta["window_start"] = t0
        meta["window_end"] = t1
        return Result(
            t=self.t[mask].copy(),
            series={k: v[mask].copy() for k, v in self.series.items()},
            units=dict(self.units),
            descriptions=dict(self.descriptions),
            params=copy.deepcopy(self.params),
            status=self.status,
            meta=meta,
        )

    # ------------------------------------------------------------------ I/O
    def _metadata(self) -> dict:
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "units": _to_jsonable(self.units, "units"),
            "descriptions": _to_jsonable(self.descriptions, "descriptions"),
            "params": _to_jsonable(self.params, "params"),
            "status": self.status,
            "meta": _to_jsonable(self.meta, "meta"),
            "series_order": list(self.series),
        }

    def save(self, path: str | Path, compress: bool = False) -> Path:
        """Write the result to ``<path>.npz`` (suffix added unless present); return the path.

        Arrays are stored losslessly (``numpy.savez``, or ``numpy.savez_compressed`` with
        ``compress``: float time series shrink only ~10-30 % for several times the CPU, which
        a study driver sharing the cores with its workers cannot spare); units, descriptions,
        params, status and meta as a JSON string under the key ``__meta__``.
        Raises ValueError when params or meta are not JSON-serialisable.
        """
        p = _npz_path(path)
        meta_json = json.dumps(self._metadata(), allow_nan=True)
        arrays = {"t": self.t, _META_KEY: np.array(meta_json)}
        for name, arr in self.series.items():
            arrays[_SERIES_PREFIX + name] = arr
        p.parent.mkdir(parents=True, exist_ok=True)
        (np.savez_compressed if compress else np.savez)(p, **arrays)
        return p

    @classmethod
    def load(cls, path: str | Path) -> "Result":
        """Read a result written by :meth:`save` (``path`` with or without ``.npz``)."""
        p = _npz_path(path)
        if not p.exists():
            raise FileNotFoundError(f"no result file {p}")
        with np.load(p, allow_pickle=False) as data:
            if _META_KEY not in data.files:
                raise ValueError(f"{p} is not a {FORMAT_NAME} file (no {_META_KEY!r} entry)")
            md = json.loads(str(data[_META_KEY]))
            if md.get("format") != FORMAT_NAME:
                raise ValueError(f"{p}: format {md.get('format')!r}, expected {FORMAT_NAME!r}")
            if md.get("version", 0) > FORMAT_VERSION:
                raise ValueError(f"{p}: format version {md.get('version')} is newer than supported {FORMAT_VERSION}")
            order = md.get("series_order") or [k[len(_SERIES_PREFIX):] for k in data.files
                                               if k.startswith(_SERIES_PREFIX)]
            series = {name: data[_SERIES_PREFIX + name] for name in order}
            t = data["t"]
        return cls(t=t, series=series, units=md["units"], descriptions=md["descriptions"],
                   params=md["params"], status=md["status"], meta=md["meta"])

    def to_csv(self, path: str | Path, names: Iterable[str] | None = None) -> Path:
        """Write ``t`` and the chosen series (default: all) to a CSV file; return the path.

        Header cells are ``name [unit]``; a per-ball series ``Q`` becomes columns
        ``Q[1] [N]`` ... ``Q[Z] [N]`` (ball numbers are 1-based in user-facing names).
        Values are written with 17 significant digits so they read back exactly.
        """
        names = list(self.series) if names is None else list(names)
        cols = [self.t]
        header = ["t [s]"]
        for name in names:
            if name == "t":
                continue
            arr = self[name]
            unit = self.units[name]
            if arr.ndim == 1:
                cols.append(np.asarray(arr, dtype=float))
                header.append(f"{name} [{unit}]")
            else:
                for j in range(arr.shape[1]):
                    cols.append(np.asarray(arr[:, j], dtype=float))
                    header.append(f"{name}[{j + 1}] [{unit}]")
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        np.savetxt(p, np.column_stack(cols), delimiter=",", header=",".join(header),
                   comments="", fmt="%.17g")
        return p
