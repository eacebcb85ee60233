"""Nominal comparison: simulate each run's operating point and calibrate nuisances on training runs.

For every run the nominal model (7204AC + the run's overrides, at the run's ambient
temperature) is simulated for ``STARTUP`` + the record length (capped at ``MAX_WINDOW``),
and both records are reduced to the same cells (:mod:`.features`). Alongside the nominal run
a small *form ensemble* is simulated at each point: the model with another traction
integration (``traction.strips`` 3), clearances +10 % (pocket, guide, radial), the inner and
the outer race contact stiffness +2 % (``STIFFNESS_TOLERANCE``) and traction x0.85 / x1.15.
It gives (a) the sensitivity of every cell to ``traction.scale`` and (b) the model-form
uncertainty sigma_form of every cell, the root-sum-square departure of the members that are
not calibrated (independent departures that a real bearing has all at once) (Kennedy &
O'Hagan 2001: a discrepancy allowance, so that calibration does not have to absorb it),
floored at ``FORM_FLOOR`` x |nominal| (``SPEED_DC_FLOOR`` x |nominal| for the mean cage
speed: it is set by the kinematics to a fraction of a percent, and a 5 % floor would hide
every slip change).

Calibrated on the training runs only (so that a held-out point cannot be absorbed):

* sensor gain of ``cage_y``, ``cage_z``, ``friction_torque``, ``outer_ring_accel_y/z``,
  within [0.95, 1.05]: weighted median of measured/simulated amplitude over well-determined
  cells (sigma_total < 20 % of the amplitude);
* sensor offset of ``cage_y`` and ``cage_z`` (probe gap), within +/- 100 um: mean DC residual;
* the radial clearance (the second uncertain nominal parameter: it sets the loaded contact
  angle, hence the kinematic cage speed) within +/- 10 % (prior N(0, 5 %)), fitted to the
  mean cage speed of the training points only, through the sensitivity of the radial+10 %
  member. The mean cage speed is the one cell where that dependence is kinematic and
  smooth; elsewhere (orbit orders in a chaotic whirl) the member stays a form allowance.
  Calibrated, its member no longer inflates sigma_form of the mean cage speed, which is then
  sharp enough to show a slip change (gas drag, traction) of a fraction of a percent;
* ``traction.scale`` within [0.8, 1.2] (the uncertain nominal parameter; Table 1 traction
  data scatter about +/-20 %): minimum of the chi^2 of all scored training cells plus a
  Gaussian prior N(1, 0.1^2), through the magnitude-domain sensitivity of the two traction
  members;
* probe runout at 1x cage on the y probe: removed per run by the runout-free forward
  component c_{+1} - conj(c_{-1}) (:mod:`.features`); the cells it masks (cage_y 1x cage,
  orbit +1 and -1) are not scored.
* delay: not needed; every cell is a magnitude (order cells) or a mean/band RMS, which a
  pure delay does not change. Stated, not estimated.
"""
from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..parameters import BearingSpec, OperatingPoint
from .features import FeatureSet, band_limits, extract_features
from .recording import Run, operating_point_for_run, spec_for_run
from .simcache import STARTUP, simulate_channels

__all__ = ["MAX_WINDOW", "band_sigma", "FORM_FLOOR", "MASKED_CELLS", "STIFFNESS_TOLERANCE", "ENSEMBLE",
           "PointData", "Calibration",
           "point_label", "prepare_points", "calibrate", "calibrated_cells", "predict", "cell_z", "choose_roles",
           "cell_values", "form_floor", "residual", "is_offset_dc"]

MAX_WINDOW = 0.08  #: longest analysed window [s]
FORM_FLOOR = 0.05  #: relative floor of the model-form uncertainty [-]
SPEED_DC_FLOOR = 1e-3  #: relative floor of the model-form uncertainty of the mean cage speed [-]
GAIN_CHANNELS = ("cage_y", "cage_z", "friction_torque", "outer_ring_accel_y", "outer_ring_accel_z")
GAIN_BOUNDS = (0.95, 1.05)
OFFSET_CHANNELS = ("cage_y", "cage_z")
OFFSET_BOUND = 100e-6  #: [m]


