"""Engine runs for the diagnosis, as recorded channels, with an on-disk cache.

:func:`simulate_channels` runs :func:`bearing_model.simulate.simulate` from the static start
for ``startup + window`` seconds and returns the last ``window`` seconds as the channels of
the recording format (recording-format.md), in SI:

* ``cage_y``, ``cage_z`` [m], ``cage_speed``, ``shaft_speed`` [rad/s], ``friction_torque`` [N m];
* ``outer_ring_accel_y/z`` [m/s^2]: the engine has no housing, so the housing acceleration
  is taken as a = -(F - mean F) / m_h from the bearing reaction on the inner ring F
  (``ring_Fy``, ``ring_Fz``; the outer ring carries -F), for a rigid housing of mass
  ``HOUSING_MASS`` = 1.0 kg on a mount much softer than the frequencies of interest (a
  choice, stated in the report); the static part is carried by the mount, so it is removed.
* ``temperature`` [K]: the spec's environment temperature (constant).

Runs are keyed by a hash of (spec, operating point, durations, settings, the engine's source
files) and stored as
``.npz`` in the cache folder, so a nominal run or a candidate template is computed once and
reused across recording sets and benchmark cases (the engine is deterministic).
"""
from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import uuid
from pathlib import Path

import numpy as np

from ..parameters import BearingSpec, OperatingPoint
from ..simulate import SimulationSettings, simulate

__all__ = ["HOUSING_MASS", "STARTUP", "simulate_channels", "default_cache_dir", "prefetch", "first_order_lowpass", "sensor_chain"]

HOUSING_MASS = 1.0  #: rigid housing mass for the acceleration proxy [kg] (choice)
STARTUP = 0.02  #: start-up discarded before the analysed window [s]
OUTPUT_INTERVAL = 2.0e-5  #: engine output spacing = 50 kHz sampling [s]


def default_cache_dir() -> Path:
    """``$BEARING_DIAGNOSIS_CACHE`` or ``~/.cache/bearing_model/diagnosis``."""
    p = os.environ.get("BEARING_DIAGNOSIS_CACHE")
    return Path(p) if p else Path.home() / ".cache" / "bearing_model" / "diagnosis"


_ENGINE_FILES = ("kernels.py", "model.py", "simulate.py", "integrate.py", "parameters.py", "state.py", "hertz.py",
                 "traction.py", "thermal.py", "quasistatic.py")
_FINGERPRINT: str | None = None


def engine_fingerprint() -> str:
    """Hash of the engine's source files: a cached run is reused only with the same engine."""
    global _FINGERPRINT
    if _FINGERPRINT is None:
        h = hashlib.sha1()
        root = Path(__file__).resolve().parent.parent
        for name in _ENGINE_FILES:
            f = root / name
            if f.exists():
                h.update(f.read_bytes())
        _FINGERPRINT = h.hexdigest()[:16]
    return _FINGERPRINT


@functools.lru_cache(maxsize=256)
def _lowpass_coefficients(fs: float, fc: float) -> tuple:
    """(b, a) of the bilinear transform of 1 / (1 + s / (2 pi fc)) at ``fs`` [Hz] (designed
    once per cut-off: the cut-off profile filters every run at the same few)."""
    from scipy.signal import bilinear

    return bilinear([1.0], [1.0 / (2 * math.pi * fc), 1.0], fs)


def first_order_lowpass(x: np.ndarray, fs: float, fc: float) -> np.ndarray:
    """A first-order sensor low-pass of cut-off ``fc`` [Hz] on samples at ``fs`` [Hz] (bilinear
    transform of 1 / (1 + s / (2 pi fc))), started at rest on the first sample."""
    from scipy.signal import lfilter

    b, a = _lowpass_coefficients(float(fs), float(fc))
    return lfilter(b, a, x - x[0]) + x[0]


def sensor_chain(t: np.ndarray, channels: dict, names, fs: float, fc: float, gains: dict, offsets: dict,
                 runout: float, runout_phase: float, noise: dict, rng: np.random.Generator,
                 fc_by_channel: dict | None = None) -> dict:
    """Engine channels as a sensor records them, channel by channel in the order of ``names``:
    first-order low-pass at ``fc`` [Hz] (``fc_by_channel[name]`` where given), gain, offset, a
    y-probe runout of amplitude ``runout`` [m] at 1x cage (phase integrated from the
    ``cage_speed`` channel over ``t`` [s]), white noise of RMS ``noise[name]`` (0 where absent)
    drawn from ``rng``."""
    cs = channels["cage_speed"]
    th_c = np.concatenate([[0.0], np.cumsum(0.5 * (cs[1:] + cs[:-1]) * np.diff(t))])
    out = {}
    for name in names:
        x = first_order_lowpass(np.asarray(channels[name], float), fs, (fc_by_channel or {}).get(name, fc))
        x = x * gains.get(name, 1.0) + offsets.get(name, 0.0)
        if name == "cage_y":
            x = x + runout * np.cos(th_c + runout_phase)
        out[name] = x + noise.get(name, 0.0) * rng.standard_normal(x.size)
    return out


