"""Concealed-effect benchmark: recording sets generated from seeds, checked C1-C4, scored blind.

Truth model (differs from the nominal model in form and in nominal parameters):

* form (the four of the issue: contact law, traction curve shape, integrator, sensor
  filtering): the Hertz constants from the Hamrock-Brewe fits instead of the exact elliptic
  solution (``model.hertz_method``; K +1.1 % inner, -0.4 % outer), the traction curve
  stretched along the sliding speed by a factor drawn in [0.8, 1.25] (``traction.slip_scale``:
  the same peak at another slip, the initial slope x 1 / s; since 2026-12-22) and integrated
  with ``traction.strips`` 3 instead of 5, a tighter integrator (rtol 1e-7 instead of 1e-6),
  a first-order sensor low-pass filter at ``SENSOR_CUTOFF_HZ`` on every channel. None of the
  first two is in the diagnosis's form ensemble or its bootstrap null;
* nominal parameters: pocket, guide and radial clearances x U(0.9, 1.1), traction.scale
  x U(0.85, 1.15);
* one hidden catalogue effect at a seeded severity, or none (control), or an effect outside
  the catalogue (``out_of_catalogue``: outer-raceway waviness of order 2 Z + 3; the
  catalogue's waviness term has the fixed order Z + 1, so this form is not in the library);
* sensors: white noise (stated in the JSON), gain errors N(0, 2 %) on probes, torque and
  accelerometers, probe offsets N(0, 20 um), a y-probe runout at 1x cage (0.3-0.8 um,
  random phase) that masks the cage 1x cells (C3).

Concealment per case (diagnosis.md): C1 RMS(with - without) <= 0.3 RMS(noise) on every
channel at every training point, evaluated on the cage-synchronous part of the signal (the
noise is raised where needed so that it holds, and recorded); the literal sample-by-sample
version is recorded as C1_raw (it fails where the cage whirl is chaotic: a perturbation
shifts the whirl phase); C2 RMS(effect) <= 0.5 RMS(nominal - truth without effect) on every
channel at every point, likewise on the cage-synchronous part (C2_raw: literal; the ratio in the
effect's strongest channel, RMS over the points, is recorded as ``C2_main_ratio``); C3 a known
larger nuisance (probe offset, runout at 1x cage, gain error) than the effect in its strongest
channel (the largest cage-synchronous effect over the channel's base noise) at one point at
least, likewise on the cage-synchronous part (C3_raw: the literal RMS, which in a chaotic whirl
again measures the phase drift and exceeds every nuisance); C4 an oracle
matched filter with the true signature would reject "no effect" at p < 1e-3
(z_oracle > 3.09). A case failing C4 expects "no discovery".

C4 oracle. The signature is s = f(truth with the effect) - f(truth without), per cell of
the diagnosis (magnitudes of order cells, DC and band values), noise-free. What any
comparison with a model must contend with is the measurement noise of the cell *and* the
model-form allowance (the truth's clearances and traction are unknown within +/- 10-15 %;
the nominal's form ensemble gives sigma_form per cell, the same allowance the diagnosis
uses), and, where the cage whirl is chaotic, the decorrelation that any perturbation causes:
a *null* truth run (traction x (1 + 1e-6), no effect) gives the chaos-only change s0 per
cell. The oracle's squared signal-to-noise ratio is sum (s^2 - s0^2) / (sigma_meas^2 +
sigma_form^2) over the scored cells of all points (order cells: 0.5 sigma_meas^2, a
magnitude's noise); C4 holds when its square root exceeds 3.09 (one-sided p < 1e-3 at the
expected statistic). The earlier oracle, noise only and no chaos correction, is kept as
``C4_noise_only`` / ``z_oracle_noise_only``: in a chaotic whirl it counts the
decorrelation as signature and calls almost every case detectable.

C4 with the truth's nuisances marginalised (``C4_marginal``, recorded and scored beside C4).
sigma_form leaves out the two form members the diagnosis calibrates (traction.scale, and the
radial clearance at the mean cage speed), and the diagonal oracle knows the sensors' gains
and offsets. "No effect" is a composite hypothesis over all of them, so this oracle scores
the signature in the covariance diag(sigma^2) + U U^T, U the directions of the truth's
traction.scale and radial clearance draws (through the nominal's sensitivities), of each
sensor's gain error and each probe's offset, each scaled by the standard deviation of its
draw (``_nuisance_entries``): z^2 = Q(s) - Q(s0), Q the Mahalanobis norm, and the excess
over chaos likewise (``_marginal_oracle``). Recomputed from the cached runs for the 308
effect cases of the fourteen seed sets of 2026-12-24 (the diagonal z reproduced in every
one): z falls by a median factor of 0.85 (gas drag, traction change) to 1.00 (race defect,
waviness), and C4 changes in 3 of the 286 C4 cases (pocket_wear_13002 and _52004,
cage_imbalance_49000: the excess over chaos falls from 3.1-3.4 to 2.5-3.0). All three were
answered "none". So the C4 criterion is not inflated by the calibrated nuisances; the tool's
misses on traction change (marginal z 6.5-18 in all 28 cases) are its own power, not the
criterion's.

C4 with the nominal model's signature (``C4_nominal``, recorded and scored beside C4, which
stays the criterion of the expected answer). The C4 oracle knows the truth's signature s, and
so the truth's form (its traction integration, clearances, traction level, integrator). A
tool knows only what the nominal model predicts: T = f(nominal with the effect at the true
theta) - f(nominal), the diagnosis's own template. ``z_nominal_signature`` is the matched
filter along T applied to the truth's signature, in the oracle's variance: sum (s T /
sigma^2) / sqrt(sum T^2 / sigma^2), the expected z of the best test a tool that knows the
effect and its size, but not the truth's form, could make; ``C4_nominal`` holds when C4 holds
and it exceeds 3.09. Where the effect's signature depends on the form within its tolerances,
s and T point in different directions and C4 holds while C4_nominal does not. Measured on
cage_imbalance_1001 (theta 4e-5 m, z_oracle 7.4): the signature at 10000 rpm is reproducible
(cos(s, s') 0.84-0.94 between the truth and the truth with traction x (1 + 1e-6)), but any
one form change within the tolerances turns it (cos -0.02 to 0.89 with the nominal's, for
strips 3, the truth's clearances, the truth's traction or rtol 1e-7), and the truth's form as a
whole makes it orthogonal to the nominal's (cos 0.00 and -0.08): z_nominal_signature 1.7.

Held-out ceiling (``heldout_oracle`` of an effect case's row, :func:`oracle_heldout`; since
2026-12-25). The issue's fit criterion, a held-out NRMSE gain of 30 % on the located cells
with no channel more than 5 % worse, asks the effect to be most of the located residual at
the held-out points. Where the residual there is mostly form error and chaos (the truth's
whirl against the nominal's), no model of the effect reaches it. The row records the same
NRMSE table with the truth's own change (its run with the effect minus its run without,
through the recording's sensor filter and noise, on the located cells) in place of the fit:
what knowing the effect exactly would gain. ``heldout_oracle_meets_criterion`` counts the
correctly named cases where that reaches the criterion, ``heldout_criterion_where_oracle_meets``
how many of those the tool's fit does (a decomposition of ``heldout_criterion``, as the z
bands are of locate). Recomputed from the cached runs for the 17 blind sets of
benchmarks/DIAGNOSIS_RESULTS.md (273 correctly named C4 cases with a located gain): the
truth's own change meets the criterion in 214 (gravity 5 of 18, pocket wear 4 of 13,
traction change 6 of 11, ball-diameter variation 17 of 34; every land damping, waviness,
thermal contraction and race defect), the tool in 163, and in 160 of the 214.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..parameters import BearingSpec, OperatingPoint, rad_s_to_rpm
from ..simulate import SimulationSettings
from ..thermal import refusal_when_cold
from .catalogue import EFFECT_IDS, effect
from .compare import MAX_WINDOW
from .features import extract_features
from .recording import write_run
from .simcache import OUTPUT_INTERVAL, STARTUP, sensor_chain, simulate_channels
from .simcache import first_order_lowpass as _lowpass

__all__ = ["DEFAULT_OPS", "SEVERITIES", "CaseSpec", "generate_case", "matched_filter_z", "run_case", "run_benchmark",
           "runnable_truth", "study_point", "case_list", "score_cases", "format_table"]

#: (rpm, axial N, radial N): 3 speeds x 2 axial loads (chosen where the cage orbit is regular:
#: at 1500-2000 N the engine's cage motion is chaotic and any perturbation decorrelates it)
DEFAULT_OPS = ((10000, 1000, 800), (10000, 1200, 800), (15000, 1000, 800), (15000, 1200, 800),
               (20000, 1000, 800), (20000, 1200, 800))
SENSOR_CUTOFF_HZ = 8000.0
TRUTH_SETTINGS = SimulationSettings(rtol=1e-7, output_interval=OUTPUT_INTERVAL)
#: the truth's traction curve is stretched along the sliding speed by a factor drawn
#: log-uniformly in [1 / TRUTH_SLIP_SCALE, TRUTH_SLIP_SCALE] (parameters.Traction.slip_scale)
TRUTH_SLIP_SCALE = 1.25
#: the truth's Hertz constants (parameters.ModelOptions.hertz_method; the nominal's: "exact")
TRUTH_HERTZ = "hamrock_brewe"
BASE_NOISE = {"cage_y": 2e-7, "cage_z": 2e-7, "cage_speed": 0.3, "shaft_speed": 0.05, "friction_torque": 2e-3,
              "outer_ring_accel_y": 0.3, "outer_ring_accel_z": 0.3, "temperature": 0.05}
#: channels of the concealment checks C1-C3
CONCEAL_CHANNELS = ("cage_y", "cage_z", "cage_speed", "friction_torque", "outer_ring_accel_y", "outer_ring_accel_z")
GAIN_ERR = ("cage_y", "cage_z", "friction_torque", "outer_ring_accel_y", "outer_ring_accel_z")
GAIN_ERR_SD = 0.02  #: sd of the truth's sensor gain errors [-]
OFFSET_SD = 20e-6  #: sd of the truth's probe offsets [m]
#: the truth's nominal parameters: clearances x U(1 -/+ this), traction.scale U(1 -/+ this)
TRUTH_CLEARANCE_TOL = 0.10
TRUTH_TRACTION_TOL = 0.15
#: severities per effect (theta in the catalogue's units): low / high
SEVERITIES = {
    "cage_imbalance": (1.5e-5, 4e-5),
    "pocket_wear": (0.08e-3, 0.16e-3),
    "thermal_contraction": (4e-5, 8e-5),
    "gas_drag": (8.0, 20.0),
    "land_damping": (3.0, 10.0),
    "traction_change": (-0.35, -0.5),
    "ball_diameter_variation": (1.5e-6, 3e-6),
    "raceway_waviness": (0.3e-6, 0.8e-6),
    "misalignment": (4e-4, 1e-3),
    "race_defect": (2e-6, 5e-6),
    "gravity": (9.81, 19.6),
}


#: amplitude [m] of the benchmark's out-of-catalogue effect (outer waviness of order 2 Z + 3)
OUTSIDE_THETA = 0.6e-6


@dataclass
class CaseSpec:
    """One benchmark case."""

    name: str
    seed: int
    effect: str | None          # catalogue id, "out_of_catalogue" or None (control)
    theta: float = 0.0
    ops: tuple = DEFAULT_OPS


def case_list(n_controls: int = 30, seeds_per: int = 1, effects=EFFECT_IDS, n_out: int = 2,
              control_seed0: int | None = None, seed0: int = 1000, out_thetas=(OUTSIDE_THETA,)) -> list:
    """The full benchmark: every effect at two severities x ``seeds_per`` seeds, controls, out-of-catalogue.

    ``control_seed0`` starts the control seeds elsewhere (fresh controls for a rule change).
    ``out_thetas``: amplitudes [m] of the out-of-catalogue waviness, each at every one of the
    ``n_out`` seeds (named ``outside_<seed>`` with one amplitude, ``outside_<seed>_a<amplitude>``
    with several)."""
    out = []
    s = seed0
    for eid in effects:
        for sev in SEVERITIES[eid]:
            for _ in range(seeds_per):
                out.append(CaseSpec(f"{eid}_{s}", s, eid, sev))
                s += 1
    cs = s if control_seed0 is None else control_seed0
    for _ in range(n_controls):
        out.append(CaseSpec(f"control_{cs}", cs, None))
        cs += 1
    s = max(s, cs) if control_seed0 is None else s
    for _ in range(n_out):
        for th in out_thetas:
            out.append(CaseSpec(f"outside_{s}" if len(out_thetas) == 1 else f"outside_{s}_a{th:g}", s,
                                "out_of_catalogue", th))
        s += 1
    return out


class CaseFailed(RuntimeError):
    """The truth model could not produce the case (an engine run stopped)."""


def truth_spec(rng: np.random.Generator) -> BearingSpec:
    s = BearingSpec()

    def within(tol):  # a factor U(1 - tol, 1 + tol); the draws are made in the order below
        return rng.uniform(1 - tol, 1 + tol)

    return s.replace(**{
        "traction.strips": 3,
        "cage.pocket_clearance": s.cage.pocket_clearance * within(TRUTH_CLEARANCE_TOL),
        "cage.guide_clearance": s.cage.guide_clearance * within(TRUTH_CLEARANCE_TOL),
        "geometry.radial_clearance": s.geometry.radial_clearance * within(TRUTH_CLEARANCE_TOL),
        "traction.scale": within(TRUTH_TRACTION_TOL),
        # form: the traction curve's shape (stretched along the sliding speed) and the contact law
        "traction.slip_scale": float(np.exp(rng.uniform(-1.0, 1.0) * math.log(TRUTH_SLIP_SCALE))),
        "model.hertz_method": TRUTH_HERTZ,
    })


#: draws of the truth's manufacturing tolerances allowed before a case is given up
MAX_TRUTH_DRAWS = 20


def runnable_truth(rng: np.random.Generator, eid, theta, name: str = "case") -> tuple:
    """``(base, truth, redraws)``: the truth bearing without and with the hidden effect, its
    tolerances (:func:`truth_spec`) drawn again until both are valid at the operating
    temperature.

    A contraction of the cage (``thermal_contraction`` at 8e-5 1/K, say) can close the
    diametral cage-guide clearance at -175 C: at the nominal 0.4 mm it leaves 6 um, and a
    truth drawn at 0.9 x nominal would have a negative one (a cage seized on the inner-ring
    land, which no recording is taken of and the engine rejects). Such a draw is replaced by
    the next; a case whose first draw is valid is unchanged (the same random stream). Raises
    :class:`CaseFailed` with the engine's message when ``MAX_TRUTH_DRAWS`` draws fail."""
    err = None
    for k in range(MAX_TRUTH_DRAWS):
        base = truth_spec(rng)
        truth = _apply_effect(base, eid, theta)
        err = refusal_when_cold(base) or refusal_when_cold(truth)
        if err is None:
            return base, truth, k
    raise CaseFailed(f"{name}: the effect {eid} at theta {theta:g} leaves no valid truth bearing in "
                     f"{MAX_TRUTH_DRAWS} draws of its tolerances at the operating temperature: {err}")