def is_offset_dc(cell) -> bool:
    """Is ``cell`` the DC of a probe whose offset is calibrated (``OFFSET_CHANNELS``)? Such a
    cell says nothing about the physics once the offset is fitted: the NRMSE
    (:func:`.pipeline.nrmse_table`) and the 'after' prediction's training check
    (:func:`.formerror.drop_contradicted`) leave it out."""
    return cell[2] == "DC" and cell[0] in OFFSET_CHANNELS

TRACTION_BOUNDS = (0.8, 1.2)
TRACTION_PRIOR_SD = 0.1
RADIAL_BOUNDS = (-0.10, 0.10)  #: relative change of the radial clearance [-]
RADIAL_PRIOR_SD = 0.05
SPEED_DC = ("cage_speed", "stationary", "DC")
#: cells masked by the y-probe runout nuisance (not scored)
MASKED_CELLS = {("cage_y", "cage", 1), ("cage_orbit", "cage", 1), ("cage_orbit", "cage", -1)}
#: contact-law tolerance: the load-deflection constant K of the inner and of the outer race
#: contacts, each within +/- this fraction (parameters.ModelOptions.inner_stiffness_scale: the
#: steel's modulus at -175 C is not in the paper; the Hertz solutions differ by ~1 %)
STIFFNESS_TOLERANCE = 0.02
#: form ensemble (dotted path -> value or ("x", factor)); the two traction members give the sensitivity
ENSEMBLE = (
    ("strips3", {"traction.strips": 3}),
    ("pocket+10%", {"cage.pocket_clearance": ("x", 1.10)}),
    ("guide+10%", {"cage.guide_clearance": ("x", 1.10)}),
    ("radial+10%", {"geometry.radial_clearance": ("x", 1.10)}),
    ("inner_K+2%", {"model.inner_stiffness_scale": ("x", 1.0 + STIFFNESS_TOLERANCE)}),
    ("outer_K+2%", {"model.outer_stiffness_scale": ("x", 1.0 + STIFFNESS_TOLERANCE)}),
    ("traction0.85", {"traction.scale": ("x", 0.85)}),
    ("traction1.15", {"traction.scale": ("x", 1.15)}),
)


def point_label(op: OperatingPoint, temperature: float | None = None) -> str:
    """Short label of an operating point, e.g. ``15000rpm/1000N``."""
    from ..parameters import rad_s_to_rpm

    s = f"{rad_s_to_rpm(op.shaft_speed):.0f}rpm/{op.axial_load:.0f}N"
    if temperature is not None:
        s += f"/{temperature:.0f}K"
    return s


def resolve(spec: BearingSpec, changes: dict) -> BearingSpec:
    """Apply dotted changes where ("x", f) means "f times the current value"."""
    out = {}
    for k, v in changes.items():
        if isinstance(v, tuple) and len(v) == 2 and v[0] == "x":
            g, n = k.split(".", 1)
            cur = getattr(getattr(spec, g), n) if g != "materials" else \
                getattr(getattr(spec.materials, n.split(".")[0]), n.split(".")[1])
            out[k] = cur * v[1]
        else:
            out[k] = v
    return spec.replace(**out)


