"""Cage stability measures (paper Section 4; design notes physics.md section 7).

* :func:`whirl_speed` - translational speed of the cage centre, the "vortex velocity" v_i.
* :func:`whirl_speed_deviation` - sigma_v of Eq. (6), std(v)/mean(v) with the n-1 estimator.
* :func:`whirl_angular_speed` - rate of the orbit angle and the whirl ratio against the cage speed.
* :func:`classify_orbit` - the orbit shape class of Section 4: ``"point"`` (completely stable),
  ``"circle"`` or ``"periodic"`` (stable vortex), ``"polygonal/chaotic"`` (unstable).
* :func:`summarize` - all of the above plus the maximum pocket and land forces for a Result.

Orbit classification criterion (thresholds are the module constants below)
--------------------------------------------------------------------------
The orbit ``s(t) = (y - y_c) + i (z - z_c)`` is taken about its centroid ``(y_c, z_c)``;
``r = |s|``. Samples are resampled to a uniform time grid first if necessary.

1. **point** - ``size_ratio = P95(r) / (clearance / 2) < POINT_SIZE_RATIO``: the centre moves
   less than a few per cent of the radial free play.
2. **polygonal/chaotic (corners)** - the path is smoothed and cut into chords of length
   ``CHORD_SCALE * mean(r)``; the turning angle between consecutive chords per unit arc is the
   local curvature. ``turn_concentration`` is the fraction of the total turning that happens in
   the most curved ``TURN_ARC_FRACTION`` of the arc length: 0.25 for a circle (uniform
   curvature, at any speed), -> 1 for a polygon (straight edges, sharp corners). Above
   ``POLYGON_TURN_CONCENTRATION`` the orbit is polygonal, whether or not it repeats.
3. **circle** - ``radial_cv = std(r)/mean(r) <= CIRCLE_RADIAL_CV``, at least
   ``CIRCLE_MIN_REVOLUTIONS`` revolutions, orbit angle steps reversing in at most
   ``CIRCLE_MAX_REVERSAL`` of the samples and the whirl rate steady:
   ``rate_cv = std(dphi/dt)/|mean(dphi/dt)| <= CIRCLE_RATE_CV``. Speed variations below
   that bound are what sigma_v quantifies; they do not change the shape class.
4. **periodic** - the orbit returns onto itself: the recurrence error
   ``e(tau) = rms(s(t+tau) - s(t)) / (sqrt(2) rms(s))`` (0 for an exact repeat, ~1 for
   unrelated samples) drops below ``PERIODIC_RECURRENCE_ERROR`` for some lag ``tau`` after the
   orbit has first decorrelated (``e >= PERIODIC_DECORRELATION``) and no longer than half the
   window (so at least two repeats are seen). Commensurate multi-frequency orbits (e.g.
   epitrochoids) land here; quasi-periodic (incommensurate) ones do not, unless they come
   back within the threshold inside the window (nearly commensurate).
5. otherwise **polygonal/chaotic**.

Sampling: the shape measures need about 50 or more samples per revolution and, for
"circle"/"periodic", at least one (two) revolutions in the window.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .results import Result

__all__ = [
    "POINT", "CIRCLE", "PERIODIC", "CHAOTIC", "ORBIT_CLASSES", "STABLE_CLASSES",
    "POINT_SIZE_RATIO", "CIRCLE_RADIAL_CV", "CIRCLE_MIN_REVOLUTIONS", "CIRCLE_MAX_REVERSAL",
    "CIRCLE_RATE_CV", "CHORD_SCALE", "TURN_ARC_FRACTION", "POLYGON_TURN_CONCENTRATION",
    "PERIODIC_RECURRENCE_ERROR", "PERIODIC_DECORRELATION", "MIN_ORBIT_SAMPLES",
    "DEFAULT_TRANSIENT_FRACTION", "SUMMARY_FIELDS",
    "OrbitClass", "WhirlAngularSpeed",
    "whirl_speed", "whirl_speed_deviation", "whirl_angular_speed", "orbit_features",
    "classify_orbit", "summarize",
]

POINT = "point"
CIRCLE = "circle"
PERIODIC = "periodic"
CHAOTIC = "polygonal/chaotic"
ORBIT_CLASSES = (POINT, CIRCLE, PERIODIC, CHAOTIC)
#: Classes the paper (Section 4) calls stable: completely stable or stable vortex.
STABLE_CLASSES = (POINT, CIRCLE, PERIODIC)

#: point if the 95th-percentile distance from the orbit centroid is below this fraction of
#: the radial free play (clearance/2).
POINT_SIZE_RATIO = 0.05
#: circle if std(r)/mean(r) about the centroid is at most this (a regular hexagon gives 0.044,
#: an octagon 0.024, but those are caught by the corner test first).
CIRCLE_RADIAL_CV = 0.05
#: circle needs at least this many revolutions of the orbit angle in the window.
CIRCLE_MIN_REVOLUTIONS = 1.0
#: circle allows at most this fraction of orbit-angle steps against the net whirl direction.
CIRCLE_MAX_REVERSAL = 0.05
#: circle needs std/|mean| of the (chord-lag) whirl rate at most this.
CIRCLE_RATE_CV = 0.5
#: chord length for the curvature and rate estimates, as a fraction of the mean orbit radius
#: (0.25 -> about 25 chords per revolution of a circle).
CHORD_SCALE = 0.25
#: the most curved arc fraction over which the turning is summed.
TURN_ARC_FRACTION = 0.25
#: polygonal if more than this fraction of the turning is in TURN_ARC_FRACTION of the arc
#: (circle 0.25-0.30 with noise; regular 3..6-gons 1.0..0.75; octagon 0.58; decagon 0.46).
POLYGON_TURN_CONCENTRATION = 0.6
#: periodic if the recurrence error falls below this (position noise of x % of the orbit
#: radius alone gives about x/100).
PERIODIC_RECURRENCE_ERROR = 0.1
#: the recurrence search starts after the error first reaches this value.
PERIODIC_DECORRELATION = 0.5
#: fewest samples accepted for an orbit classification.
MIN_ORBIT_SAMPLES = 32
#: summarize() discards this leading fraction of the run as start-up transient by default.
DEFAULT_TRANSIENT_FRACTION = 0.3


@dataclass(frozen=True)
class OrbitClass:
    """Orbit class ``label`` (one of :data:`ORBIT_CLASSES`) and the features that decided it.

    ``features`` holds floats (or None where a feature could not be estimated): see
    :func:`orbit_features` for names and units.
    """

    label: str
    features: dict = field(default_factory=dict)

    @property
    def stable(self) -> bool:
        """True for the paper's stable classes (point, circle, periodic)."""
        return self.label in STABLE_CLASSES