def _apply_effect(spec: BearingSpec, eid, theta):
    if eid is None:
        return spec
    if eid == "out_of_catalogue":
        z = spec.geometry.n_balls
        return spec.replace(**{"imperfections.outer_waviness_amplitude": theta,
                               "imperfections.outer_waviness_order": 2 * z + 3})
    return effect(eid).spec_at(spec, theta)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


#: relative perturbation of the null run (chaos-only change) of the C4 oracle
NULL_PERTURBATION = 1e-6


def _oracle_snr(folder, runs, feats, cache_dir, workers: int | None = None, eid: str | None = None,
                theta: float = 0.0) -> dict:
    """C4 oracle (module doc). Returns ``z``: sqrt(sum (s^2 - s0^2) / sigma^2), ``per``: the
    per-point contributions, ``z_excess``: the z of the excess over chaos, ``z_nominal``: the
    nominal-signature z (module doc, ``C4_nominal``; None without a catalogue effect ``eid``
    or when its nominal run cannot be made), and ``z_marginal`` / ``z_excess_marginal``: the
    same oracle with the truth's nuisances marginalised (:func:`_marginal_oracle`).
    ``feats``: per point the features (with, without the effect) of the noise-free truth runs."""
    from .catalogue import exact_value_change
    from .compare import MASKED_CELLS, prepare_points
    from .recording import read_recording_set

    points, _ = prepare_points(read_recording_set(folder), cache_dir=cache_dir, workers=workers)
    nominal_sig = eid in EFFECT_IDS and theta != 0.0
    if nominal_sig and workers and workers > 1:
        from .simcache import prefetch

        prefetch([(effect(eid).spec_at(p.spec, theta), p.op, p.window) for p in points], cache_dir, workers)
    total, per, chaos_var = 0.0, {}, 0.0
    mf = []  # (s, T, sigma^2) of every cell: the truth's and the nominal's signature
    used = []  # (s, s0, sigma^2, nuisance entries) of every cell, for the marginal oracle
    for p, (op, w, wo, nom, null), (fw, fo) in zip(points, runs, feats):
        f0 = extract_features(null["t"], null, null["cage_speed"], null["shaft_speed"], noise=False)
        tv = exact_value_change(p, eid, theta, cache_dir) if nominal_sig else None
        nominal_sig = nominal_sig and tv is not None
        nuis = _nuisance_entries(p)
        acc = 0.0
        for i, cell in enumerate(p.cells):
            if cell in MASKED_CELLS or cell not in fw.value or cell not in fo.value or cell not in f0.value:
                continue
            if p.is_order[i]:
                sgn = abs(fw.value[cell]) - abs(fo.value[cell])
                s0 = abs(f0.value[cell]) - abs(fo.value[cell])
                var = 0.5 * p.sig_meas[i] ** 2 + p.sig_form[i] ** 2
            else:
                sgn = float(np.real(fw.value[cell] - fo.value[cell]))
                s0 = float(np.real(f0.value[cell] - fo.value[cell]))
                var = p.sig_meas[i] ** 2 + p.sig_form[i] ** 2
            if var > 0:
                acc += (sgn * sgn - s0 * s0) / var
                chaos_var += 2.0 * (s0 * s0 / var) ** 2
                used.append((sgn, s0, var, {k: v[i] for k, v in nuis.items() if v[i] != 0.0}))
                if tv is not None:
                    mf.append((sgn, float(tv[i]), var))
        per[p.label] = acc
        total += acc
    # z of the excess over the chaos-only change (each cell's chaos change taken as a random
    # variable of variance s0^2: sum s^2/var then has spread sqrt(2 sum (s0^2/var)^2))
    z_excess = total / math.sqrt(chaos_var) if chaos_var > 0 else (math.inf if total > 0 else 0.0)
    z_nominal = matched_filter_z(*np.array(mf).reshape(-1, 3).T) if nominal_sig else None
    z_marg, z_excess_marg = _marginal_oracle(used)
    return {"z": math.sqrt(max(total, 0.0)), "per": per, "z_excess": z_excess, "z_nominal": z_nominal,
            "z_marginal": z_marg, "z_excess_marginal": z_excess_marg}