@dataclass
class PointData:
    """One run reduced to cells: measurement, nominal prediction, sensitivities, noise levels.

    Complex arrays hold order-cell coefficients; real cells (DC, bands) are stored as complex
    with zero imaginary part. ``is_order`` marks the cells compared as magnitudes.
    """

    run: Run
    spec: BearingSpec
    op: OperatingPoint
    label: str
    window: float
    cells: list
    is_order: np.ndarray
    meas: np.ndarray
    sig_meas: np.ndarray
    nom: np.ndarray
    J_traction: np.ndarray
    sig_form: np.ndarray
    J_radial: np.ndarray | None = None  #: d(cell)/d(relative radial clearance), mean cage speed only
    #: form-ensemble member -> its (magnitude-domain) departure from the nominal per cell; the
    #: coherent directions of the model-form covariance (:mod:`.signature`)
    form_dirs: dict = field(default_factory=dict)
    role: str = "train"
    meas_features: FeatureSet | None = None
    sim_channels: dict | None = None
    templates: dict = field(default_factory=dict)
    template_ref: dict = field(default_factory=dict)   #: effect id -> theta of its template run
    #: per-cell residual variance from the chaotic whirl alone (two independent realisations:
    #: the recording's and the nominal run's), estimated by :func:`.signature.ensure_chaos`
    chaos_var: np.ndarray | None = None
    #: the cells' channel masks, built on first use by :func:`_cell_masks` (not copied by
    #: ``dataclasses.replace``: a copy with other cells builds its own)
    _masks: dict | None = field(default=None, init=False, repr=False, compare=False)

    def index(self, cell) -> int:
        return self.cells.index(cell)


def _cell_masks(p: PointData) -> dict:
    """Boolean masks over ``p.cells``, computed once per point (``p.cells`` is not changed
    after a point is made): "channel" -> {channel: its cells}, "dc" -> {channel: its DC
    cell}, "scored" -> the cells not in ``MASKED_CELLS``."""
    if p._masks is None:
        chans = [c[0] for c in p.cells]
        dc = np.array([c[2] == "DC" for c in p.cells])
        by = {ch: np.array([x == ch for x in chans]) for ch in dict.fromkeys(chans)}
        p._masks = {"channel": by, "dc": {ch: m & dc for ch, m in by.items()},
                    "scored": np.array([c not in MASKED_CELLS for c in p.cells])}
    return p._masks


def magnitude_change(nom: np.ndarray, a: np.ndarray, b: np.ndarray, is_order: np.ndarray) -> np.ndarray:
    """Complex change along the nominal phase whose magnitude is |b| - |a| (order cells);
    b - a for real cells. Where |nom| is ~0 the complex difference is used."""
    d_mag = np.abs(b) - np.abs(a)
    unit = np.where(np.abs(nom) > 0, nom / np.where(np.abs(nom) > 0, np.abs(nom), 1.0), 1.0)
    return np.where(is_order, unit * d_mag, (b - a).real + 0j)


def _vector(fs: FeatureSet, cells) -> np.ndarray:
    return np.array([complex(fs.value[c]) for c in cells])


def _sim_features(ch: dict, n_balls: int, cutoff_hz: float | None = None,
                  noise_rms: dict | None = None, stated_hz: dict | None = None) -> FeatureSet:
    """Features of an engine run's channels (values only: no noise levels). Each channel first
    passes the first-order sensor low-pass of :func:`.simcache.first_order_lowpass` (as a
    recording's do) at its cut-off: ``stated_hz[name]`` where the recording states one
    (``bandwidth_Hz``, :func:`run_bandwidth`), else ``cutoff_hz`` (a profiled cut-off,
    :mod:`.bandwidth`), else none. With ``noise_rms`` (the recording's stated white-noise RMS
    per channel) the accelerometers' envelope cells are predicted as those of a recording
    carrying that noise (:func:`.features.rician_mean`)."""
    ch = through_sensors(ch, stated_hz, cutoff_hz)
    return extract_features(ch["t"], ch, ch["cage_speed"], ch["shaft_speed"], n_balls, noise=False,
                            env_noise_rms=noise_rms)


def through_sensors(ch: dict, stated_hz: dict | None = None, cutoff_hz: float | None = None) -> dict:
    """An engine run's channels as first-order sensor low-passes (:func:`.simcache.first_order_lowpass`)
    record them: each channel at ``stated_hz[name]`` [Hz] where given (the recording's
    ``bandwidth_Hz``), else at ``cutoff_hz``, else as it is (``ch`` itself when nothing applies)."""
    stated = stated_hz or {}
    if cutoff_hz is None and not stated:
        return ch
    from .simcache import first_order_lowpass

    fs = 1.0 / float(ch["t"][1] - ch["t"][0])

    def seen(k, v):
        fc = stated.get(k, cutoff_hz)
        return v if k in ("t", "_status") or fc is None else first_order_lowpass(np.asarray(v, float), fs, fc)

    return {k: seen(k, v) for k, v in ch.items()}


