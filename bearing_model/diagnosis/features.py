"""Signal features in three frames: the cells that ``locate`` scores and ``catalogue`` fits.

A *cell* is (channel, frame, order/band). Frames (diagnosis.md, "Signatures"):

* ``stationary``: the mean (``"DC"``) and the RMS in frequency bands (``"band:lo-hi"`` in Hz).
* ``cage``: complex order coefficients against the cage phase, integrated from the
  *measured* cage speed (the cage slips, so the nominal FTF would smear the orders).
* ``shaft``: complex order coefficients against the shaft phase.

For the cage orbit the complex signal r = cage_y + i cage_z is decomposed with signed orders
(+k forward whirl, -k backward). A runout on one probe (a cage surface that is not round)
appears as equal +1 and -1 components with conjugate phases, c_{+1} = conj(c_{-1}), whatever
the unknown phase origin; ``orbit_fwd1`` is the forward 1x component with that removed,
c_{+1} - conj(c_{-1}) (the runout nuisance removed per run, see compare.py).

Order coefficients use a Hann window in the phase domain (McFadden 1987 synchronous
averaging without resampling): c_k = 2 sum(w x e^{-i k theta}) / sum(w) for real x (a
single-sided amplitude), c_k = sum(w r e^{-i k theta}) / sum(w) for complex r.
The noise level of an order cell is the incoherent level at the half orders k +/- 0.5 in the
same record (the local noise floor, Randall & Antoni 2011); of the DC and band cells it is
the batch-means standard error over 4 blocks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CAGE_ORDERS", "SHAFT_ORDERS", "BANDS", "ORBIT_ORDERS", "FeatureSet", "extract_features",
           "SCALAR_CHANNELS", "channel_unit", "band_limits", "synchronous_orbit"]

#: cage orders scored on scalar channels (1..2Z+2 for Z = 10)
CAGE_ORDERS = tuple(range(1, 23))
#: shaft orders scored
SHAFT_ORDERS = (1, 2, 3, 4)
#: signed cage orders of the orbit r = y + i z
ORBIT_ORDERS = (-3, -2, -1, 1, 2, 3)
#: stationary bands [Hz] (kept below 8 kHz: sensor bandwidths are rarely known better)
BANDS = ((20.0, 500.0), (500.0, 2000.0), (2000.0, 8000.0))
ENV_BAND_HZ = (2000.0, 10000.0)  #: band demodulated for the accelerometers' envelope cells [Hz]
#: channels with order/DC/band features (the orbit is handled apart)
SCALAR_CHANNELS = ("cage_y", "cage_z", "cage_speed", "friction_torque", "outer_ring_accel_y",
                   "outer_ring_accel_z")
_UNITS = {"cage_y": "m", "cage_z": "m", "cage_orbit": "m", "cage_speed": "rad/s", "shaft_speed": "rad/s",
          "friction_torque": "N m", "outer_ring_accel_y": "m/s^2", "outer_ring_accel_z": "m/s^2",
          "temperature": "K"}


def band_limits(order) -> tuple[float, float] | None:
    """(lo, hi) [Hz] of a band cell's order label ``"band:lo-hiHz"``; None for other labels."""
    if not (isinstance(order, str) and order.startswith("band:")):
        return None
    lo, hi = (float(x) for x in order[5:-2].split("-"))
    return lo, hi


def channel_unit(ch: str) -> str:
    """SI unit of a channel's features."""
    return _UNITS.get(ch, "-")


@dataclass
class FeatureSet:
    """Features of one record: complex (or real) values and noise levels per cell.

    ``value[cell]`` is complex for order cells (phase against the record's own phase origin),
    real for DC and band cells; ``sigma[cell]`` is the 1-sigma noise level of ``|value|``
    (or of the value for DC/bands) in the channel's unit.
    """

    value: dict = field(default_factory=dict)
    sigma: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def magnitude(self, cell) -> float:
        """|value| for order cells, the value itself for DC/band cells."""
        v = self.value[cell]
        return float(abs(v)) if _is_order(cell) else float(np.real(v))


def _is_order(cell) -> bool:
    return cell[1] in ("cage", "shaft")