def _nuisance_entries(p) -> dict:
    """The truth's nuisances at point ``p`` as directions over its cells (compared values),
    each scaled by the standard deviation of its draw: traction.scale (sd of U(1 -/+
    ``TRUTH_TRACTION_TOL``), through the point's traction sensitivity), the radial clearance
    (sd of U(1 -/+ ``TRUTH_CLEARANCE_TOL``), through its sensitivity of the mean cage speed),
    each sensor's gain (``GAIN_ERR_SD`` x the cell's value; an orbit cell half in each probe's)
    and each probe's offset (``OFFSET_SD`` on its DC cell). A name shared by all points is one
    nuisance of the whole recording set."""
    from .compare import cell_values

    base = cell_values(p.nom, p.is_order)
    sd_traction, sd_radial = (tol / math.sqrt(3.0) for tol in (TRUTH_TRACTION_TOL, TRUTH_CLEARANCE_TOL))
    out = {"traction.scale": cell_values(p.nom + sd_traction * p.J_traction, p.is_order) - base}
    if p.J_radial is not None:
        out["radial_clearance"] = sd_radial * np.real(p.J_radial)
    for ch in GAIN_ERR:
        w = np.array([1.0 if c[0] == ch else 0.5 if c[0] == "cage_orbit" and ch in ("cage_y", "cage_z") else 0.0
                      for c in p.cells])
        out["gain:" + ch] = GAIN_ERR_SD * w * base
    for ch in ("cage_y", "cage_z"):
        out["offset:" + ch] = np.array([OFFSET_SD if c == (ch, "stationary", "DC") else 0.0 for c in p.cells])
    return out


def _marginal_oracle(used: list) -> tuple[float, float]:
    """The C4 oracle with the truth's nuisances marginalised (module doc, ``C4_marginal``).

    ``used``: (s, s0, sigma^2, {nuisance: entry}) of every cell the oracle scores. The
    covariance of "no effect" is C = diag(sigma^2) + U U^T, U the nuisance directions
    (:func:`_nuisance_entries`), and the oracle's squared z the excess of the signature's
    Mahalanobis norm over the chaos-only change's, Q(s) - Q(s0) with Q(x) = x^T C^-1 x; its
    chaos spread is sqrt(2 tr((C^-1 S0)^2)), S0 = diag(s0^2), as for the diagonal oracle.
    Returns (z, z of the excess over chaos)."""
    if not used:
        return 0.0, 0.0
    s = np.array([u[0] for u in used])
    s0 = np.array([u[1] for u in used])
    v = np.array([u[2] for u in used])
    names = sorted({k for u in used for k in u[3]})
    U = np.zeros((s.size, len(names)))
    for i, u in enumerate(used):
        for k, x in u[3].items():
            U[i, names.index(k)] = x
    w = 1.0 / v
    Minv = np.linalg.inv(np.eye(len(names)) + U.T @ (w[:, None] * U))
    A = np.diag(w) - (w[:, None] * U) @ Minv @ (U.T * w[None, :])  # C^-1 (Woodbury)
    excess = float(s @ A @ s - s0 @ A @ s0)
    q = s0 * s0
    spread = math.sqrt(2.0 * float(np.sum((A * q[None, :]) * (A * q[None, :]).T)))
    z_excess = excess / spread if spread > 0 else (math.inf if excess > 0 else 0.0)
    return math.sqrt(max(excess, 0.0)), z_excess