def point_features(p, ch: dict, cutoff_hz: float | None = None) -> FeatureSet:
    """Features of the engine run ``ch`` as point ``p``'s recording would show them: through its
    stated sensor bandwidths (:func:`run_bandwidth`; ``cutoff_hz`` on the channels that state
    none) and with its stated noise in the envelope cells (:func:`run_noise`)."""
    return _sim_features(ch, p.spec.geometry.n_balls, cutoff_hz, run_noise(p), run_bandwidth(p))


def run_noise(p) -> dict | None:
    """The stated noise RMS per channel of point ``p``'s recording (None without one)."""
    return getattr(getattr(p, "run", None), "noise_rms", None)


def run_bandwidth(p) -> dict:
    """The stated sensor cut-off [Hz] per channel of point ``p``'s recording (``bandwidth_Hz``;
    empty where none is stated): every engine run compared with it is seen through these."""
    return getattr(getattr(p, "run", None), "bandwidth_hz", None) or {}


def _measured_features(run: Run, n_balls: int, sim_cage_speed: float) -> tuple[FeatureSet, list]:
    warn = []
    t = run.t
    shaft = run.channels.get("shaft_speed")
    if shaft is None:
        shaft = np.full(t.size, float(run.conditions["shaft_speed_rpm"]) * 2 * math.pi / 60.0)
        warn.append(f"{run.name}: no shaft_speed channel; the shaft phase uses the nominal speed")
    cage = run.channels.get("cage_speed")
    if cage is None:
        cage = np.full(t.size, sim_cage_speed)
        warn.append(f"{run.name}: no cage_speed channel; the cage phase uses the simulated mean cage speed "
                    "(cage-frame cells are then less sharp)")
    fs = extract_features(t, run.channels, cage, shaft, n_balls)
    # white-noise floor from the stated noise_rms
    w = np.hanning(t.size)
    fac = math.sqrt(np.sum(w * w)) / np.sum(w)
    for cell in fs.value:
        ch = cell[0]
        nr = run.noise_rms.get(ch)
        if ch == "cage_orbit" and "cage_y" in run.noise_rms:
            nr = math.hypot(run.noise_rms.get("cage_y", 0.0), run.noise_rms.get("cage_z", 0.0))
        if nr is None:
            continue
        band = band_limits(cell[2]) if cell[1] == "stationary" else None
        if band is not None:
            # remove the white-noise power that falls in the band (noise_rms known), and carry
            # the noise level of the recorded RMS through the subtraction (band_sigma)
            lo, hi = band
            nb2 = nr * nr * (hi - lo) / (0.5 * fs.meta["fs"])
            floor = nr * math.sqrt((hi - lo) / (0.5 * fs.meta["fs"])) / math.sqrt(2.0 * t.size * (hi - lo) / fs.meta["fs"])
            a_tot = float(np.real(fs.value[cell]))
            fs.value[cell] = math.sqrt(max(a_tot ** 2 - nb2, 0.0))
            fs.sigma[cell] = band_sigma(a_tot, fs.value[cell], max(fs.sigma[cell], floor))
            continue
        if cell[1] == "stationary":
            floor = nr / math.sqrt(t.size)
        elif ch == "cage_orbit":
            floor = nr * fac * (math.sqrt(2.0) if cell[2] == "fwd1" else 1.0)
        else:
            floor = 2.0 * nr * fac
        fs.sigma[cell] = max(fs.sigma[cell], floor)
    return fs, warn