@dataclass(frozen=True)
class WhirlAngularSpeed:
    """Orbit-angle rate of the cage centre.

    omega : ndarray (n,) - d(phi)/dt of the unwrapped orbit angle [rad/s]
    mean : float - net angle change / duration [rad/s] (positive = counter-clockwise in y-z)
    ratio : float or None - mean / mean(cage_speed) [-]; None when no cage speed was given
    """

    omega: np.ndarray
    mean: float
    ratio: float | None


# ---------------------------------------------------------------------------- helpers
def _as_1d(name: str, x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return a


def _check_time(t: Any, n_min: int, **arrays: Any) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    t = _as_1d("t", t)
    if t.size < n_min:
        raise ValueError(f"need at least {n_min} samples, got len(t) = {t.size}")
    if not np.all(np.diff(t) > 0):
        raise ValueError("t must be strictly increasing")
    out = {}
    for name, x in arrays.items():
        a = _as_1d(name, x)
        if a.size != t.size:
            raise ValueError(f"len({name}) = {a.size} differs from len(t) = {t.size}")
        out[name] = a
    return t, out


def _uniform(t: np.ndarray, *xs: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Resample onto a uniform grid with the same number of samples, if t is not uniform."""
    dt = np.diff(t)
    if np.ptp(dt) <= 1e-6 * np.mean(dt):
        return t, list(xs)
    tu = np.linspace(t[0], t[-1], t.size)
    return tu, [np.interp(tu, t, x) for x in xs]


def _check_clearance(clearance: Any) -> float:
    try:
        c = float(clearance)
    except (TypeError, ValueError):
        raise ValueError(f"clearance must be a positive number [m], got {clearance!r}") from None
    if not math.isfinite(c) or c <= 0:
        raise ValueError(f"clearance = {clearance!r} m; allowed: finite and > 0 (diametral guide clearance)")
    return c


def _median_chord(s: np.ndarray, k: int) -> float:
    return float(np.median(np.abs(s[k:] - s[:-k])))


def _chord_lag(s: np.ndarray, length: float, k_max: int) -> int:
    """Smallest lag k (samples) whose median chord |s[i+k] - s[i]| reaches ``length``."""
    if k_max < 1 or _median_chord(s, 1) >= length:
        return 1
    lo, hi = 1, 2
    while hi < k_max and _median_chord(s, hi) < length:
        lo, hi = hi, min(2 * hi, k_max)
    if _median_chord(s, hi) < length:
        return hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _median_chord(s, mid) >= length:
            hi = mid
        else:
            lo = mid
    return hi


def _turn_concentration(s: np.ndarray, k: int) -> float | None:
    """Fraction of total turning in the most curved TURN_ARC_FRACTION of the arc length."""
    if k > 1:
        s = np.convolve(s, np.ones(k) / k, mode="valid")  # removes noise below the chord scale
    if s.size <= 2 * k + 2:
        return None
    c = s[k:] - s[:-k]
    a, b = c[:-k], c[k:]
    la, lb = np.abs(a), np.abs(b)
    good = (la > 0) & (lb > 0)
    if np.count_nonzero(good) < 4:
        return None
    a, b, la, lb = a[good], b[good], la[good], lb[good]
    turn = np.abs(np.angle(b / a))
    kappa = turn / (0.5 * (la + lb))  # curvature [1/m]
    w = la  # arc length represented by each sample (up to a common factor k)
    total_turn = float(np.sum(kappa * w))
    if total_turn <= 0:
        return 0.0
    order = np.argsort(-kappa)
    arc = np.cumsum(w[order]) / np.sum(w)
    cum_turn = np.cumsum((kappa * w)[order]) / total_turn
    return float(np.interp(TURN_ARC_FRACTION, np.concatenate(([0.0], arc)), np.concatenate(([0.0], cum_turn))))


def _recurrence_error(s: np.ndarray) -> np.ndarray:
    """e(tau) for tau = 0..n//2 (index = lag in samples), see module docstring."""
    n = s.size
    p = np.abs(s) ** 2
    var = float(np.mean(p))
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    f = np.fft.fft(s, nfft)
    ac = np.fft.ifft(np.conj(f) * f)[: n // 2 + 1]  # ac[tau] = sum_i conj(s_i) s_{i+tau}
    tau = np.arange(n // 2 + 1)
    cs = np.concatenate(([0.0], np.cumsum(p)))
    head = cs[n - tau]            # sum_{i < n - tau} |s_i|^2
    tail = cs[n] - cs[tau]        # sum_{i >= tau} |s_i|^2
    sq = np.maximum(head + tail - 2.0 * ac.real, 0.0) / (n - tau)
    return np.sqrt(sq / (2.0 * var))


# ---------------------------------------------------------------------------- whirl speed
def whirl_speed(t: Any, y: Any = None, z: Any = None, vy: Any = None, vz: Any = None) -> np.ndarray:
    """Whirl (vortex) speed of the cage centre, v_i of Eq. (6) [m/s].

    v = sqrt(vy^2 + vz^2). If ``vy`` and ``vz`` [m/s] are given they are used directly
    (the engine's cage_vy/cage_vz); otherwise the velocities are differentiated from the
    positions ``y``, ``z`` [m] at times ``t`` [s] with second-order central differences
    (``numpy.gradient``, second order also at the ends, non-uniform spacing allowed). Returns shape (n,).
    """
    if vy is not None or vz is not None:
        if vy is None or vz is None:
            raise ValueError("give both vy and vz (or neither, with y and z)")
        _, a = _check_time(t, 1, vy=vy, vz=vz)
        return np.hypot(a["vy"], a["vz"])
    if y is None or z is None:
        raise ValueError("whirl_speed needs positions y and z, or velocities vy and vz")
    t, a = _check_time(t, 3, y=y, z=z)
    return np.hypot(np.gradient(a["y"], t, edge_order=2), np.gradient(a["z"], t, edge_order=2))


def whirl_speed_deviation(v: Any) -> float:
    """sigma_v of Eq. (6): sqrt(sum (v_i - v_m)^2 / (n - 1)) / v_m [-].

    ``v`` [m/s] are the whirl speeds at the sample times (uniform sampling assumed, as in the
    paper). Raises ValueError when n < 3, v is not finite, or the mean v_m <= 0.
    """
    v = _as_1d("v", v)
    if v.size < 3:
        raise ValueError(f"whirl_speed_deviation needs n >= 3 samples, got n = {v.size}")
    vm = float(np.mean(v))
    if not vm > 0:
        raise ValueError(f"mean whirl speed v_m = {vm!r} m/s; sigma_v (Eq. 6) needs v_m > 0")
    return float(np.std(v, ddof=1) / vm)


def whirl_angular_speed(t: Any, y: Any, z: Any, cage_speed: Any = None,
                        center: str | tuple[float, float] = "mean") -> WhirlAngularSpeed:
    """Orbit angle rate of the cage centre and the whirl ratio.

    The orbit angle phi = atan2(z - z_c, y - y_c) is unwrapped and differentiated with
    ``numpy.gradient``. ``center`` is ``"mean"`` (orbit centroid, default), ``"origin"``
    (bearing axis) or a (y_c, z_c) pair [m]. ``cage_speed`` [rad/s] (scalar or (n,)) gives
    ``ratio = mean whirl rate / mean cage speed``; ~1 means the cage centre whirls
    synchronously with the cage rotation.
    """
    t, a = _check_time(t, 3, y=y, z=z)
    y, z = a["y"], a["z"]
    if isinstance(center, str):
        if center == "mean":
            yc, zc = float(np.mean(y)), float(np.mean(z))
        elif center == "origin":
            yc, zc = 0.0, 0.0
        else:
            raise ValueError(f"center = {center!r}; allowed 'mean', 'origin' or a (y, z) pair in m")
    else:
        yc, zc = (float(c) for c in center)
    phi = np.unwrap(np.arctan2(z - zc, y - yc))
    omega = np.gradient(phi, t, edge_order=2)
    mean = float((phi[-1] - phi[0]) / (t[-1] - t[0]))
    ratio = None
    if cage_speed is not None:
        cs = float(np.mean(np.asarray(cage_speed, dtype=float)))
        if not math.isfinite(cs) or cs == 0:
            raise ValueError(f"mean cage_speed = {cs!r} rad/s; allowed finite and non-zero")
        ratio = mean / cs
    return WhirlAngularSpeed(omega=omega, mean=mean, ratio=ratio)


# ---------------------------------------------------------------------------- orbit class
def orbit_features(t: Any, y: Any, z: Any, clearance: float, cage_speed: Any = None) -> dict:
    """Shape features of the cage-centre orbit used by :func:`classify_orbit`.

    Parameters: ``t`` [s], ``y``, ``z`` [m] (n,), ``clearance`` [m] diametral guide clearance
    (radial free play = clearance/2), optional ``cage_speed`` [rad/s] for the whirl ratio.

    Returns a dict (None where not estimable): ``centre_y``, ``centre_z`` [m] orbit centroid;
    ``mean_radius`` [m] mean distance from the centroid; ``size_ratio`` [-] P95 distance /
    (clearance/2); ``radial_cv`` [-]; ``revolutions`` [-] net orbit-angle turns;
    ``reversal_fraction`` [-]; ``whirl_rate`` [rad/s] net angle/duration; ``rate_cv`` [-];
    ``whirl_ratio`` [-] whirl_rate / mean cage speed; ``turn_concentration`` [-];
    ``recurrence_error`` [-]; ``period`` [s] recurrence period; ``chord_lag`` [samples].
    """
    clearance = _check_clearance(clearance)
    t, a = _check_time(t, MIN_ORBIT_SAMPLES, y=y, z=z)
    t, (y, z) = _uniform(t, a["y"], a["z"])
    dt = float(t[1] - t[0])
    yc, zc = float(np.mean(y)), float(np.mean(z))
    s = (y - yc) + 1j * (z - zc)
    r = np.abs(s)
    r_mean = float(np.mean(r))
    f: dict[str, Any] = {
        "centre_y": yc, "centre_z": zc, "mean_radius": r_mean,
        "size_ratio": float(np.percentile(r, 95) / (0.5 * clearance)),
        "radial_cv": None, "revolutions": None, "reversal_fraction": None, "whirl_rate": None,
        "rate_cv": None, "whirl_ratio": None, "turn_concentration": None,
        "recurrence_error": None, "period": None, "chord_lag": None,
    }
    if r_mean <= 0:
        return f
    f["radial_cv"] = float(np.std(r) / r_mean)

    n = s.size
    k = _chord_lag(s, CHORD_SCALE * r_mean, max(1, n // 8))
    f["chord_lag"] = k
    f["turn_concentration"] = _turn_concentration(s, k)

    # Orbit angle about the centroid from the smoothed path (noise below the chord scale removed).
    ss = np.convolve(s, np.ones(k) / k, mode="valid") if k > 1 else s
    phi = np.unwrap(np.angle(ss))
    duration = dt * (ss.size - 1)
    if ss.size > k + 1 and duration > 0:
        net = float(phi[-1] - phi[0])
        f["revolutions"] = abs(net) / (2 * math.pi)
        f["whirl_rate"] = net / duration
        dphi = phi[k:] - phi[:-k]
        sign = 1.0 if net >= 0 else -1.0
        f["reversal_fraction"] = float(np.mean(sign * dphi < 0))
        rate = dphi / (k * dt)
        mean_rate = float(np.mean(rate))
        f["rate_cv"] = float(np.std(rate) / abs(mean_rate)) if mean_rate != 0 else None
        if cage_speed is not None:
            cs = float(np.mean(np.asarray(cage_speed, dtype=float)))
            if math.isfinite(cs) and cs != 0:
                f["whirl_ratio"] = f["whirl_rate"] / cs

    e = _recurrence_error(s)
    above = np.nonzero(e >= PERIODIC_DECORRELATION)[0]
    if above.size:
        start = int(above[0])
        seg = e[start:]
        below = np.nonzero(seg < PERIODIC_RECURRENCE_ERROR)[0]
        if below.size:
            i = start + int(below[0])
            while i + 1 < e.size and e[i + 1] < e[i]:  # walk to the local minimum
                i += 1
        else:
            i = start + int(np.argmin(seg))
        f["recurrence_error"] = float(e[i])
        f["period"] = float(i * dt)
    return f


def _decide(f: dict) -> str:
    if f["size_ratio"] < POINT_SIZE_RATIO or f["radial_cv"] is None:
        return POINT
    tc = f["turn_concentration"]
    if tc is not None and tc > POLYGON_TURN_CONCENTRATION:
        return CHAOTIC
    if (f["radial_cv"] <= CIRCLE_RADIAL_CV
            and f["revolutions"] is not None and f["revolutions"] >= CIRCLE_MIN_REVOLUTIONS
            and f["reversal_fraction"] is not None and f["reversal_fraction"] <= CIRCLE_MAX_REVERSAL
            and f["rate_cv"] is not None and f["rate_cv"] <= CIRCLE_RATE_CV):
        return CIRCLE
    if f["recurrence_error"] is not None and f["recurrence_error"] < PERIODIC_RECURRENCE_ERROR:
        return PERIODIC
    return CHAOTIC


def classify_orbit(t: Any, y: Any, z: Any, clearance: float, cage_speed: Any = None) -> OrbitClass:
    """Classify the cage-centre orbit as in paper Section 4 (criterion: module docstring).

    ``t`` [s], ``y``, ``z`` [m] cage centre (n >= MIN_ORBIT_SAMPLES), ``clearance`` [m]
    diametral guide clearance, optional ``cage_speed`` [rad/s] (scalar or (n,)) for the
    whirl-ratio feature. Returns :class:`OrbitClass`.
    """
    f = orbit_features(t, y, z, clearance, cage_speed)
    return OrbitClass(label=_decide(f), features=f)


# ---------------------------------------------------------------------------- summary
#: Keys of the summarize() dict: unit and meaning.
SUMMARY_FIELDS: dict[str, tuple[str, str]] = {
    "status": ("", "run status of the Result"),
    "settled": ("", "True if the orbit settled (window starts after it), False if it did not, "
                    "None if not checked"),
    "t_start": ("s", "start of the analysis window"),
    "t_end": ("s", "end of the analysis window"),
    "n_samples": ("", "samples in the window"),
    "sigma_v": ("-", "whirl speed deviation ratio, Eq. (6); None if the mean whirl speed is 0"),
    "mean_whirl_speed": ("m/s", "mean translational speed of the cage centre"),
    "orbit_class": ("", "point / circle / periodic / polygonal/chaotic (Section 4)"),
    "orbit_stable": ("", "True for point, circle or periodic"),
    "orbit_features": ("", "features behind orbit_class (see stability.orbit_features)"),
    "mean_orbit_radius": ("m", "mean distance of the cage centre from the bearing axis"),
    "max_orbit_radius": ("m", "max distance of the cage centre from the bearing axis"),
    "mean_orbit_radius_rel": ("-", "mean_orbit_radius / (guide_clearance/2)"),
    "max_orbit_radius_rel": ("-", "max_orbit_radius / (guide_clearance/2)"),
    "whirl_ratio": ("-", "mean orbit angle rate / mean cage speed"),
    "mean_cage_speed": ("rad/s", "mean cage angular speed"),
    "mean_cage_slip": ("-", "mean of 1 - cage_speed/epicyclic_cage_speed"),
    "max_pocket_force": ("N", "max ball-pocket normal force over balls and time"),
    "max_land_force": ("N", "max cage-guide land normal force"),
    "mean_friction_torque": ("N m", "mean friction torque on the outer ring"),
    "mean_drive_torque": ("N m", "mean torque needed to drive the inner ring"),
}


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(float(x)) else None


#: an orbit has settled once its distance from the final orbit centre stays within this
#: fraction of its final mean radius (or of 5 % of the radial guide clearance, if larger)
SETTLE_TOLERANCE = 0.10
#: the settled window must keep at least this fraction of the run
MIN_SETTLED_FRACTION = 0.2


def settled_time(t, y, z, clearance: float) -> float | None:
    """Time [s] after which the cage-centre orbit has settled, or None if it has not.

    An instability that grows from the symmetric start (e.g. the whirl at Fr = 0, which
    spirals out from the axis onto the land) can outlast a fixed transient fraction; Eq. (6)
    is meant for the established motion. The orbit is settled from the first sample after
    which the distance r(t) from the centre of the last 20 % of the run stays within
    SETTLE_TOLERANCE of that window's mean radius (floor: 5 % of the radial guide clearance).
    ``clearance`` is the diametral guide clearance [m].
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    z = np.asarray(z, float)
    n = t.size
    tail = slice(int(0.8 * n), n)
    yc, zc = float(np.mean(y[tail])), float(np.mean(z[tail]))
    r = np.hypot(y - yc, z - zc)
    r_final = float(np.mean(r[tail]))
    band = SETTLE_TOLERANCE * max(r_final, 0.05 * 0.5 * clearance)
    outside = np.nonzero(np.abs(r - r_final) > band)[0]
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    if k >= n or (t[-1] - t[min(k, n - 1)]) < MIN_SETTLED_FRACTION * (t[-1] - t[0]):
        return None
    return float(t[k])


def summarize(result: Result, t_start: float | None = None, t_end: float | None = None,
              settle: bool = True) -> dict:
    """Stability summary of a run over the window ``[t_start, t_end]`` [s].

    By default the first DEFAULT_TRANSIENT_FRACTION (30 %) of the run is discarded as the
    start-up transient (balls and cage accelerating, cage settling on the land), and, with
    ``settle`` (default), also everything before the orbit has settled
    (:func:`settled_time`); the window runs to the last sample. ``settled`` in the summary
    says whether the orbit settled (False: the whole run after 30 % is used and the figures
    describe a motion still developing). Needs series cage_y, cage_z (cage_vy, cage_vz are used for
    the whirl speed when present, else positions are differentiated) and
    ``result.meta["guide_clearance"]`` [m]. Optional series missing from the result give
    None. Keys, units and meanings: :data:`SUMMARY_FIELDS`. JSON-serialisable.
    """
    if not isinstance(result, Result):
        raise ValueError(f"result must be a bearing_model.results.Result, got {type(result).__name__}")
    if result.t.size < MIN_ORBIT_SAMPLES:
        raise ValueError(f"result has {result.t.size} samples; summarize needs at least {MIN_ORBIT_SAMPLES}")
    t_first, t_last = float(result.t[0]), float(result.t[-1])
    settled = None
    if t_start is None:
        t_start = t_first + DEFAULT_TRANSIENT_FRACTION * (t_last - t_first)
        if settle and "cage_y" in result and "cage_z" in result and result.meta.get("guide_clearance"):
            ts = settled_time(result.t, result["cage_y"], result["cage_z"],
                              float(result.meta["guide_clearance"]))
            settled = ts is not None
            if ts is not None and ts > t_start:
                t_start = ts
    if t_end is None:
        t_end = t_last
    t_start, t_end = float(t_start), float(t_end)
    if not (t_first <= t_start < t_end <= t_last):
        raise ValueError(f"analysis window [{t_start!r}, {t_end!r}] s must satisfy "
                         f"{t_first!r} <= t_start < t_end <= {t_last!r} (the run's span)")
    for key in ("cage_y", "cage_z"):
        if key not in result:
            raise ValueError(f"summarize needs series {key!r}; result has {result.names}")
    gc = result.meta.get("guide_clearance")
    if gc is None:
        raise ValueError("summarize needs result.meta['guide_clearance'] [m, diametral]")
    gc = _check_clearance(gc)

    w = result.window(t_start, t_end)
    t, y, z = w.t, w["cage_y"], w["cage_z"]
    if "cage_vy" in w and "cage_vz" in w:
        v = whirl_speed(t, vy=w["cage_vy"], vz=w["cage_vz"])
    else:
        v = whirl_speed(t, y, z)
    try:
        sigma_v = whirl_speed_deviation(v)
    except ValueError:
        sigma_v = None  # v_m = 0: the cage centre does not move (a point orbit)

    cage_speed = w["cage_speed"] if "cage_speed" in w else None
    oc = classify_orbit(t, y, z, gc, cage_speed)
    radius = np.hypot(y, z)

    def opt(name: str, fn) -> float | None:
        return _finite_or_none(fn(w[name])) if name in w else None

    slip = opt("cage_slip", np.mean)
    if slip is None and cage_speed is not None and result.meta.get("epicyclic_cage_speed"):
        slip = _finite_or_none(1.0 - np.mean(cage_speed) / float(result.meta["epicyclic_cage_speed"]))

    return {
        "status": result.status,
        "settled": settled,
        "t_start": t_start,
        "t_end": t_end,
        "n_samples": int(t.size),
        "sigma_v": sigma_v,
        "mean_whirl_speed": float(np.mean(v)),
        "orbit_class": oc.label,
        "orbit_stable": oc.stable,
        "orbit_features": dict(oc.features),
        "mean_orbit_radius": float(np.mean(radius)),
        "max_orbit_radius": float(np.max(radius)),
        "mean_orbit_radius_rel": float(np.mean(radius) / (0.5 * gc)),
        "max_orbit_radius_rel": float(np.max(radius) / (0.5 * gc)),
        "whirl_ratio": oc.features.get("whirl_ratio"),
        "mean_cage_speed": opt("cage_speed", np.mean),
        "mean_cage_slip": slip,
        "max_pocket_force": opt("pocket_force", np.max),
        "max_land_force": opt("land_force", np.max),
        "mean_friction_torque": opt("friction_torque", np.mean),
        "mean_drive_torque": opt("drive_torque", np.mean),
    }