def matched_filter_z(s: np.ndarray, t: np.ndarray, var: np.ndarray) -> float:
    """Expected z of a matched filter along the template ``t`` on data whose mean is ``s``,
    with independent cell variances ``var``: sum(s t / var) / sqrt(sum(t^2 / var)); 0 for a
    zero template. By Cauchy-Schwarz it is at most sqrt(sum(s^2 / var)), with equality when t
    is proportional to s (the oracle that knows s)."""
    s, t, var = (np.asarray(x, float) for x in (s, t, var))
    tt = float(np.sum(t * t / var))
    return float(np.sum(s * t / var)) / math.sqrt(tt) if tt > 0 else 0.0


def generate_case(case: CaseSpec, folder, cache_dir=None, progress=None, workers: int | None = None,
                  truth_runs: list | None = None, state_bandwidth: bool = False) -> dict:
    """Write the recording set of ``case`` to ``folder``; return its truth and C1-C4 record.

    ``workers`` > 1 computes the truth, nominal and null runs, and the C4 oracle's nominal
    form ensemble, on that many processes (:func:`.simcache.prefetch`); the record does not
    depend on it. ``truth_runs``: a list that receives, per point in the order of the
    recording's runs, the truth's engine runs (with, without the effect; their channels, before
    the sensors) for :func:`oracle_heldout`. ``state_bandwidth``: every channel's entry states
    the truth's sensor cut-off (``bandwidth_Hz``: ``SENSOR_CUTOFF_HZ``), as a rig whose sensor
    chain is documented would; the sensor filtering is then no longer a concealed form
    difference (the recordings are otherwise the same)."""
    rng = np.random.default_rng(case.seed)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for old in list(folder.glob("*.csv")) + list(folder.glob("*.json")):
        old.unlink()
    base, truth, redraws = runnable_truth(rng, case.effect, case.theta, case.name)
    sens_gain = {ch: 1.0 + GAIN_ERR_SD * rng.standard_normal() for ch in GAIN_ERR}
    offs = {"cage_y": OFFSET_SD * rng.standard_normal(), "cage_z": OFFSET_SD * rng.standard_normal()}
    run_amp = rng.uniform(0.3e-6, 0.8e-6)
    run_phase = rng.uniform(0, 2 * math.pi)
    window = MAX_WINDOW
    # the engine runs of every point (spec, settings): the truth, and for a hidden effect the
    # truth without it and the null run (chaos-only change of the C4 oracle); the nominal
    which = {"truth": (truth, TRUTH_SETTINGS), "nominal": (BearingSpec(), None)}
    if case.effect is not None:
        which["truth without the effect"] = (base, TRUTH_SETTINGS)
        which["null"] = (base.replace(**{"traction.scale": base.traction.scale * (1 + NULL_PERTURBATION)}),
                         TRUTH_SETTINGS)
    ops = [(rpm, fa, OperatingPoint.from_rpm(rpm, fa, fr)) for rpm, fa, fr in case.ops]
    if workers and workers > 1:
        from .simcache import prefetch

        prefetch([(spec, op, window, st) for _, _, op in ops for spec, st in which.values()], cache_dir, workers)
    runs = []
    for rpm, fa, op in ops:
        if progress:
            progress(f"{case.name}: truth at {rpm} rpm / {fa} N")
        try:
            r = {name: simulate_channels(spec, op, window, STARTUP, st, cache_dir) for name, (spec, st) in which.items()}
        except ValueError as e:  # a parameter the engine refuses: this case is lost, not the benchmark
            raise CaseFailed(f"{case.name}: an engine run at {rpm} rpm / {fa} N was refused: {e}") from e
        for name, run in r.items():
            if run["_status"] != "ok" or run["t"].size != r["nominal"]["t"].size:
                raise CaseFailed(f"{case.name}: the {name} run at {rpm} rpm / {fa} N stopped: {run['_status']}")
        w, nom = r["truth"], r["nominal"]
        wo = r.get("truth without the effect", w)
        null = r.get("null", wo)
        runs.append((op, w, wo, nom, null))
    # the effect's contribution to the phase-locked (cage-synchronous) signal, per channel:
    # sqrt(sum_k (|c_k,with| - |c_k,without|)^2 / 2 + dDC^2). Where the cage whirl is chaotic
    # a perturbation shifts the whirl phase and the literal sample-by-sample RMS(with -
    # without) measures that drift rather than the effect; both are recorded (C1 / C1_raw).
    sync = {}
    feats = []

    def _sync_diff(fa, fb, ch):
        acc = float(np.real(fa.value[(ch, "stationary", "DC")] - fb.value[(ch, "stationary", "DC")])) ** 2
        for kk in range(1, 23):
            cell = (ch, "cage", kk)
            if cell in fa.value:
                acc += 0.5 * (abs(fa.value[cell]) - abs(fb.value[cell])) ** 2
        return math.sqrt(acc)

    c2_sync, sync_pt, form_pt = [], [], []
    for _, w, wo, nom, _null in runs:
        fw = extract_features(w["t"], w, w["cage_speed"], w["shaft_speed"], noise=False)
        fo = fw if wo is w else extract_features(wo["t"], wo, wo["cage_speed"], wo["shaft_speed"], noise=False)
        fn = extract_features(nom["t"], nom, nom["cage_speed"], nom["shaft_speed"], noise=False)
        feats.append((fw, fo))
        if truth_runs is not None:
            truth_runs.append((w, wo))
        sync_pt.append({})
        form_pt.append({})
        for ch in BASE_NOISE:
            if (ch, "stationary", "DC") not in fw.value:
                continue
            d = _sync_diff(fw, fo, ch)
            sync[ch] = max(sync.get(ch, 0.0), d)
            form = _sync_diff(fn, fo, ch)
            if ch in CONCEAL_CHANNELS:
                sync_pt[-1][ch], form_pt[-1][ch] = d, form
            c2_sync.append(d / form if form > 0 else (0.0 if d == 0 else math.inf))
    noise = dict(BASE_NOISE)
    raised = {}
    for ch, v in sync.items():
        need = v / 0.3 * 1.02
        if need > noise[ch]:
            raised[ch] = need
            noise[ch] = need
    rec = {"name": case.name, "seed": case.seed, "effect": case.effect, "theta": case.theta,
           "unit": effect(case.effect).unit if case.effect in EFFECT_IDS else None,
           "truth": {"traction.scale": base.traction.scale, "cage.pocket_clearance": base.cage.pocket_clearance,
                     "cage.guide_clearance": base.cage.guide_clearance,
                     "geometry.radial_clearance": base.geometry.radial_clearance, "traction.strips": base.traction.strips,
                     "traction.slip_scale": base.traction.slip_scale, "model.hertz_method": base.model.hertz_method},
           "truth_redraws": redraws,
           "sensor_gain": sens_gain, "offsets": offs, "runout_m": run_amp, "noise": noise, "noise_raised": raised}
    c1, c1_raw, c2, c2_raw, c3, c3_raw, zor = True, True, True, True, False, False, 0.0
    c2_ratio = []
    for k, (op, w, wo, nom, _null) in enumerate(runs):
        fs = 1.0 / OUTPUT_INTERVAL
        t = w["t"] + STARTUP
        out = sensor_chain(t, w, ("cage_y", "cage_z", "cage_speed", "shaft_speed", "friction_torque",
                                  "outer_ring_accel_y", "outer_ring_accel_z", "temperature"), fs, SENSOR_CUTOFF_HZ,
                           sens_gain, offs, run_amp, run_phase, noise, rng)
        # concealment checks
        eff_rms = {}
        for ch in CONCEAL_CHANNELS:
            d = _rms(_lowpass(w[ch], fs, SENSOR_CUTOFF_HZ) - _lowpass(wo[ch], fs, SENSOR_CUTOFF_HZ))
            eff_rms[ch] = d
            if d > 0.3 * noise[ch] * 1.0001:
                c1_raw = False
            if sync.get(ch, 0.0) > 0.3 * noise[ch] * 1.0001:
                c1 = False
            form = _rms(nom[ch] - wo[ch])
            c2_ratio.append(d / form if form > 0 else (0.0 if d == 0 else math.inf))
        if case.effect is not None:
            rms_wo = {ch: _rms(wo[ch]) for ch in eff_rms}
            c3_raw = c3_raw or masked(eff_rms, offs, run_amp, sens_gain, rms_wo)
            c3 = c3 or masked(sync_pt[k], offs, run_amp, sens_gain, rms_wo)
            # oracle matched filter on the cells (noise-free signature, noise from the record)
            fw, fo = feats[k]
            fm = extract_features(t, out, out["cage_speed"], out["shaft_speed"])
            zz = 0.0
            for cell in fw.value:
                if cell not in fm.sigma or cell[2] in (1, -1) and cell[0] == "cage_orbit":
                    continue
                sig = fm.sigma[cell]
                if cell[1] == "stationary":
                    s = abs(float(np.real(fw.value[cell] - fo.value[cell])))
                else:
                    s = abs(abs(fw.value[cell]) - abs(fo.value[cell]))
                    sig = sig / math.sqrt(2)
                if sig > 0:
                    zz += (s / sig) ** 2
            zor += zz
        cond = {"shaft_speed_rpm": rad_s_to_rpm(op.shaft_speed), "axial_load_N": op.axial_load,
                "radial_load_N": op.radial_load, "ambient_temperature_K": 98.15, "atmosphere": "N2"}
        info = {ch: {"sensor": "benchmark", "noise_rms": noise[ch],
                     **({"bandwidth_Hz": SENSOR_CUTOFF_HZ} if state_bandwidth else {})} for ch in out}
        write_run(folder, f"run{k + 1:02d}_{int(rad_s_to_rpm(op.shaft_speed))}rpm_{int(op.axial_load)}N", t, out,
                  cond, info, notes=f"benchmark case (truth hidden in {folder.name}_truth.json)")
    c2_main = c2_main_ratio(sync_pt, form_pt) if case.effect is not None else (None, None)
    if case.effect is not None:
        c2 = max(c2_sync) <= 0.5
        c2_raw = max(c2_ratio) <= 0.5
    rec["C1"] = bool(c1) if case.effect is not None else None
    rec["C1_raw"] = bool(c1_raw) if case.effect is not None else None
    rec["C2"] = bool(c2) if case.effect is not None else None
    rec["C2_raw"] = bool(c2_raw) if case.effect is not None else None
    rec["C2_max_ratio"] = float(max(c2_sync)) if c2_sync else None
    rec["C2_raw_max_ratio"] = float(max(c2_ratio)) if c2_ratio else None
    rec["C2_main_channel"], rec["C2_main_ratio"] = c2_main
    rec["C3"] = bool(c3) if case.effect is not None else None
    rec["C3_raw"] = bool(c3_raw) if case.effect is not None else None
    rec["z_oracle_noise_only"] = float(math.sqrt(zor))
    rec["C4_noise_only"] = bool(math.sqrt(zor) > 3.09) if case.effect is not None else None
    if case.effect is not None:
        o = _oracle_snr(folder, runs, feats, cache_dir, workers, case.effect, case.theta)
        rec["z_oracle"] = o["z"]
        rec["z_oracle_per_point"] = o["per"]
        rec["z_excess_over_chaos"] = o["z_excess"]
        rec["C4"] = bool(o["z"] > 3.09 and o["z_excess"] > 3.09)
        rec["z_nominal_signature"] = o["z_nominal"]
        rec["C4_nominal"] = None if o["z_nominal"] is None else bool(rec["C4"] and o["z_nominal"] > 3.09)
        rec["z_oracle_marginal"] = o["z_marginal"]
        rec["z_excess_marginal"] = o["z_excess_marginal"]
        rec["C4_marginal"] = bool(o["z_marginal"] > 3.09 and o["z_excess_marginal"] > 3.09)
    else:
        rec["z_oracle"] = None
        rec["C4"] = None
        rec["z_nominal_signature"] = None
        rec["C4_nominal"] = None
        rec["z_oracle_marginal"] = None
        rec["z_excess_marginal"] = None
        rec["C4_marginal"] = None
    return rec