def _key(spec: BearingSpec, op: OperatingPoint, startup: float, window: float, settings: SimulationSettings) -> str:
    import dataclasses

    d = {"spec": spec.to_dict(), "op": op.to_dict(), "startup": round(startup, 9), "window": round(window, 9),
         "settings": dataclasses.asdict(settings), "v": 2, "engine": engine_fingerprint()}
    return hashlib.sha1(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:20]


def simulate_channels(spec: BearingSpec, op: OperatingPoint, window: float, startup: float = STARTUP,
                      settings: SimulationSettings | None = None, cache_dir: str | Path | None = None) -> dict:
    """Channels of the last ``window`` s of a run of ``startup + window`` s (see module doc).

    Returns a dict: ``t`` [s] (from 0 at the start of the window) and one array per channel,
    plus ``status`` (the engine's status string) under ``"_status"``.
    """
    settings = settings or SimulationSettings(output_interval=OUTPUT_INTERVAL)
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    key = _key(spec, op, startup, window, settings)
    f = cache / f"{key}.npz"
    if f.exists():
        with np.load(f) as z:
            out = {k: z[k] for k in z.files}
        out["_status"] = str(out["_status"])
        return out
    r = simulate(spec, op, startup + window, mode="load", settings=settings)
    s = r.series
    sel = r.t >= startup - 1e-12
    t = r.t[sel] - r.t[sel][0]
    out = {"t": t}
    for ch in ("cage_y", "cage_z", "cage_speed", "shaft_speed", "friction_torque"):
        out[ch] = np.asarray(s[ch][sel], float)
    for ax in ("y", "z"):
        F = np.asarray(s[f"ring_F{ax}"][sel], float)
        out[f"outer_ring_accel_{ax}"] = -(F - F.mean()) / HOUSING_MASS
    out["temperature"] = np.full(t.size, spec.environment.temperature)
    out["_status"] = np.array(r.status)
    cache.mkdir(parents=True, exist_ok=True)
    # a temporary name of this writer's own: two processes that compute the same run at once
    # (benchmark workers sharing templates) must not rename each other's file away
    tmp = cache / f"{key}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp.npz"
    np.savez(tmp, **out)
    os.replace(tmp, f)
    out["_status"] = str(r.status)
    return out


def _prefetch_one(job):
    spec, op, window, startup, settings, cache_dir = job
    try:
        simulate_channels(spec, op, window, startup, settings, cache_dir)
    except ValueError:  # an invalid spec: the caller meets it again (and skips it) when it asks
        pass
    return None


def prefetch(jobs, cache_dir=None, workers: int | None = None) -> int:
    """Compute the engine runs ``jobs`` (tuples (spec, op, window), or (spec, op, window,
    settings) for other than the default settings) that are not cached yet on ``workers``
    processes, so that the caller's own ``simulate_channels`` calls then read them.

    Serial callers (``workers`` None or 1, e.g. a benchmark case already running in a study
    worker) skip this. Returns the number of runs computed here."""
    if not workers or workers <= 1:
        return 0
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    default = SimulationSettings(output_interval=OUTPUT_INTERVAL)
    todo, seen = [], set()
    for job in jobs:
        spec, op, window = job[:3]
        settings = job[3] if len(job) > 3 and job[3] is not None else default
        key = _key(spec, op, STARTUP, window, settings)
        if key in seen or (cache / f"{key}.npz").exists():
            continue
        seen.add(key)
        todo.append((spec, op, window, STARTUP, settings, str(cache)))
    if len(todo) < 2:
        return 0
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from ..studies.runner import _thread_env

    with _thread_env(), ProcessPoolExecutor(min(workers, len(todo)), mp_context=mp.get_context("spawn")) as ex:
        list(ex.map(_prefetch_one, todo, chunksize=max(1, len(todo) // (4 * workers))))
    return len(todo)
