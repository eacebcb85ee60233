"""On-disk layout of a study: manifest, per-point folders, summary table.

::

    <out_dir>/
      manifest.json            study definition, versions, runs, per-point status
      points/<id>/summary.json params, summary outputs, timing, worker (written last, atomically)
      points/<id>/result.npz   the point's Result (bearing_model.results format), if kept
      points/<id>/error.txt    error and traceback of a failed point
      summary.csv              one row per point: id, status, varied parameters, outputs
      summary.units.json       unit of every column of summary.csv

A point's ``summary.json`` is the durable record that it is done: it is written with
``os.replace`` after its Result file, so a study killed at any instant resumes correctly even
if the manifest (rewritten at most every ``MANIFEST_INTERVAL`` seconds, and at the end) lags.
"""
from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any, Iterable, Mapping

__all__ = ["StudyStore", "package_versions", "atomic_write_json", "STATUSES"]

#: Point states: pending (to run), running (submitted to the executor), done (summary.json
#: written), failed (error and traceback recorded).
STATUSES = ("pending", "running", "done", "failed")
MANIFEST_VERSION = 1
MANIFEST_INTERVAL = 2.0  # s between manifest rewrites while running


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _clean(v: Any) -> Any:
    """JSON-safe: numpy scalars to Python, non-finite floats to None, tuples to lists."""
    if isinstance(v, Mapping):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        try:
            v = v.item()
        except (TypeError, ValueError):
            return str(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return str(v)


def atomic_write_json(path: Path, data: Any) -> None:
    """Write JSON to ``path`` via a temporary file and ``os.replace`` (never half-written)."""
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "w") as f:
        json.dump(_clean(data), f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def package_versions() -> dict[str, str]:
    """Versions of Python, the platform and the packages a result depends on."""
    from importlib import metadata

    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in ("bearing-model", "numpy", "scipy", "numba", "matplotlib", "dask", "distributed", "tqdm"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    try:
        from .. import __version__

        out.setdefault("bearing-model", __version__)
    except ImportError:
        pass
    return out


class StudyStore:
    """The files of one study in ``out_dir``; only the driver process writes them."""

    def __init__(self, out_dir: str | Path):
        self.root = Path(out_dir)
        self.points_dir = self.root / "points"
        self.manifest_path = self.root / "manifest.json"
        self.manifest: dict[str, Any] | None = None
        self._last_write = 0.0

    # ------------------------------------------------------------------ manifest
    def exists(self) -> bool:
        """True when ``out_dir`` already holds a study manifest."""
        return self.manifest_path.exists()

    def read_manifest(self) -> dict[str, Any]:
        """Load ``manifest.json``."""
        with open(self.manifest_path) as f:
            self.manifest = json.load(f)
        return self.manifest

    def create(self, study_dict: dict, study_hash: str, points: Iterable, outputs: dict[str, str],
               units: dict[str, str]) -> dict[str, Any]:
        """Start a new manifest with every point ``pending``."""
        self.root.mkdir(parents=True, exist_ok=True)
        self.points_dir.mkdir(exist_ok=True)
        self.manifest = {
            "format": "bearing_model.study", "version": MANIFEST_VERSION,
            "study": study_dict, "study_hash": study_hash, "created": _now(), "updated": _now(),
            "versions": package_versions(), "outputs": outputs, "parameter_units": units, "runs": [],
            "points": {p.id: {"params": p.params, "varied": list(p.varied), "hash": p.hash, "status": "pending",
                              "error": None, "traceback": None, "elapsed": None, "attempts": 0,
                              "started": None, "finished": None, "worker": None} for p in points},
        }
        self.write_manifest(force=True)
        return self.manifest

    def write_manifest(self, force: bool = False) -> None:
        """Rewrite the manifest (throttled to every ``MANIFEST_INTERVAL`` s unless ``force``)."""
        now = time.monotonic()
        if not force and now - self._last_write < MANIFEST_INTERVAL:
            return
        self.manifest["updated"] = _now()
        atomic_write_json(self.manifest_path, self.manifest)
        self._last_write = now

    def set_status(self, point_id: str, status: str, **fields: Any) -> None:
        """Change a point's status (and fields) in memory; see :meth:`write_manifest`."""
        if status not in STATUSES:
            raise ValueError(f"status {status!r}; allowed {STATUSES}")
        entry = self.manifest["points"][point_id]
        entry["status"] = status
        entry.update(fields)

    # ------------------------------------------------------------------ points
    def point_dir(self, point_id: str) -> Path:
        """Folder of one point."""
        return self.points_dir / point_id

    def point_is_done(self, point_id: str, point_hash: str) -> bool:
        """True when the point's ``summary.json`` exists and belongs to the same parameters."""
        p = self.point_dir(point_id) / "summary.json"
        if not p.exists():
            return False
        try:
            with open(p) as f:
                rec = json.load(f)
        except (OSError, json.JSONDecodeError):
            return False
        return rec.get("hash") == point_hash and rec.get("status") == "done"

    def read_point(self, point_id: str) -> dict[str, Any] | None:
        """The point's ``summary.json`` record, or None."""
        p = self.point_dir(point_id) / "summary.json"
        if not p.exists():
            return None
        with open(p) as f:
            return json.load(f)

    def write_done(self, point_id: str, entry: dict[str, Any], summary: dict, result, elapsed: float,
                   worker: dict) -> None:
        """Write the Result file, then ``summary.json`` (atomically), for a finished point."""
        d = self.point_dir(point_id)
        d.mkdir(parents=True, exist_ok=True)
        result_file = None
        if result is not None:
            result_file = result.save(d / "result.npz").name
        err = d / "error.txt"
        if err.exists():
            err.unlink()
        atomic_write_json(d / "summary.json", {
            "id": point_id, "status": "done", "hash": entry["hash"], "params": entry["params"],
            "summary": summary, "elapsed": elapsed, "worker": worker, "result_file": result_file,
            "finished": _now()})

    def write_failed(self, point_id: str, error: str, tb: str | None) -> None:
        """Write ``error.txt`` for a failed point."""
        d = self.point_dir(point_id)
        d.mkdir(parents=True, exist_ok=True)
        (d / "error.txt").write_text(f"{error}\n\n{tb or ''}")

    # ------------------------------------------------------------------ table
    def write_table(self, outputs: list[str], units: dict[str, str]) -> tuple[Path, Path]:
        """Write ``summary.csv`` (one row per point) and ``summary.units.json``."""
        pts = self.manifest["points"]
        varied: list[str] = []
        for e in pts.values():
            for p in e["varied"]:
                if p not in varied:
                    varied.append(p)
        cols = ["id", "status", *varied, *outputs, "elapsed", "error"]
        rows = []
        for pid, e in pts.items():
            row: dict[str, Any] = {"id": pid, "status": e["status"], "elapsed": e.get("elapsed"),
                                   "error": (e.get("error") or "").splitlines()[0] if e.get("error") else ""}
            for p in varied:
                row[p] = e["params"].get(p)
            if e["status"] == "done":
                rec = self.read_point(pid) or {}
                s = rec.get("summary") or {}
                for o in outputs:
                    row[o] = s.get(o)
            rows.append(row)
        csv_path = self.root / "summary.csv"
        tmp = csv_path.with_name("summary.csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            w.writeheader()
            for r in rows:
                w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
        os.replace(tmp, csv_path)
        unit_map = {"id": "", "status": "", "elapsed": "s (wall time of the point)", "error": ""}
        unit_map.update({p: units.get(p, "") for p in varied})
        unit_map.update({o: units.get(o, "") for o in outputs})
        units_path = self.root / "summary.units.json"
        atomic_write_json(units_path, {c: unit_map.get(c, "") for c in cols})
        return csv_path, units_path