def masked(effect_size: dict, offsets: dict, runout: float, gains: dict, rms_without: dict) -> bool:
    """C3 at one point: does a known nuisance exceed the effect in the effect's strongest channel?

    ``effect_size``: the effect's size per channel (the cage-synchronous change, or the literal
    RMS for C3_raw) in the channel's unit; the strongest channel is the largest over its base
    noise (``BASE_NOISE``). The nuisance there: the probe offset [m] (a DC), the y-probe runout
    at 1x cage (amplitude ``runout`` [m], RMS runout / sqrt 2) and the gain error times the
    channel's RMS without the effect (``rms_without``)."""
    main = max(effect_size, key=lambda c: effect_size[c] / BASE_NOISE[c])
    mask = abs(offsets.get(main, 0.0)) + (runout / math.sqrt(2) if main == "cage_y" else 0.0) \
        + abs(gains.get(main, 1.0) - 1.0) * rms_without[main]
    return bool(mask > effect_size[main])


def c2_main_ratio(sync_pt: list, form_pt: list) -> tuple:
    """(channel, ratio): the effect's strongest channel (summed cage-synchronous change over
    the base noise) and its RMS-over-points ratio of the change to the model-form error
    (nominal - truth without the effect), the C2 figure of that channel alone."""
    chans = [ch for ch in sync_pt[0] if all(ch in d for d in sync_pt)]
    if not chans:
        return None, None
    main = max(chans, key=lambda c: sum(d[c] ** 2 for d in sync_pt) / BASE_NOISE[c] ** 2)
    num = sum(d[main] ** 2 for d in sync_pt)
    den = sum(d[main] ** 2 for d in form_pt)
    return main, (math.sqrt(num / den) if den > 0 else (0.0 if num == 0 else math.inf))


def _expected(rec) -> str:
    if rec["effect"] is None:
        return "none"
    if rec["effect"] == "out_of_catalogue":
        return "unexplained"
    return rec["effect"] if rec["C4"] else "none"