def band_sigma(a_tot: float, a_sig: float, sig_tot: float) -> float:
    """Noise level of a band RMS after its white-noise power is removed [channel unit].

    ``a_tot``: the recorded band RMS, ``sig_tot`` its noise level (4-block batch means, floored
    at the white noise's own), ``a_sig = sqrt(max(a_tot^2 - P_noise, 0))`` the RMS left for the
    bearing. The subtraction is done on the power, whose noise level is
    sigma_P = 2 a_tot sig_tot (delta method); through the square root that is
    sigma_P / (2 a_sig), which grows as the bearing's share of the band falls, so a band the
    sensor noise dominates scores as what it is, a weak measurement of the bearing. Where
    a_sig is within the power's resolution (a_sig^2 < sigma_P) the expansion fails; the level
    is held at sigma_P / (2 sqrt(a_sig^2 + sigma_P)), sqrt(sigma_P) / 2 at a_sig = 0 (the
    amplitude the recorded power cannot tell from no signal). Never below ``sig_tot``: with
    no noise power removed (a_sig = a_tot) it is ``sig_tot``.
    Until 2026-12-23 ``sig_tot`` was used as it was: at 10,000 r/min, where the 2-8 kHz band of
    the benchmark's accelerometers is 5-10 % bearing and the rest noise, a band measured as 0
    against a nominal 0.05 m/s^2 scored z = -8 on sig_tot = 0.0047 m/s^2 (control_5030).
    """
    sig_p = 2.0 * a_tot * sig_tot
    if sig_p <= 0.0:
        return sig_tot
    return max(sig_tot, sig_p / (2.0 * math.sqrt(a_sig * a_sig + sig_p)))


def _point_inputs(run: Run) -> tuple[BearingSpec, OperatingPoint, float]:
    """Nominal spec, operating point and analysed window [s] of a run (the window checked)."""
    window = min(MAX_WINDOW, float(run.t[-1] - run.t[0]))
    if window < 0.02:
        from .recording import RecordingError

        raise RecordingError(f"{run.csv_path}: time: a record of at least 0.02 s expected, got {window:.4g} s")
    return spec_for_run(run), operating_point_for_run(run), window


