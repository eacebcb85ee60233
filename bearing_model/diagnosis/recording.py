"""Read and write recording sets (``/work/shared/recording-format.md``, version 1).

A recording set is a folder of runs; a run is ``<run>.csv`` (signals) + ``<run>.json``
(what was run and how it was measured). :func:`read_recording_set` applies every rule of
the format and raises :class:`RecordingError` naming the file, the field or line, and what
was expected; tolerated departures (unknown columns, a few missing samples, undescribed
columns) are returned as ``Run.warnings``. :func:`write_run` is the writer the benchmark uses.
"""
from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["FORMAT", "STANDARD_CHANNELS", "CONDITION_KEYS", "RecordingError", "Run", "read_run",
           "read_recording_set", "write_run", "spec_for_run", "operating_point_for_run"]

FORMAT = "bearing-recording/1"
#: standard channel -> SI unit (recording-format.md table)
STANDARD_CHANNELS = {
    "cage_y": "m", "cage_z": "m", "cage_speed": "rad/s", "shaft_speed": "rad/s", "friction_torque": "N m",
    "outer_ring_accel_y": "m/s^2", "outer_ring_accel_z": "m/s^2", "temperature": "K",
}
#: required condition keys (the suffix names the unit)
CONDITION_KEYS = {"shaft_speed_rpm": "rev/min", "axial_load_N": "N", "radial_load_N": "N",
                  "ambient_temperature_K": "K"}
_REQUIRED_TOP = ("format", "bearing", "conditions", "sample_rate_Hz", "channels")
_DESIGNATIONS = ("7204AC",)
_GRID_RTOL = 1e-6  # relative departure of a time step from the median step still "uniform"


class RecordingError(ValueError):
    """Malformed recording: the message names the file, the field or line, and what was expected."""


@dataclass
class Run:
    """One run of a recording set (all SI).

    Attributes:
        name: the file stem.
        t: sample times [s].
        channels: standard channel name -> samples (missing samples interpolated).
        unknown: columns that are not standard channels (kept, not used).
        meta: the parsed JSON document.
        conditions: the ``conditions`` object (rpm, N, K as the key suffixes say).
        noise_rms: channel -> stated noise RMS (SI) where given.
        bandwidth_hz: channel -> stated sensor cut-off [Hz] where given (``bandwidth_Hz``: the
            -3 dB frequency of a first-order low-pass of the sensor chain; an extension of the
            format, read by :mod:`.bandwidth`).
        warnings: tolerated departures, reported.
    """

    name: str
    t: np.ndarray
    channels: dict
    unknown: dict
    meta: dict
    conditions: dict
    noise_rms: dict = field(default_factory=dict)
    bandwidth_hz: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    csv_path: Path | None = None
    json_path: Path | None = None


def _err(path, where, expected):
    return RecordingError(f"{path}: {where}: {expected}")