def run_case(case: CaseSpec, work_dir, cache_dir=None, report: bool = False, state_bandwidth: bool = False) -> dict:
    """Generate, diagnose and score one case; returns its row (a ``skipped`` row if the truth
    model could not produce it). Writes ``<work>/<case>`` (recordings), ``<case>_truth.json``
    and ``<case>_out`` (verdict, report)."""
    from . import diagnose

    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    folder = work / case.name
    truth_runs: list = []
    try:
        rec = generate_case(case, folder, cache_dir, progress=None, truth_runs=truth_runs,
                            state_bandwidth=state_bandwidth)
    except CaseFailed as e:
        return {"name": case.name, "seed": case.seed, "effect": case.effect, "theta": case.theta, "skipped": str(e)}
    (work / f"{case.name}_truth.json").write_text(json.dumps(rec, indent=1, default=float))
    t1 = time.time()
    v = diagnose(folder, work / f"{case.name}_out", progress=False, cache_dir=cache_dir, report=report)
    rec.update(_score(rec, v))
    if case.effect is not None:
        rec["heldout_oracle"] = oracle_heldout(folder, truth_runs, v, cache_dir)
    rec["time_generate_s"] = t1 - t0
    rec["time_diagnose_s"] = time.time() - t1
    return json.loads(json.dumps(rec, default=float))  # plain JSON types (numpy scalars converted)


def oracle_heldout(folder, truth_runs: list, verdict: dict, cache_dir=None) -> dict | None:
    """The held-out NRMSE of the truth's own change (module doc, "Held-out ceiling").

    The diagnosis's 'after' prediction with the effect's exact change in place of the fitted
    one: per point, the features of the truth's run with the effect minus those of its run
    without it (``truth_runs``, as :func:`generate_case` fills it; each through the
    recording's sensor low-pass and with its stated noise, as the diagnosis builds its
    templates), as a change along the nominal phase (:func:`.compare.magnitude_change`), on
    the cells the verdict located only (elsewhere the truth's change of one chaotic
    realisation is not the effect's, and the tool's 'after' prediction leaves such cells
    alone too), scored by :func:`.pipeline.nrmse_table` on those cells, with the diagnosis's
    own points, roles and calibration. Returns ``gain_located`` and
    ``worst_channel_change`` of the held-out points (the keys of the verdict's ``nrmse``) and
    ``by_channel`` (the gain of each channel's located cells), or None when nothing was
    located (the row has no cells)."""
    from .compare import _sim_features, _vector, calibrate, choose_roles, magnitude_change, prepare_points, run_noise
    from .locate import cell_of
    from .pipeline import heldout_summary, nrmse_table
    from .recording import read_recording_set

    cells = {cell_of(d) for d in verdict.get("located", [])}
    if not cells:
        return None
    points, _ = prepare_points(read_recording_set(folder), cache_dir=cache_dir)
    if len(points) != len(truth_runs):
        raise ValueError(f"oracle_heldout: {len(points)} points in {folder}, {len(truth_runs)} truth run pairs")
    choose_roles(points)
    cal = calibrate(points)
    extra = {}
    for p, (w, wo) in zip(points, truth_runs):
        fw, fo = (_vector(_sim_features(run, p.spec.geometry.n_balls, cutoff_hz=SENSOR_CUTOFF_HZ,
                                        noise_rms=run_noise(p)), p.cells) for run in (w, wo))
        on = np.array([c in cells for c in p.cells])
        extra[p.label] = np.where(on, magnitude_change(p.nom, fo, fw, p.is_order), 0.0)
    table = nrmse_table(points, cal, extra, cells)
    located = table.get("heldout", {}).get("located", {})
    return dict(heldout_summary(table), by_channel={ch: d["gain"] for ch, d in located.get("by_channel", {}).items()})


def _progress_line(rec: dict) -> str:
    if "skipped" in rec:
        return f"{rec['name']:28s} skipped: {rec['skipped']}"
    z, zn = (rec.get(k) for k in ("z_oracle", "z_nominal_signature"))
    nan = float("nan")
    return (f"{rec['name']:28s} C1-4 {''.join('1' if rec.get(c) else '0' for c in ('C1', 'C2', 'C3', 'C4'))} "
            f"z_oracle {z if z is not None else nan:6.1f} z_nominal {zn if zn is not None else nan:6.1f} "
            f"expected {rec['expected']:24s} got {rec['verdict']:11s} {str(rec.get('named')):24s} "
            f"({rec['time_diagnose_s']:.0f} s)")


#: outputs of a benchmark case in the study table (the full row is in its summary.json)
STUDY_OUTPUTS = ("expected", "verdict", "named", "top1", "located_right", "false_discovery", "z_oracle",
                 "z_nominal_signature", "time_diagnose_s")


def study_point(params) -> tuple[dict, None]:
    """Point function for the study runner (``model = "bearing_model.diagnosis.benchmark:study_point"``):
    one case from ``case.name``, ``case.seed``, ``case.effect`` ("" for a control),
    ``case.theta`` and ``case.ops`` (JSON list of [rpm, axial N, radial N]), with
    ``bench.work_dir`` and ``bench.cache_dir`` ("" for the default), ``bench.state_bandwidth``
    (optional: the recordings state the sensor cut-off, :func:`generate_case`)."""
    eff = params["case.effect"] or None
    ops = tuple(tuple(o) for o in json.loads(params["case.ops"])) if params.get("case.ops") else DEFAULT_OPS
    case = CaseSpec(str(params["case.name"]), int(params["case.seed"]), eff, float(params["case.theta"]), ops)
    row = run_case(case, params["bench.work_dir"], params.get("bench.cache_dir") or None,
                   bool(params.get("bench.report", False)), bool(params.get("bench.state_bandwidth", False)))
    return row, None


def run_benchmark(cases: list, work_dir, cache_dir=None, progress=print, report: bool = False,
                  workers: int | None = None, scheduler=None, retry_failed: bool = False,
                  state_bandwidth: bool = False) -> list:
    """Generate, diagnose and score every case; returns one row per case (also in rows.jsonl).

    Serial in this process by default. With ``workers`` (a local process pool) or a Dask
    ``scheduler`` the cases run as the points of a study (:func:`bearing_model.studies.run_study`,
    folder ``<work>/study``): a crashed or failed case is recorded and the others finish, and
    an interrupted benchmark resumes where it stopped; ``retry_failed`` runs the cases that
    failed before again too (after a fix, say). Workers share ``cache_dir`` and ``work_dir``
    (a shared file system for Dask). ``state_bandwidth``: the recordings state the sensor
    cut-off (:func:`generate_case`)."""
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    if workers is None and scheduler is None:
        rows = []
        for case in cases:
            rec = run_case(case, work, cache_dir, report, state_bandwidth)
            rows.append(rec)
            with (work / "rows.jsonl").open("a") as fh:
                fh.write(json.dumps(rec, default=float) + "\n")
            if progress:
                progress(_progress_line(rec))
        return rows
    from ..studies import Study, Zipped, run_study

    st = Study("diagnosis-benchmark", model="bearing_model.diagnosis.benchmark:study_point",
               base={"bench.work_dir": str(work.resolve()), "bench.cache_dir": "" if cache_dir is None else
                     str(Path(cache_dir).resolve()), "bench.report": bool(report),
                     # only when set: the parameters of a study made without it stay the same (it resumes)
                     **({"bench.state_bandwidth": True} if state_bandwidth else {})},
               variations=(Zipped({"case.name": [c.name for c in cases], "case.seed": [c.seed for c in cases],
                                   "case.effect": [c.effect or "" for c in cases],
                                   "case.theta": [float(c.theta) for c in cases],
                                   "case.ops": [json.dumps([list(o) for o in c.ops]) for c in cases]}),),
               outputs=STUDY_OUTPUTS)
    res = run_study(st, work / "study", scheduler=scheduler, workers=workers, progress=bool(progress),
                    retry_failed=retry_failed)
    by_name, name_of = {}, {}
    for pid, e in res.manifest["points"].items():
        name_of[pid] = e["params"]["case.name"]
        summ = (res.store.read_point(pid) or {}).get("summary")
        if summ:
            by_name[name_of[pid]] = summ
    errors = {name_of.get(pid): msg for pid, msg in res.failed.items()}
    rows = []
    for c in cases:
        rec = by_name.get(c.name)
        if rec is None:
            err = str(errors.get(c.name) or "no result").splitlines()[0]
            rec = {"name": c.name, "seed": c.seed, "effect": c.effect, "theta": c.theta,
                   "skipped": f"the case failed in the study runner: {err}"}
        rows.append(rec)
        if progress:
            progress(_progress_line(rec))
    with (work / "rows.jsonl").open("w") as fh:
        for rec in rows:
            fh.write(json.dumps(rec, default=float) + "\n")
    return rows