def prepare_points(runs: list[Run], cache_dir=None, progress=None, workers: int | None = None
                   ) -> tuple[list[PointData], list[str]]:
    """Simulate the nominal model and its form ensemble at every run's operating point
    (on ``workers`` processes when more than one, :func:`.simcache.prefetch`)."""
    points, warns = [], []
    inputs = [_point_inputs(run) for run in runs]  # every record checked before any engine run
    if workers and workers > 1:
        from .simcache import prefetch

        jobs = []
        for spec, op, window in inputs:
            jobs += [(spec, op, window)] + [(resolve(spec, ch), op, window) for _, ch in ENSEMBLE]
        if progress:
            progress(f"nominal and form-ensemble runs on {workers} processes")
        prefetch(jobs, cache_dir, workers)
    for i, (run, (spec, op, window)) in enumerate(zip(runs, inputs)):
        z = spec.geometry.n_balls
        if progress:
            progress(f"nominal run {i + 1}/{len(runs)} ({run.name}, {point_label(op)})")
        ch = simulate_channels(spec, op, window, STARTUP, cache_dir=cache_dir)
        if ch["_status"] != "ok":
            warns.append(f"{run.name}: nominal simulation stopped: {ch['_status']}")
        nomf = _sim_features(ch, z, noise_rms=run.noise_rms, stated_hz=run.bandwidth_hz)
        # analyse the same length of record as simulated (the first `window` seconds)
        sel = run.t <= run.t[0] + window + 1e-12
        sub = dataclasses.replace(run, t=run.t[sel], channels={k: v[sel] for k, v in run.channels.items()}, unknown={})
        measf, w = _measured_features(sub, z, float(np.mean(ch["cage_speed"])))
        warns += w
        cells = [c for c in nomf.value if c in measf.value]
        ens = []
        for name, changes in ENSEMBLE:
            if progress:
                progress(f"  form ensemble {name} at {point_label(op)}")
            ce = simulate_channels(resolve(spec, changes), op, window, STARTUP, cache_dir=cache_dir)
            ens.append((name, _vector(_sim_features(ce, z, noise_rms=run.noise_rms, stated_hz=run.bandwidth_hz), cells)))
        nom = _vector(nomf, cells)
        ed = dict(ens)
        is_order0 = np.array([c[1] in ("cage", "shaft") for c in cells])
        # magnitude-domain sensitivity (traction moves the cage speed, so the phase of an
        # order coefficient drifts over the window): expressed along the nominal phase
        J = magnitude_change(nom, ed["traction0.85"], ed["traction1.15"], is_order0) / (0.30 * spec.traction.scale)
        is_order = np.array([c[1] in ("cage", "shaft") for c in cells])
        dev = np.array([cell_values(v, is_order) - cell_values(nom, is_order) for n, v in ens
                        if not n.startswith("traction")])
        names = [n for n, _ in ens if not n.startswith("traction")]
        J_radial = np.zeros(len(cells), dtype=complex)
        if SPEED_DC in cells:  # calibrated through the mean cage speed: not a form allowance there
            k = cells.index(SPEED_DC)
            J_radial[k] = (ed["radial+10%"][k] - nom[k]).real / 0.10
            dev[names.index("radial+10%"), k] = 0.0
        # root-sum-square over the members: the truth departs in all of them at once
        sig_form = np.maximum(np.sqrt(np.sum(dev ** 2, axis=0)), form_floor(cells, nom, is_order))
        pd = PointData(run=run, spec=spec, op=op, label=point_label(op), window=window, cells=cells,
                       is_order=is_order, meas=_vector(measf, cells),
                       sig_meas=np.array([measf.sigma[c] for c in cells]), nom=nom, J_traction=J,
                       sig_form=sig_form, J_radial=J_radial, meas_features=measf, sim_channels=ch,
                       form_dirs={n: d for n, d in zip(names, dev)})
        points.append(pd)
    return points, warns


def cell_values(v: np.ndarray, is_order: np.ndarray) -> np.ndarray:
    """Compared value of every cell of the complex cell vector ``v``: the magnitude of an order
    cell, the real value of a real cell (DC, band)."""
    return np.where(is_order, np.abs(v), v.real)


def form_floor(cells, nom: np.ndarray, is_order: np.ndarray) -> np.ndarray:
    """Floor of the per-cell model-form allowance (module doc): ``FORM_FLOOR`` x the nominal
    magnitude, ``SPEED_DC_FLOOR`` x it for the mean cage speed."""
    rel = np.array([SPEED_DC_FLOOR if c == SPEED_DC else FORM_FLOOR for c in cells])
    return rel * np.abs(cell_values(nom, is_order))


def choose_roles(points: list[PointData]) -> None:
    """Hold out an extrapolated point (highest speed, highest load) and an interior point.

    With fewer than 4 points nothing is held out (all train)."""
    for p in points:
        p.role = "train"
    if len(points) < 4:
        return
    key = [(p.op.shaft_speed, p.op.axial_load) for p in points]
    ext = int(np.argmax([k[0] * 1e6 + k[1] for k in key]))
    speeds = sorted({k[0] for k in key})
    interior = [i for i, k in enumerate(key) if i != ext and speeds[0] < k[0] < speeds[-1]]
    if not interior:
        interior = [i for i in range(len(points)) if i != ext]
    loads = [key[i][1] for i in interior]
    itr = interior[int(np.argmax(loads))]
    points[ext].role = "heldout"
    points[itr].role = "heldout"