def _phase(t: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Phase [rad] integrated from an angular speed [rad/s] (trapezoidal)."""
    th = np.zeros_like(t)
    th[1:] = np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))
    return th


#: records of at most this many samples keep their phasors exp(-i k theta) for the other
#: channels (:class:`_Phasors`; 2^16 complex samples are 1 MiB per order)
PHASOR_CACHE_SAMPLES = 1 << 16


class _Phasors:
    """exp(-i k theta) of one phase record per order k, computed once and shared by every
    channel of the record (the same values as computing them per channel)."""

    def __init__(self, theta: np.ndarray):
        self.theta = theta
        self._keep = theta.size <= PHASOR_CACHE_SAMPLES
        self._e: dict = {}

    def __call__(self, k) -> np.ndarray:
        e = self._e.get(k)
        if e is None:
            e = np.exp(-1j * k * self.theta)
            if self._keep:
                self._e[k] = e
        return e


def _order_coeffs(wx: np.ndarray, sw: float, ph: _Phasors, orders, complex_signal: bool):
    """Order coefficients sum(w x exp(-i k theta)) / sum(w) (x 2 for a real signal) for k in
    ``orders``, from the windowed signal ``wx`` = w x, ``sw`` = sum(w) and the record's
    phasors ``ph``."""
    out = {}
    for k in orders:
        c = np.sum(wx * ph(k)) / sw
        out[k] = c if complex_signal else 2.0 * c
    return out


def _noise_at(wx: np.ndarray, sw: float, ph: _Phasors, k, complex_signal: bool) -> float:
    """Incoherent amplitude level near order k: RMS of |c| at k +/- 0.5 and k +/- 0.75
    (arguments as :func:`_order_coeffs`)."""
    vals = []
    for d in (-0.75, -0.5, 0.5, 0.75):
        kk = k + d
        if not complex_signal and kk <= 0.25:
            continue
        c = np.sum(wx * ph(kk)) / sw
        vals.append(abs(c if complex_signal else 2 * c))
    return float(np.sqrt(np.mean(np.square(vals)))) if vals else 0.0


def _band_rms_many(x: np.ndarray, fs: float, bands) -> list:
    """RMS [unit of x] of ``x`` in each band (lo, hi) [Hz] of ``bands``, from one Hann-windowed
    spectrum, power-corrected for the window."""
    w = np.hanning(x.size)
    X = np.fft.rfft((x - x.mean()) * w)
    f = np.fft.rfftfreq(x.size, 1.0 / fs)
    win_pow = np.mean(w ** 2)
    out = []
    for lo, hi in bands:
        sel = (f >= lo) & (f < hi)
        p = 2.0 * np.sum(np.abs(X[sel]) ** 2) / (x.size ** 2 * win_pow)
        out.append(float(math.sqrt(max(p, 0.0))))
    return out


def _band_rms(x: np.ndarray, fs: float, lo: float, hi: float) -> float:
    """RMS of ``x`` in the band [lo, hi) Hz (:func:`_band_rms_many`)."""
    return _band_rms_many(x, fs, [(lo, hi)])[0]


def extract_features(t: np.ndarray, signals: dict, cage_speed: np.ndarray, shaft_speed: np.ndarray,
                     n_balls: int = 10, noise: bool = True, env_noise_rms: dict | None = None) -> FeatureSet:
    """Features of one record.

    Args:
        t: sample times [s] (uniform).
        signals: channel name -> samples (SI); any subset of the standard channels.
        cage_speed, shaft_speed: angular speeds [rad/s] that define the cage and shaft phases.
        n_balls: Z (for the envelope order Z).
        noise: estimate the noise levels (``sigma``); False leaves ``sigma`` empty (engine
            runs, whose cells are compared by value only: about 2.5 x faster).
        env_noise_rms: channel -> RMS of the white noise a recording of it carries [SI]; for
            a noise-free engine run, whose envelope cells are then predicted as a noisy
            recording's (:func:`rician_mean`).
    """
    t = np.asarray(t, float)
    n = t.size
    if n < 64:
        raise ValueError(f"record has {n} samples; at least 64 are needed for features")
    fs = (n - 1) / (t[-1] - t[0])
    th_c = _phase(t, np.asarray(cage_speed, float))
    th_s = _phase(t, np.asarray(shaft_speed, float))
    ph_c, ph_s = _Phasors(th_c), _Phasors(th_s)  # shared by the channels
    w = np.hanning(n)
    sw = w.sum()
    fsz = FeatureSet()
    fsz.meta = {"fs": fs, "duration": float(t[-1] - t[0]), "cage_speed_mean": float(np.mean(cage_speed)),
                "shaft_speed_mean": float(np.mean(shaft_speed)),
                "cage_revs": float(th_c[-1] / (2 * math.pi))}
    blocks = np.array_split(np.arange(n), 4)
    for ch in SCALAR_CHANNELS:
        if ch not in signals:
            continue
        x = np.asarray(signals[ch], float)
        m = float(np.mean(x))
        fsz.value[(ch, "stationary", "DC")] = m
        if noise:
            bm = np.array([x[b].mean() for b in blocks])
            fsz.sigma[(ch, "stationary", "DC")] = float(np.std(bm, ddof=1) / 2.0)
        xa = x - m
        bands = [(lo, hi) for lo, hi in BANDS if hi <= 0.5 * fs]
        vals = _band_rms_many(xa, fs, bands)
        per_block = [_band_rms_many(xa[b], fs, bands) for b in blocks] if noise else None
        for j, (lo, hi) in enumerate(bands):
            cell = (ch, "stationary", f"band:{lo:g}-{hi:g}Hz")
            fsz.value[cell] = vals[j]
            if noise:
                br = np.array([v[j] for v in per_block])
                fsz.sigma[cell] = float(np.std(br, ddof=1) / 2.0)
        wx = w * xa
        for frame, ph, orders in (("cage", ph_c, CAGE_ORDERS), ("shaft", ph_s, SHAFT_ORDERS)):
            co = _order_coeffs(wx, sw, ph, orders, False)
            for k, c in co.items():
                fsz.value[(ch, frame, k)] = c
                if noise:
                    fsz.sigma[(ch, frame, k)] = _noise_at(wx, sw, ph, k, False)
        if ch.startswith("outer_ring_accel"):
            # envelope at the ball-pass order Z (BPFO, outer ring fixed): band 2-10 kHz
            X = np.fft.rfft(xa)
            f = np.fft.rfftfreq(n, 1.0 / fs)
            X[(f < ENV_BAND_HZ[0]) | (f > ENV_BAND_HZ[1])] = 0.0
            env = np.abs(_analytic(np.fft.irfft(X, n)))
            sig = (env_noise_rms or {}).get(ch, 0.0)
            if sig > 0.0:
                # per-quadrature sd of the white noise that falls in the band
                band = max(min(ENV_BAND_HZ[1], 0.5 * fs) - ENV_BAND_HZ[0], 0.0)
                env = rician_mean(env, sig * math.sqrt(band / (0.5 * fs)))
            we = w * (env - env.mean())
            for q in (1, 2):
                cell = (ch, "cage", f"env:{q * n_balls}")
                fsz.value[cell] = _order_coeffs(we, sw, ph_c, [q * n_balls], False)[q * n_balls]
                if noise:
                    fsz.sigma[cell] = _noise_at(we, sw, ph_c, q * n_balls, False)
    if "cage_y" in signals and "cage_z" in signals:
        r = np.asarray(signals["cage_y"], float) + 1j * np.asarray(signals["cage_z"], float)
        wr = w * (r - r.mean())
        co = _order_coeffs(wr, sw, ph_c, ORBIT_ORDERS, True)
        for k, c in co.items():
            fsz.value[("cage_orbit", "cage", k)] = c
            if noise:
                fsz.sigma[("cage_orbit", "cage", k)] = _noise_at(wr, sw, ph_c, k, True)
        cell = ("cage_orbit", "cage", "fwd1")
        fsz.value[cell] = co[1] - np.conj(co[-1])
        if noise:
            fsz.sigma[cell] = math.sqrt(2.0) * fsz.sigma[("cage_orbit", "cage", 1)]
    return fsz


def synchronous_orbit(cells, values, n: int = 361) -> np.ndarray:
    """The cage-synchronous average of the orbit from its order cells: r(theta) = sum over
    the ``("cage_orbit", "cage", k)`` cells of c_k exp(i k theta), theta on ``n`` points of one
    cage revolution, y + i z [m] about the record's mean (the inverse of the orbit cells of
    :func:`extract_features`; McFadden 1987). Noise that is not locked to the cage averages
    out: per order to sigma sqrt(sum w^2) / sum w of a Hann window's n samples. Empty when
    there are no orbit cells."""
    ks = [(c[2], v) for c, v in zip(cells, values)
          if c[0] == "cage_orbit" and c[1] == "cage" and isinstance(c[2], (int, np.integer))]
    if not ks:
        return np.zeros(0, complex)
    th = np.linspace(0.0, 2.0 * math.pi, n)
    return np.sum([complex(v) * np.exp(1j * int(k) * th) for k, v in ks], axis=0)


def rician_mean(a: np.ndarray, s: float) -> np.ndarray:
    """E|a + n| for a complex Gaussian n of per-component standard deviation ``s`` (the mean
    of a Rician variable; Rice 1944, Bell Syst. Tech. J. 23, 282): s sqrt(pi/2) L_1/2(-a^2 / 2 s^2)
    = s sqrt(pi/2) [(1 + 2x) I0(x) + 2x I1(x)] e^-x with x = a^2 / 4 s^2 (exponentially scaled
    Bessel functions, no overflow). It is a for s = 0 and s sqrt(pi/2) for a = 0.

    A recording's envelope is that of signal plus noise. Its lines at the ball-pass order are
    compressed by the noise where the noise is comparable to the signal: for the benchmark's
    race defect at 5 um, 10,000 r/min, the envelope line at Z x cage goes from 3.38 to 2.55
    m/s^2 with white noise of 4 m/s^2 RMS (Monte-Carlo mean of 6 draws; 2.52 by this formula),
    and at 20,000 r/min, where the signal is 13 times larger, by less than 1 %. The envelope of
    a noise-free engine run passes through this function before its lines are taken, so
    that the prediction is compressed as the recording is."""
    from scipy.special import i0e, i1e

    a = np.asarray(a, float)
    if s <= 0.0:
        return a
    x = a * a / (4.0 * s * s)
    return s * math.sqrt(0.5 * math.pi) * ((1.0 + 2.0 * x) * i0e(x) + 2.0 * x * i1e(x))


def _analytic(x: np.ndarray) -> np.ndarray:
    from scipy.signal import hilbert

    return hilbert(x)