_MAIN_SIG = {  # channel and frame (and order) of the true signature, for the localisation score
    "cage_imbalance": [("cage_orbit", "cage", "fwd1"), ("cage_z", "cage", 1)],
    "race_defect": [("outer_ring_accel_y", "cage", 10), ("outer_ring_accel_z", "cage", 10)],
    "raceway_waviness": [("outer_ring_accel_y", "cage", 10), ("outer_ring_accel_z", "cage", 10)],
}


def _score(rec, v) -> dict:
    exp = _expected(rec)
    ranked = [c["id"] for c in v.get("candidates", []) if c.get("passes")]
    got = v["verdict"]
    out = {"expected": exp, "verdict": got, "named": v.get("effect"), "ranked": ranked,
           "located": v.get("located", [])}
    if rec["effect"] in EFFECT_IDS:
        out["top1"] = got == "named" and v.get("effect") == rec["effect"]
        out["top3"] = rec["effect"] in ranked[:3]
        loc = v.get("located", [])
        out["located_any"] = bool(loc)
        sig = _MAIN_SIG.get(rec["effect"])
        if sig:
            out["located_right"] = any((d["channel"], d["frame"]) in {(s[0], s[1]) for s in sig}
                                       and (not isinstance(d["order"], int) or any(
                                           isinstance(s[2], int) and abs(d["order"] - s[2]) <= 1 or s[2] == d["order"]
                                           for s in sig)) for d in loc)
        else:
            out["located_right"] = bool(loc)
        if out["top1"] and v.get("parameter"):
            val = v["parameter"]["value"]
            out["param_rel_err"] = abs(val - rec["theta"]) / abs(rec["theta"])
            lo, hi = v["parameter"]["interval"]
            out["param_covered"] = lo <= rec["theta"] <= hi
            # the tool's own stated precision: the larger half-width of its 90 % interval, relative
            out["param_interval_rel_halfwidth"] = max(hi - val, val - lo) / abs(val) if val else math.inf
        if got == "named":  # the route that named it: "cells" or "signature"
            c = next((c for c in v.get("candidates", []) if c["id"] == v.get("effect")), {})
            out["named_route"] = c.get("route")
            # validated on the change the form members agree on (signature.form_agreed_retest)
            out["named_on_agreed_change"] = "validated_on" in c
        out["heldout_nrmse"] = v.get("nrmse", {})
    if rec["effect"] == "out_of_catalogue":  # the fitted correction's held-out NRMSE
        out["heldout_nrmse"] = v.get("nrmse", {})
    out["false_discovery"] = rec["effect"] is None and got != "none"
    sr = v.get("signature_route")
    if sr:  # the whole-signature route ran: its p-values, for the calibration check on controls
        out["signature_p"] = dict(sr["p"])
        out["signature_threshold_p"] = sr["threshold_p"]
    return out


#: the score table splits the parameter score by the reported 90 % interval's relative
#: half-width at this value (the issue's own 20 % tolerance)
PARAM_STATED_PRECISION = 0.20

#: bands of z_nominal_signature of the score table's power curve (the first starts at C4's 3.09)
Z_NOMINAL_BANDS = ((-math.inf, 3.09), (3.09, 6.0), (6.0, 12.0), (12.0, math.inf))


#: the issue's held-out criterion: NRMSE gain on the located cells >= 30 %, no channel > 5 % worse
HELDOUT_GAIN_MIN = 0.30
HELDOUT_WORST_MIN = -0.05


def heldout_meets(n: dict) -> bool:
    """Does a held-out NRMSE summary (``gain_located``, ``worst_channel_change``) meet the
    issue's criterion (``HELDOUT_GAIN_MIN``, ``HELDOUT_WORST_MIN``)?"""
    g, w = n.get("gain_located"), n.get("worst_channel_change")
    return g is not None and g >= HELDOUT_GAIN_MIN and (w is None or w >= HELDOUT_WORST_MIN)