@dataclass
class Calibration:
    """Nuisance and nominal-parameter calibration (from training runs only)."""

    gains: dict = field(default_factory=dict)
    offsets: dict = field(default_factory=dict)
    traction_scale: float = 1.0
    radial_change: float = 0.0  #: relative change of geometry.radial_clearance [-]
    bounds: dict = field(default_factory=lambda: {"gain": GAIN_BOUNDS, "offset_m": (-OFFSET_BOUND, OFFSET_BOUND),
                                                  "traction.scale": TRACTION_BOUNDS,
                                                  "radial_clearance_change": RADIAL_BOUNDS})

    def at_bounds(self, rel_tol: float = 1e-9) -> list[str]:
        """A message for each calibrated nominal parameter (traction.scale, the radial
        clearance) that sits on a bound of its stated range.

        There the training points want a value outside the stated uncertainty of the nominal
        model, and the calibration has absorbed as much of the mismatch as the bound allows
        (diagnosis.md: calibration must not absorb the effect). On the benchmark's three seed
        sets traction.scale sat on its lower bound in 0 of 120 controls and in 14 of 72 effect
        cases (traction change, gas drag, misalignment, race defect). The sensor gains are
        left out: they sit on their +/- 5 % bounds in most controls too (accelerometer z in
        103 of 120), pulled there by the model-form error."""
        items = [("traction.scale", self.traction_scale, self.bounds["traction.scale"],
                  "a traction change or gas drag (both slow the cage) may be partly absorbed"),
                 ("radial clearance change", self.radial_change, self.bounds["radial_clearance_change"],
                  "a clearance effect (thermal contraction) may be partly absorbed")]
        out = []
        for name, v, (lo, hi), hint in items:
            tol = rel_tol * max(abs(lo), abs(hi), 1e-300)
            if abs(v - lo) <= tol or abs(v - hi) <= tol:
                out.append(f"calibration: {name} = {v:.6g} sits on its bound (allowed range [{lo:g}, {hi:g}]): "
                           f"the training points want a value outside it; {hint}")
        return out

    def to_dict(self) -> dict:
        return {"gains": self.gains, "offsets_m": self.offsets, "traction.scale": self.traction_scale,
                "radial_clearance_change": self.radial_change,
                "bounds": {k: list(v) for k, v in self.bounds.items()},
                "delay": "not estimated (features are delay-invariant)",
                "probe_runout": "removed per run (y-probe runout, c+1 - conj(c-1))"}


def cell_gains(p: PointData, cal: Calibration) -> np.ndarray:
    """Calibrated sensor gain of every cell (the orbit takes the y probe's; 1 for a channel
    without a gain)."""
    by = _cell_masks(p)["channel"]
    g = np.ones(len(p.cells))
    if "cage_orbit" in by and "cage_orbit" not in cal.gains and "cage_y" in cal.gains:
        g[by["cage_orbit"]] = cal.gains["cage_y"]
    for ch, v in cal.gains.items():
        if ch in by:
            g[by[ch]] = v
    return g


def calibrated_cells(p: PointData, cal: Calibration) -> np.ndarray:
    """Complex cells of the nominal run moved to the calibrated traction.scale and radial
    clearance (through the form members' sensitivities), before sensor gains and offsets."""
    c = p.nom + (cal.traction_scale - p.spec.traction.scale) * p.J_traction
    if p.J_radial is not None and cal.radial_change:
        c = c + cal.radial_change * p.J_radial
    return c


def predict(p: PointData, cal: Calibration, extra: np.ndarray | None = None) -> np.ndarray:
    """Predicted measured cell values (magnitude for order cells, value for real cells)."""
    c = calibrated_cells(p, cal)
    if extra is not None:
        c = c + extra
    v = cell_values(c, p.is_order) * cell_gains(p, cal)
    dc = _cell_masks(p)["dc"]
    off = np.zeros(len(p.cells))
    for ch, o in cal.offsets.items():
        if ch in dc:
            off[dc[ch]] = o
    return v + off


def measured(p: PointData) -> np.ndarray:
    """Measured cell values (magnitude for order cells)."""
    return cell_values(p.meas, p.is_order)