def _read_json(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise _err(path, "file", f"cannot be read ({e})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise _err(path, f"line {e.lineno} column {e.colno}", f"valid JSON expected ({e.msg})") from None
    if not isinstance(doc, dict):
        raise _err(path, "top level", "a JSON object expected")
    return doc


def _num(path, where, v, lo=None, hi=None, lo_open=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(path, where, f"a finite number expected, got {v!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise _err(path, where, f"value {v!r} out of range; expected {'>' if lo_open else '>='} {lo:g}")
    if hi is not None and v > hi:
        raise _err(path, where, f"value {v!r} out of range; expected <= {hi:g}")
    return float(v)


def _validate_json(path: Path, doc: dict) -> None:
    for k in _REQUIRED_TOP:
        if k not in doc:
            raise _err(path, f"key '{k}'", f"required key missing (required: {', '.join(_REQUIRED_TOP)})")
    if doc["format"] != FORMAT:
        raise _err(path, "format", f"expected {FORMAT!r}, got {doc['format']!r}")
    b = doc["bearing"]
    if not isinstance(b, dict):
        raise _err(path, "bearing", "an object with 'designation' and 'overrides' expected")
    if "designation" not in b:
        raise _err(path, "bearing.designation", "required key missing")
    if b["designation"] not in _DESIGNATIONS:
        raise _err(path, "bearing.designation", f"one of {list(_DESIGNATIONS)} expected, got {b['designation']!r}")
    ov = b.get("overrides", {})
    if not isinstance(ov, dict):
        raise _err(path, "bearing.overrides", "an object of '<group>.<name>': value expected")
    c = doc["conditions"]
    if not isinstance(c, dict):
        raise _err(path, "conditions", "an object expected")
    for key in list(c):
        for acc in CONDITION_KEYS:
            base = acc.rsplit("_", 1)[0] + "_"
            if key != acc and key.startswith(base):
                raise _err(path, f"conditions.{key}", f"unit not accepted; use '{acc}' (in {CONDITION_KEYS[acc]})")
    for acc in CONDITION_KEYS:
        if acc not in c:
            raise _err(path, f"conditions.{acc}", f"required key missing (in {CONDITION_KEYS[acc]})")
    _num(path, "conditions.shaft_speed_rpm", c["shaft_speed_rpm"], 0.0, 60000.0)
    _num(path, "conditions.axial_load_N", c["axial_load_N"], 0.0, 20000.0, lo_open=True)
    _num(path, "conditions.radial_load_N", c["radial_load_N"], 0.0, 20000.0)
    _num(path, "conditions.ambient_temperature_K", c["ambient_temperature_K"], 4.0, 500.0)
    if "atmosphere" in c and not isinstance(c["atmosphere"], str):
        raise _err(path, "conditions.atmosphere", f"a gas name string expected (default 'N2'), got {c['atmosphere']!r}")
    if c.get("atmosphere", "N2") != "N2":
        raise _err(path, "conditions.atmosphere", f"only 'N2' is modelled, got {c['atmosphere']!r}")
    _num(path, "sample_rate_Hz", doc["sample_rate_Hz"], 0.0, None, lo_open=True)
    chans = doc["channels"]
    if not isinstance(chans, dict) or not chans:
        raise _err(path, "channels", "a non-empty object channel -> {unit, sensor, noise_rms} expected")
    for name, d in chans.items():
        if not isinstance(d, dict):
            raise _err(path, f"channels.{name}", "an object with 'unit' expected")
        if "unit" not in d:
            raise _err(path, f"channels.{name}.unit", "required key missing")
        if name in STANDARD_CHANNELS and d["unit"] != STANDARD_CHANNELS[name]:
            raise _err(path, f"channels.{name}.unit", f"expected {STANDARD_CHANNELS[name]!r}, got {d['unit']!r}")
        if "noise_rms" in d:
            _num(path, f"channels.{name}.noise_rms", d["noise_rms"], 0.0)
        if "bandwidth_Hz" in d:
            _num(path, f"channels.{name}.bandwidth_Hz", d["bandwidth_Hz"], 0.0, None, lo_open=True)
    if "uniform_sampling" in doc and not isinstance(doc["uniform_sampling"], bool):
        raise _err(path, "uniform_sampling", f"true or false expected, got {doc['uniform_sampling']!r}")


def _read_csv(path: Path):
    try:
        fh = path.open(newline="", encoding="utf-8")
    except OSError as e:
        raise _err(path, "file", f"cannot be read ({e})") from None
    with fh:
        rd = csv.reader(fh)
        try:
            header = next(rd)
        except StopIteration:
            raise _err(path, "line 1", "a header row starting with 'time' expected; the file is empty") from None
        header = [h.strip() for h in header]
        if not header or header[0] != "time":
            raise _err(path, "line 1", f"first column 'time' expected, got {header[0] if header else ''!r}")
        if len(set(header)) != len(header):
            dup = sorted({h for h in header if header.count(h) > 1})
            raise _err(path, "line 1", f"duplicate column names {dup}")
        for h in header:
            if "[" in h or "(" in h or not h:
                raise _err(path, "line 1", f"column name {h!r}: a bare channel name expected (no units in the header)")
        ncol = len(header)
        rows = []
        for i, row in enumerate(rd, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != ncol:
                raise _err(path, f"line {i}", f"{ncol} comma-separated fields expected, got {len(row)}")
            vals = []
            for j, cell in enumerate(row):
                s = cell.strip()
                if s == "":
                    if j == 0:
                        raise _err(path, f"line {i}, column 'time'", "a time value expected, got an empty cell")
                    vals.append(math.nan)
                    continue
                try:
                    v = float(s)
                except ValueError:
                    raise _err(path, f"line {i}, column '{header[j]}'", f"a number expected, got {s!r}") from None
                if not math.isfinite(v):
                    raise _err(path, f"line {i}, column '{header[j]}'", f"a finite number expected, got {s!r}")
                vals.append(v)
            rows.append(vals)
    if len(rows) < 2:
        raise _err(path, "data", f"at least 2 data rows expected, got {len(rows)}")
    return header, np.array(rows, dtype=float)


def read_run(json_path: str | Path, csv_path: str | Path | None = None) -> Run:
    """Read and validate one run (``<run>.json`` + ``<run>.csv``)."""
    jp = Path(json_path)
    cp = Path(csv_path) if csv_path is not None else jp.with_suffix(".csv")
    doc = _read_json(jp)
    _validate_json(jp, doc)
    if not cp.exists():
        raise _err(cp, "file", f"the CSV of run {jp.stem!r} is missing (expected beside {jp.name})")
    header, data = _read_csv(cp)
    warnings: list[str] = []
    t = data[:, 0]
    dt = np.diff(t)
    bad = np.nonzero(dt <= 0)[0]
    if bad.size:
        i = int(bad[0])
        raise _err(cp, f"line {i + 3}, column 'time'",
                   f"strictly increasing time expected; {t[i + 1]!r} follows {t[i]!r}")
    uniform = doc.get("uniform_sampling", True)
    if uniform:
        med = float(np.median(dt))
        dev = np.abs(dt - med) > _GRID_RTOL * med + 1e-15 * np.abs(t[1:])
        if np.any(dev):
            i = int(np.nonzero(dev)[0][0])
            raise _err(cp, f"line {i + 3}, column 'time'",
                       f"uniform sampling expected (step {med:.15g} s), got a step of {dt[i]:.15g} s; "
                       "set \"uniform_sampling\": false in the JSON for a non-uniform grid")
        fs = 1.0 / med
        if abs(fs - doc["sample_rate_Hz"]) > 1e-3 * doc["sample_rate_Hz"]:
            raise _err(jp, "sample_rate_Hz", f"{doc['sample_rate_Hz']!r} Hz stated but the CSV time grid is "
                                               f"{fs:.6g} Hz; expected them to agree within 0.1 %")
    chans_doc = doc["channels"]
    for name in chans_doc:
        if name not in header:
            raise _err(jp, f"channels.{name}", f"described channel is absent from {cp.name} "
                                               f"(columns: {', '.join(header[1:])})")
    channels, unknown = {}, {}
    n = t.size
    allowed_missing = max(5, int(math.floor(0.001 * n)))
    for j, name in enumerate(header[1:], start=1):
        col = data[:, j].copy()
        miss = np.isnan(col)
        nm = int(miss.sum())
        if nm > allowed_missing:
            first = int(np.nonzero(miss)[0][0]) + 2
            raise _err(cp, f"column '{name}'", f"{nm} missing samples (first at line {first}); at most "
                                               f"{allowed_missing} (0.1 % of {n}, never fewer than 5) tolerated")
        if nm == n:
            raise _err(cp, f"column '{name}'", "all samples missing")
        if nm:
            col[miss] = np.interp(t[miss], t[~miss], col[~miss])
            warnings.append(f"{cp.name}: column '{name}': {nm} missing samples filled by linear interpolation")
        if name in STANDARD_CHANNELS:
            channels[name] = col
            if name not in chans_doc:
                warnings.append(f"{cp.name}: column '{name}' is not described in {jp.name} channels; "
                                f"unit assumed {STANDARD_CHANNELS[name]}")
        else:
            unknown[name] = col
            warnings.append(f"{cp.name}: column '{name}' is not a standard channel; kept, not used")
    noise = {k: float(v["noise_rms"]) for k, v in chans_doc.items() if "noise_rms" in v}
    bandwidth = {k: float(v["bandwidth_Hz"]) for k, v in chans_doc.items() if "bandwidth_Hz" in v}
    return Run(name=jp.stem, t=t, channels=channels, unknown=unknown, meta=doc, conditions=dict(doc["conditions"]),
               noise_rms=noise, bandwidth_hz=bandwidth, warnings=warnings, csv_path=cp, json_path=jp)


def read_recording_set(folder: str | Path) -> list[Run]:
    """Read every run of a recording set folder, sorted by name."""
    f = Path(folder)
    if not f.is_dir():
        raise RecordingError(f"{f}: folder: a recording-set folder expected (it does not exist or is not a folder)")
    jsons = {p.stem: p for p in f.glob("*.json")}
    csvs = {p.stem: p for p in f.glob("*.csv")}
    for stem in sorted(set(csvs) - set(jsons)):
        raise _err(csvs[stem], "file", f"no {stem}.json beside it; each run needs <run>.csv and <run>.json")
    runs = []
    for stem in sorted(jsons):
        if stem == "verdict" or stem.startswith("_"):
            continue
        runs.append(read_run(jsons[stem], csvs.get(stem, jsons[stem].with_suffix(".csv"))))
    if not runs:
        raise RecordingError(f"{f}: folder: at least one run (<run>.csv + <run>.json) expected, found none")
    return runs


def spec_for_run(run: Run):
    """The nominal :class:`BearingSpec` of a run: 7204AC defaults, the overrides, the ambient
    temperature as the operating temperature."""
    from ..parameters import BearingSpec

    ov = dict(run.meta["bearing"].get("overrides", {}))
    ov["environment.temperature"] = float(run.conditions["ambient_temperature_K"])
    try:
        return BearingSpec().replace(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in ov.items()})
    except (ValueError, TypeError) as e:
        raise _err(run.json_path, "bearing.overrides", f"parameter names of the model expected ({e})") from None


def operating_point_for_run(run: Run):
    """The :class:`OperatingPoint` of a run's conditions."""
    from ..parameters import OperatingPoint

    c = run.conditions
    return OperatingPoint.from_rpm(float(c["shaft_speed_rpm"]), float(c["axial_load_N"]), float(c["radial_load_N"]))


def write_run(folder: str | Path, name: str, t: np.ndarray, channels: dict, conditions: dict,
              channel_info: dict | None = None, overrides: dict | None = None, notes: str = "",
              extra: dict | None = None) -> tuple[Path, Path]:
    """Write ``<folder>/<name>.csv`` and ``.json`` in the recording format.

    Args:
        t: sample times [s], uniform.
        channels: standard channel name -> samples (SI).
        conditions: the ``conditions`` object (shaft_speed_rpm, axial_load_N, radial_load_N,
            ambient_temperature_K[, atmosphere]).
        channel_info: channel -> extra description (``sensor``, ``noise_rms``).
        overrides: ``bearing.overrides``.
        extra: further top-level keys (kept and ignored by the reader).
    """
    if not re.fullmatch(r"[A-Za-z0-9_.\-]+", name):
        raise ValueError(f"run name {name!r}: letters, digits, '_', '-', '.' expected")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    t = np.asarray(t, float)
    names = list(channels)
    for k in names:
        if k not in STANDARD_CHANNELS:
            raise ValueError(f"channel {k!r}: one of {sorted(STANDARD_CHANNELS)} expected")
        if np.asarray(channels[k]).shape != t.shape:
            raise ValueError(f"channel {k!r}: {np.asarray(channels[k]).shape} samples, expected {t.shape}")
    cp = folder / f"{name}.csv"
    mat = np.column_stack([t] + [np.asarray(channels[k], float) for k in names])
    with cp.open("w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(["time"] + names) + "\n")
        np.savetxt(fh, mat, delimiter=",", fmt="%.15g")
    info = channel_info or {}
    doc = {"format": FORMAT, "bearing": {"designation": "7204AC", "overrides": overrides or {}},
           "conditions": conditions, "sample_rate_Hz": float(round(1.0 / np.median(np.diff(t)), 6)),
           "channels": {k: {"unit": STANDARD_CHANNELS[k], **info.get(k, {})} for k in names}, "notes": notes}
    if extra:
        doc.update(extra)
    jp = folder / f"{name}.json"
    jp.write_text(json.dumps(doc, indent=2), encoding="utf-8")
    return cp, jp