def score_cases(rows: list) -> dict:
    """Aggregate scores with Wilson 95 % bounds."""
    def wilson(k, n):
        if n == 0:
            return (math.nan, math.nan)
        z = 1.96
        ph = k / n
        d = 1 + z * z / n
        c = (ph + z * z / (2 * n)) / d
        h = z * math.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n)) / d
        return (c - h, c + h)

    skipped = [r for r in rows if "skipped" in r]
    rows = [r for r in rows if "skipped" not in r]
    eff = [r for r in rows if r["effect"] in EFFECT_IDS]
    det = [r for r in eff if r.get("C4")]
    ctrl = [r for r in rows if r["effect"] is None]
    outc = [r for r in rows if r["effect"] == "out_of_catalogue"]
    s = {}
    for name, sel, key in (("locate", det, "located_right"), ("top1", det, "top1"), ("top3", det, "top3")):
        k = sum(bool(r.get(key)) for r in sel)
        s[name] = (k, len(sel), wilson(k, len(sel)))
    for name, key in (("locate_all_effect_cases", "located_right"), ("top1_all_effect_cases", "top1")):
        k = sum(bool(r.get(key)) for r in eff)  # whatever C4 says (the same cases, no selection)
        s[name] = (k, len(eff), wilson(k, len(eff)))
    # the C4 cases whose signature the nominal model predicts (module doc): a decomposition of
    # the misses, not the criterion of the expected answer; and the effect cases detectable
    # with the truth's nuisances marginalised (module doc): the same scores on the
    # composite-null criterion
    for tag, sel in (("C4_nominal", [r for r in det if r.get("C4_nominal")]),
                     ("C4_marginal", [r for r in eff if r.get("C4_marginal")])):
        for name, key in (("locate", "located_right"), ("top1", "top1")):
            k = sum(bool(r.get(key)) for r in sel)
            s[f"{name}_{tag}"] = (k, len(sel), wilson(k, len(sel)))
    # the same by the size of that signature (a power curve): C4 cases by z_nominal_signature
    for lo, hi in Z_NOMINAL_BANDS:
        band = [r for r in det if r.get("z_nominal_signature") is not None and lo <= r["z_nominal_signature"] < hi]
        tag = f">={lo:g}" if not math.isfinite(hi) else f"<{hi:g}" if not math.isfinite(lo) else f"{lo:g}-{hi:g}"
        for name, key in (("locate", "located_right"), ("top1", "top1")):
            k = sum(bool(r.get(key)) for r in band)
            s[f"{name}_z_nominal_{tag}"] = (k, len(band), wilson(k, len(band)))
    named = [r for r in det if r.get("top1") and "param_rel_err" in r]
    k = sum(r["param_rel_err"] <= 0.2 for r in named)
    s["param_within_20pct"] = (k, len(named), wilson(k, len(named)))
    k = sum(bool(r.get("param_covered")) for r in named)
    s["interval_coverage"] = (k, len(named), wilson(k, len(named)))
    # the same split by the precision the tool states (a decomposition, as the z bands): the
    # cases whose 90 % interval is within +/- PARAM_STATED_PRECISION of the estimate, and the rest
    for tag, inside in (("le", True), ("gt", False)):
        band = [r for r in named if "param_interval_rel_halfwidth" in r
                and (r["param_interval_rel_halfwidth"] <= PARAM_STATED_PRECISION) == inside]
        k = sum(r["param_rel_err"] <= 0.2 for r in band)
        s[f"param_20pct_interval_{tag}_{100 * PARAM_STATED_PRECISION:.0f}pct"] = (k, len(band), wilson(k, len(band)))
    # the correct names whose fit validated only on the change the form members agree on
    # (signature.form_agreed_retest; a decomposition of top1)
    right = [r for r in det if r.get("top1")]
    k = sum(bool(r.get("named_on_agreed_change")) for r in right)
    s["top1_validated_on_agreed_change"] = (k, len(right), wilson(k, len(right)))
    k = sum(r["false_discovery"] for r in ctrl)
    s["false_discoveries_controls"] = (k, len(ctrl), wilson(k, len(ctrl)))
    k = sum(r["verdict"] == "unexplained" for r in outc)
    s["out_of_catalogue_unexplained"] = (k, len(outc), wilson(k, len(outc)))
    # the fitted correction of an out-of-catalogue effect answered "unexplained" (its located
    # cells' held-out NRMSE gain; the issue's fit criterion)
    unex = [r["heldout_nrmse"] for r in outc if r["verdict"] == "unexplained" and r.get("heldout_nrmse")]
    og = [n for n in unex if n.get("gain_located") is not None]
    s["outside_corr_gain_median"] = float(np.median([n["gain_located"] for n in og])) if og else math.nan
    k = sum(heldout_meets(n) for n in og)
    s["outside_corr_ge_30pct_ok"] = (k, len(og), wilson(k, len(og)))
    k = sum(n["gain_located"] < 0.0 for n in og)
    s["outside_corr_worse"] = (k, len(og), wilson(k, len(og)))
    nd = [r for r in eff if not r.get("C4")]
    k = sum(r["verdict"] == "none" for r in nd)
    s["undetectable_answered_none"] = (k, len(nd), wilson(k, len(nd)))
    # the correctly named C4 cases with a held-out NRMSE table
    held = [r for r in det if r.get("top1") and r.get("heldout_nrmse")]

    def located_gains(rows_):
        return [g for g in (r["heldout_nrmse"].get("gain_located") for r in rows_) if g is not None]

    gains = located_gains(held)
    s["heldout_nrmse_gain_median"] = float(np.median(gains)) if gains else math.nan
    k = sum(g >= HELDOUT_GAIN_MIN for g in gains)
    s["heldout_gain_ge_30pct"] = (k, len(gains), wilson(k, len(gains)))
    # the same by the route that named the effect: the whole-signature route names effects
    # no cell of which is significant on its own, and its 'after' prediction keeps only the
    # cell changes the form members agree on, so its located cells change little
    for route in ("cells", "signature"):
        g = located_gains([r for r in held if r.get("named_route") == route])
        k = sum(x >= HELDOUT_GAIN_MIN for x in g)
        s[f"heldout_gain_ge_30pct_{route}_route"] = (k, len(g), wilson(k, len(g)))
    worst = [w for w in (r["heldout_nrmse"].get("worst_channel_change") for r in held) if w is not None]
    k = sum(w >= HELDOUT_WORST_MIN for w in worst)
    s["heldout_no_channel_worse_5pct"] = (k, len(worst), wilson(k, len(worst)))
    # the criterion, both of its conditions, and the same for the truth's own change
    # (module doc, "Held-out ceiling"): how many named cases any model of the effect could
    # bring to it, and how many of those the tool does
    scored = [r for r in held if r["heldout_nrmse"].get("gain_located") is not None]
    k = sum(heldout_meets(r["heldout_nrmse"]) for r in scored)
    s["heldout_criterion"] = (k, len(scored), wilson(k, len(scored)))
    with_oracle = [r for r in scored if r.get("heldout_oracle")]
    reach = [r for r in with_oracle if heldout_meets(r["heldout_oracle"])]
    s["heldout_oracle_meets_criterion"] = (len(reach), len(with_oracle), wilson(len(reach), len(with_oracle)))
    k = sum(heldout_meets(r["heldout_nrmse"]) for r in reach)
    s["heldout_criterion_where_oracle_meets"] = (k, len(reach), wilson(k, len(reach)))
    # calibration of the whole-signature route's bootstrap null: on controls, the fraction of
    # its p-values (every candidate of every control on which it ran) below a level should be
    # that level; the count below the route's threshold should be ~ n x threshold
    ps = [(p, r["signature_threshold_p"]) for r in ctrl if r.get("signature_p") for p in r["signature_p"].values()]
    for lev in (0.05, 0.01):
        k = sum(p < lev for p, _ in ps)
        s[f"ctrl_sig_p_below_{lev:g}"] = (k, len(ps), wilson(k, len(ps)))
    k = sum(p < t for p, t in ps)
    s["ctrl_sig_p_below_threshold"] = (k, len(ps), wilson(k, len(ps)))
    s["ctrl_sig_p_expected_below_thr"] = float(sum(t for _, t in ps))
    conc = [r for r in eff if r["C1"] and r["C2"] and r["C3"] and r["C4"]]
    s["fully_concealed_cases"] = len(conc)
    s["skipped_cases_engine_stopped"] = len(skipped)
    return s


def confusion(rows: list) -> tuple:
    """Confusion matrix expected (rows) x answered (columns)."""
    rows = [r for r in rows if "skipped" not in r]
    lab = lambda r: r["named"] if r["verdict"] == "named" else r["verdict"]  # noqa: E731
    exp = sorted({r["expected"] for r in rows})
    got = sorted({lab(r) for r in rows})
    m = np.zeros((len(exp), len(got)), int)
    for r in rows:
        m[exp.index(r["expected"]), got.index(lab(r))] += 1
    return exp, got, m


def format_table(rows: list) -> str:
    """Score table and confusion matrix as text."""
    s = score_cases(rows)
    w = max(30, *(len(k) for k in s))
    lines = [f"{'score':{w}s} k / n     rate    Wilson 95 %"]
    for k, v in s.items():
        if isinstance(v, tuple):
            kk, n, (lo, hi) = v
            rate = kk / n if n else math.nan
            lines.append(f"{k:{w}s} {kk:3d} / {n:<3d}  {rate:6.2f}   [{lo:.2f}, {hi:.2f}]")
        else:
            lines.append(f"{k:{w}s} {v}")
    exp, got, m = confusion(rows)
    w = max(len(g) for g in got + exp) + 1
    lines.append("")
    lines.append("confusion (rows expected, columns answered)")
    lines.append(" " * w + "".join(f"{g[:10]:>11s}" for g in got))
    for i, e in enumerate(exp):
        lines.append(f"{e:{w}s}" + "".join(f"{m[i, j]:11d}" for j in range(len(got))))
    return "\n".join(lines)