def cell_z(p: PointData, pred: np.ndarray) -> np.ndarray:
    """Signed residual of each cell in units of its total noise level (Gaussian approximation).

    Order cells compare the debiased measured amplitude sqrt(max(m^2 - s^2, 0)) with the
    prediction; real cells the value."""
    r, var = residual(p, pred)
    return r / np.maximum(np.sqrt(var), 1e-300)


def residual(p: PointData, pred: np.ndarray, form_var: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Residual of every cell and its variance (the numerator and the squared denominator of
    :func:`cell_z`): the debiased measured amplitude minus the prediction for order cells
    (noise power 0.5 sigma_meas^2 of a magnitude), the value minus the prediction for real
    cells, each with a per-cell model-form variance added: ``form_var``, by default the
    allowance sigma_form^2."""
    m = measured(p)
    s = p.sig_meas
    fv = p.sig_form ** 2 if form_var is None else form_var
    mdeb = np.where(p.is_order, np.sqrt(np.maximum(m * m - s * s, 0.0)), m)
    var = np.where(p.is_order, 0.5 * s * s + fv, s * s + fv)
    return mdeb - pred, var


def scored_mask(p: PointData) -> np.ndarray:
    """Cells that are scored (not masked by the runout nuisance)."""
    return _cell_masks(p)["scored"].copy()


def calibrate(points: list[PointData]) -> Calibration:
    """Calibrate gains, offsets and traction.scale on the training points (module doc)."""
    train = [p for p in points if p.role == "train"]
    cal = Calibration()
    # 1) traction.scale: all scored training cells, Gaussian prior N(1, 0.1^2), bounded
    grid = np.linspace(*TRACTION_BOUNDS, 41)
    cost = []
    for s_ in grid:
        tmp = Calibration(traction_scale=float(s_))
        r = sum(float(np.sum(cell_z(p, predict(p, tmp))[scored_mask(p)] ** 2)) for p in train)
        cost.append(r + ((s_ - 1.0) / TRACTION_PRIOR_SD) ** 2)
    cal.traction_scale = float(grid[int(np.argmin(cost))])
    # 1b) radial clearance through the mean cage speed (traction held)
    grid_r = np.linspace(*RADIAL_BOUNDS, 81)
    cost = []
    for r_ in grid_r:
        tmp = Calibration(traction_scale=cal.traction_scale, radial_change=float(r_))
        c = 0.0
        for p in train:
            if SPEED_DC in p.cells:
                k = p.index(SPEED_DC)
                c += float(cell_z(p, predict(p, tmp))[k] ** 2)
        cost.append(c + (r_ / RADIAL_PRIOR_SD) ** 2)
    cal.radial_change = float(grid_r[int(np.argmin(cost))])
    # 2) gains: weighted median of measured/predicted over well-determined AC cells
    for ch in GAIN_CHANNELS:
        ratios, weights = [], []
        for p in train:
            pr = predict(p, cal)
            m = measured(p)
            for i, cell in enumerate(p.cells):
                if cell[0] != ch or cell[2] == "DC" or cell in MASKED_CELLS:
                    continue
                tot = math.hypot(p.sig_meas[i], p.sig_form[i])
                if pr[i] > 0 and m[i] > 0 and tot < 0.2 * pr[i]:
                    ratios.append(m[i] / pr[i])
                    weights.append((pr[i] / tot) ** 2)
        if ratios:
            o = np.argsort(ratios)
            cw = np.cumsum(np.array(weights)[o])
            g = float(np.array(ratios)[o][np.searchsorted(cw, 0.5 * cw[-1])])
            cal.gains[ch] = float(np.clip(g, *GAIN_BOUNDS))
    # 3) offsets: mean DC residual of the probes
    for ch in OFFSET_CHANNELS:
        res = []
        for p in train:
            cell = (ch, "stationary", "DC")
            if cell in p.cells:
                i = p.index(cell)
                res.append(measured(p)[i] - predict(p, cal)[i])
        if res:
            cal.offsets[ch] = float(np.clip(np.mean(res), -OFFSET_BOUND, OFFSET_BOUND))
    return cal
