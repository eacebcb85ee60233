"""Gupta solid-lubricant traction law of the MoS2 coating (paper Eq. 1, Eq. 2, Table 1).

What it implements
------------------
Eq. (1), traction coefficient against sliding speed at one load::

    mu(dU) = (A + B dU) exp(-C dU) + D

Eq. (2), load dependence of the four coefficients through the dimensionless load::

    Wbar = W / (E* R^2),   X = X0 * Wbar**X1   for X in A, B, C, D

Table 1 (the paper's Eq. 1 coefficients at 70, 140, 230 and 390 N) ships as
``data/table1_mos2.csv``. This module fits Eq. (1) per load and Eq. (2) to curve data
(Table 1 sampled as curves, or a user's ball-disc CSV), holds the result in the frozen
:class:`TractionLaw`, and gives numba kernels of the same law for the dynamics.

Units: SI throughout. dU in m/s, W in N, Wbar dimensionless, ``wbar_scale_N`` = E* R^2 in N,
mu dimensionless. dU is the *magnitude* of the sliding speed: mu(-u) = mu(u); the caller gives
the traction force its direction.

Tribometer geometry behind Wbar (the paper does not give it; chosen here)
------------------------------------------------------------------------
A G10 ball of the bearing's ball diameter, Dw = 7.938 mm, on a flat disc; ball and disc both
G95Cr18 steel, E = 200 GPa, nu = 0.28; the 8 um MoS2 film is neglected for stiffness.
E* = [(1 - nu1^2)/E1 + (1 - nu2^2)/E2]^-1 = 108.5 GPa (the Hertz convention; Hamrock's
E' = 2 E*). R is the *equivalent radius* 1/(1/Rx + 1/Ry), the paper's "equivalent radius of
curvature"; ball on flat gives Rx = Ry = Dw/2, so R = Dw/4 = 1.9845 mm and
``wbar_scale_N`` = E* R^2 = 427,326 N (Table 1 loads map to Wbar = 1.64e-4 ... 9.13e-4).
Taking the ball radius instead (R = Dw/2) multiplies the scale by 4.

Applying the law to a bearing contact
-------------------------------------
Two readings of Eq. (2), both supported:

* By load: ``mu(dU, W)`` / ``coeffs_kernel(W, law_array)`` use the tribometer's scale, i.e. a
  bearing contact at Q newtons gets the traction the tribometer showed at Q newtons. Then the
  geometry choice above cancels exactly (X0 absorbs S^X1; only the printed X0 and Wbar change).
* By Wbar (the paper's intent: Eq. 2 is dimensionless): ``mu(dU, W, wbar_scale_N=S_c)`` /
  ``coeffs_kernel_wbar(W / S_c, law_array)`` with the contact's own S_c = E* R_c^2, R_c =
  1/Sum_rho. Equal Wbar means equal Hertz pressure up to the ellipticity factor 1/(a* b*)
  (p_max ~ E* Wbar^(1/3)), the natural invariant for a solid film. Here the tribometer choice
  matters: with R = Dw/4 and the physics.md 7204AC contacts (Sum_rho 0.3305 / 0.2217 1/mm),
  S_c = 993 kN inner and 2208 kN outer, so the calibrated 70-390 N stand for 163-907 N at
  the inner race and 362-2015 N at the outer race (R = Dw/2 would make them 4x lower).
  The calibrated interval is kept in Wbar in both readings.

Error definition
----------------
The requirement "the Eq. (2) law reproduces each Table 1 curve within 5 %" is measured as the
pointwise relative error |mu_law - mu_T1| / mu_T1 on a uniform grid of 400 speeds over
[0.16, 4] m/s plus the paper's test speeds in that interval (``error_grid()``); per load the
maximum and the RMS are reported. Why 0.16 m/s: it is the paper's first non-zero test speed;
between 0 and 0.16 m/s there is no measurement, only the Matlab curve's interpolation, and
at dU -> 0 the Table 1 curves tend to A + D, which is a rounding residue of the four-digit
coefficients (0, 1e-4, 0, 2e-4 for the four loads), so a relative error there measures the
rounding of Table 1, not the fit. For the whole range 0 <= dU <= 4 m/s the report also gives
the peak-normalised error max|mu_law - mu_T1| / max(mu_T1), which is well defined at dU = 0.

The fits minimise the residual (mu_model - mu_obs) / max(mu_obs, 0.25 max_load(mu_obs)):
relative where mu is at least a quarter of that load's peak, absolute on the peak's scale
below (the dU -> 0 points and measured zeros), so no point divides by ~0.

Result for Table 1 (``python -m bearing_model.traction``): max relative errors 1.23 / 1.75 /
4.41 / 2.01 % at 70 / 140 / 230 / 390 N for the direct fit, against 1.22 / 2.57 / 3.29 /
5.84 % for the paper's per-coefficient regression (on a grid from 0.01 m/s the regression's
are 1.2 / 2.6 / 7.1 / 5.8 %, the physics.md numbers).

Extrapolation outside the calibrated load range (70-390 N for Table 1)
---------------------------------------------------------------------
Bearing contacts see ~15 N to ~600 N. ``extrapolation="power"`` (flag 1, the default)
continues Eq. (2) as written: the paper states it as a law of Wbar without bounds, and the
fitted exponents (A, D ~ W^-0.29) match the classic MoS2 behaviour mu ~ W^-1/3 (interface
shear strength over Hertz pressure), so traction rises at light load. ``extrapolation="clamp"``
(flag 0) holds Wbar at the nearest end of the calibrated interval: mu below 70 N equals mu at
70 N, above 390 N equals mu at 390 N. In both modes a load W <= 0 (no contact) is evaluated at
the lower calibrated end, a finite placeholder so that mu * W = 0 without NaN.

Zero traction at zero slip
--------------------------
Every Table 1 row has A = -D to rounding (mu(0) = 0, no traction at pure rolling). The direct
fit keeps that by default (``zero_at_rest=True``: A0 = -D0, A1 = D1, six free constants),
which makes mu(0, W) = 0 at every load, extrapolated ones included, so the dynamics sees no
traction jump at zero slip. ``zero_at_rest=False`` fits all eight constants freely.

``scale`` multiplies mu (the diagnosis's "traction change"); ``coefficients`` returns A, B, D
already multiplied by it (C unchanged), so Eq. (1) of the returned coefficients is the scaled mu.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numba import njit
from scipy.optimize import least_squares

__all__ = [
    "EQ2_CONSTANT_NAMES",
    "TEST_SPEEDS_M_S",
    "ERROR_DU_MIN_M_S",
    "DU_MAX_M_S",
    "LAW_ARRAY_LENGTH",
    "EXTRAPOLATION_FLAGS",
    "TABLE1_PATH",
    "CSV_COLUMNS",
    "DEFAULT_WBAR_SCALE_N",
    "Eq1Coefficients",
    "CurveSet",
    "TractionLaw",
    "eq1_mu",
    "tribometer_wbar_scale",
    "load_table1",
    "table1_curves",
    "read_ball_disc_csv",
    "write_ball_disc_csv",
    "error_grid",
    "fit_eq1",
    "fit_eq1_per_load",
    "fit_eq2_regression",
    "fit_eq2_direct",
    "curve_errors",
    "default_traction_law",
    "fit_report",
    "coeffs_kernel",
    "coeffs_kernel_wbar",
    "mu_from_coeffs",
    "mu_kernel",
]

EQ2_CONSTANT_NAMES = ("A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1")
#: The paper's sliding speeds on the ball-disc machine, m/s (Section 2).
TEST_SPEEDS_M_S = (0.0, 0.16, 0.32, 0.48, 0.64, 0.8, 1.6, 4.0)
#: Lower end of the interval on which relative errors are measured (first non-zero test speed).
ERROR_DU_MIN_M_S = 0.16
#: Upper end of the tested sliding speeds, m/s.
DU_MAX_M_S = 4.0
#: Fit residuals are relative above this fraction of a curve's peak, absolute on that scale below.
FIT_FLOOR_FRACTION = 0.25

# Layout of TractionLaw.to_array(), the numbers the numba kernels read.
IDX_WBAR_SCALE = 8
IDX_WBAR_MIN = 9
IDX_WBAR_MAX = 10
IDX_EXTRAPOLATION = 11
IDX_SCALE = 12
LAW_ARRAY_LENGTH = 13
#: Extrapolation mode -> flag stored at index 11 of the law array.
EXTRAPOLATION_FLAGS = {"clamp": 0, "power": 1}
DEFAULT_EXTRAPOLATION = "power"

TABLE1_PATH = Path(__file__).with_name("data") / "table1_mos2.csv"
CSV_COLUMNS = ("load_N", "sliding_speed_m_s", "traction_coefficient")

# Tribometer defaults (see the module docstring): G10 ball of the bearing's diameter on a flat
# G95Cr18 disc.
TRIBOMETER_BALL_DIAMETER_M = 7.938e-3
G95CR18_YOUNGS_MODULUS_PA = 200e9
G95CR18_POISSON = 0.28


def tribometer_wbar_scale(
    ball_diameter_m: float = TRIBOMETER_BALL_DIAMETER_M,
    ball_youngs_modulus_Pa: float = G95CR18_YOUNGS_MODULUS_PA,
    ball_poisson: float = G95CR18_POISSON,
    disc_youngs_modulus_Pa: float = G95CR18_YOUNGS_MODULUS_PA,
    disc_poisson: float = G95CR18_POISSON,
    radius: str = "equivalent",
) -> float:
    """E* R^2 in N for a ball on a flat disc.

    E* = [(1 - nu_b^2)/E_b + (1 - nu_d^2)/E_d]^-1. ``radius="equivalent"``: R = 1/(1/Rx + 1/Ry)
    = Dw/4 (ball on flat, Rx = Ry = Dw/2); ``radius="ball"``: R = Dw/2.
    """
    values = dict(
        ball_diameter_m=ball_diameter_m,
        ball_youngs_modulus_Pa=ball_youngs_modulus_Pa,
        disc_youngs_modulus_Pa=disc_youngs_modulus_Pa,
    )
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    for name, value in (("ball_poisson", ball_poisson), ("disc_poisson", disc_poisson)):
        if not (math.isfinite(value) and -1.0 < value < 0.5):
            raise ValueError(f"{name} must be in (-1, 0.5), got {value!r}")
    e_star = 1.0 / (
        (1.0 - ball_poisson**2) / ball_youngs_modulus_Pa
        + (1.0 - disc_poisson**2) / disc_youngs_modulus_Pa
    )
    if radius == "equivalent":
        r = ball_diameter_m / 4.0
    elif radius == "ball":
        r = ball_diameter_m / 2.0
    else:
        raise ValueError(f"radius must be 'equivalent' or 'ball', got {radius!r}")
    return e_star * r * r


#: E* R^2 of the default tribometer geometry, N (= 427,326 N).
DEFAULT_WBAR_SCALE_N = tribometer_wbar_scale()


def eq1_mu(dU, A, B, C, D):
    """Eq. (1): mu = (A + B |dU|) exp(-C |dU|) + D, dU in m/s (numpy, broadcasting)."""
    u = np.abs(np.asarray(dU, dtype=np.float64))
    return (A + B * u) * np.exp(-C * u) + D


@dataclasses.dataclass(frozen=True)
class Eq1Coefficients:
    """The four Eq. (1) coefficients at one load (a Table 1 row or a per-load fit)."""

    load_N: float
    A: float
    B: float
    C: float
    D: float

    def mu(self, dU):
        """Eq. (1) at sliding speed dU (m/s)."""
        return eq1_mu(dU, self.A, self.B, self.C, self.D)

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.A, self.B, self.C, self.D)


@dataclasses.dataclass(frozen=True, eq=False)
class CurveSet:
    """Traction curves grouped by load: one (speeds, mu) pair of 1-D arrays per load.

    Loads ascend; each curve's speeds ascend. ``source`` names where the data came from.
    """

    loads_N: tuple[float, ...]
    sliding_speed_m_s: tuple[np.ndarray, ...]
    traction_coefficient: tuple[np.ndarray, ...]
    source: str = ""

    def __post_init__(self):
        n = len(self.loads_N)
        if n == 0 or len(self.sliding_speed_m_s) != n or len(self.traction_coefficient) != n:
            raise ValueError("CurveSet needs one speed array and one mu array per load (>= 1)")
        for load, u, m in zip(self.loads_N, self.sliding_speed_m_s, self.traction_coefficient):
            if np.shape(u) != np.shape(m) or np.ndim(u) != 1:
                raise ValueError(f"load {load} N: speeds and mu must be 1-D arrays of one length")

    def __iter__(self):
        return iter(zip(self.loads_N, self.sliding_speed_m_s, self.traction_coefficient))


# --------------------------------------------------------------------------------------------
# The law
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class TractionLaw:
    """Eq. (1)-(2) with fitted constants: mu(dU, W) for dU in m/s, W in N.

    Fields: the eight Eq. (2) constants; ``wbar_scale_N`` = E* R^2 (N) that turns W into Wbar;
    the calibrated Wbar interval [``wbar_min``, ``wbar_max``]; ``extrapolation`` ("power" or
    "clamp", see the module docstring); ``scale``, a factor on mu (default 1).
    """

    A0: float
    A1: float
    B0: float
    B1: float
    C0: float
    C1: float
    D0: float
    D1: float
    wbar_scale_N: float = DEFAULT_WBAR_SCALE_N
    wbar_min: float = 70.0 / DEFAULT_WBAR_SCALE_N
    wbar_max: float = 390.0 / DEFAULT_WBAR_SCALE_N
    extrapolation: str = DEFAULT_EXTRAPOLATION
    scale: float = 1.0

    def __post_init__(self):
        for name in EQ2_CONSTANT_NAMES + ("wbar_scale_N", "wbar_min", "wbar_max", "scale"):
            value = getattr(self, name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or isinstance(
                value, bool
            ):
                raise TypeError(f"TractionLaw.{name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"TractionLaw.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.wbar_scale_N <= 0.0:
            raise ValueError(f"TractionLaw.wbar_scale_N must be > 0 N, got {self.wbar_scale_N}")
        if not (0.0 < self.wbar_min <= self.wbar_max):
            raise ValueError(
                "TractionLaw needs 0 < wbar_min <= wbar_max, got "
                f"wbar_min={self.wbar_min}, wbar_max={self.wbar_max}"
            )
        if self.C0 <= 0.0:
            # C = C0 Wbar^C1 > 0 at every load only if C0 > 0; C <= 0 makes Eq. (1) grow with dU.
            raise ValueError(f"TractionLaw.C0 must be > 0 (decaying Eq. 1 term), got {self.C0}")
        if self.scale < 0.0:
            raise ValueError(f"TractionLaw.scale must be >= 0, got {self.scale}")
        if self.extrapolation not in EXTRAPOLATION_FLAGS:
            raise ValueError(
                f"TractionLaw.extrapolation must be one of {sorted(EXTRAPOLATION_FLAGS)}, "
                f"got {self.extrapolation!r}"
            )

    # -- views ------------------------------------------------------------------------------
    @property
    def constants(self) -> dict[str, float]:
        """The eight Eq. (2) constants by name."""
        return {name: getattr(self, name) for name in EQ2_CONSTANT_NAMES}

    @property
    def load_range_N(self) -> tuple[float, float]:
        """Calibrated load interval in N."""
        return (self.wbar_min * self.wbar_scale_N, self.wbar_max * self.wbar_scale_N)

    def replace(self, **changes) -> TractionLaw:
        """A copy with fields changed (validated again), e.g. ``law.replace(scale=0.8)``."""
        return dataclasses.replace(self, **changes)

    # -- evaluation -------------------------------------------------------------------------
    def effective_wbar(self, W, wbar_scale_N: float | None = None):
        """Wbar at which Eq. (2) is evaluated for load W (N), after the extrapolation rule.

        ``wbar_scale_N``: E* R^2 (N) of the contact the law is applied to; default the
        tribometer's ``self.wbar_scale_N`` (see "Applying the law to a bearing contact").
        """
        scale_N = self.wbar_scale_N if wbar_scale_N is None else float(wbar_scale_N)
        return self._rule(np.asarray(W, dtype=np.float64) / scale_N)

    def _rule(self, wbar):
        # Wbar <= 0 (no contact): finite placeholder at the lower end; NaN propagates.
        wbar = np.where(wbar <= 0.0, self.wbar_min, wbar)
        if self.extrapolation == "clamp":
            # np.clip returns a numpy scalar for a 0-d array, and a scalar's ** is libm's pow
            # where a 0-d array's is numpy's SIMD loop (1 ulp apart on AVX-512 machines): kept
            # an array, so that both rules evaluate Eq. (2) with the same arithmetic inside
            # the calibrated interval
            wbar = np.asarray(np.clip(wbar, self.wbar_min, self.wbar_max))
        return wbar

    def coefficients_at_wbar(self, wbar):
        """(A, B, C, D) at dimensionless load Wbar (extrapolation rule applied), A, B, D
        multiplied by ``scale``."""
        w = self._rule(np.asarray(wbar, dtype=np.float64))
        A = self.scale * (self.A0 * w**self.A1)
        B = self.scale * (self.B0 * w**self.B1)
        C = self.C0 * w**self.C1
        D = self.scale * (self.D0 * w**self.D1)
        if np.ndim(A) == 0:
            return float(A), float(B), float(C), float(D)
        return A, B, C, D

    def coefficients(self, W, wbar_scale_N: float | None = None):
        """(A, B, C, D) of Eq. (1) at load W (N), A, B, D multiplied by ``scale``.

        Wbar = W / wbar_scale_N, default the tribometer's scale.
        """
        scale_N = self.wbar_scale_N if wbar_scale_N is None else float(wbar_scale_N)
        return self.coefficients_at_wbar(np.asarray(W, dtype=np.float64) / scale_N)

    def mu(self, dU, W, wbar_scale_N: float | None = None):
        """Traction coefficient at sliding speed dU (m/s, magnitude) and load W (N).

        numpy-vectorised: dU and W broadcast against each other. ``wbar_scale_N`` as in
        :meth:`coefficients`.
        """
        A, B, C, D = self.coefficients(W, wbar_scale_N)
        out = eq1_mu(dU, A, B, C, D)
        return float(out) if np.ndim(out) == 0 else out

    # -- kernel interface -------------------------------------------------------------------
    def to_array(self) -> np.ndarray:
        """float64 array read by the numba kernels.

        [A0, A1, B0, B1, C0, C1, D0, D1, wbar_scale_N, wbar_min, wbar_max,
         extrapolation flag (0 clamp, 1 power), scale]  (length ``LAW_ARRAY_LENGTH`` = 13).
        """
        return np.array(
            [getattr(self, n) for n in EQ2_CONSTANT_NAMES]
            + [
                self.wbar_scale_N,
                self.wbar_min,
                self.wbar_max,
                float(EXTRAPOLATION_FLAGS[self.extrapolation]),
                self.scale,
            ],
            dtype=np.float64,
        )

    @classmethod
    def from_array(cls, law_array) -> TractionLaw:
        """Inverse of :meth:`to_array` (validated)."""
        a = np.asarray(law_array, dtype=np.float64)
        if a.shape != (LAW_ARRAY_LENGTH,):
            raise ValueError(f"law array must have shape ({LAW_ARRAY_LENGTH},), got {a.shape}")
        flags = {v: k for k, v in EXTRAPOLATION_FLAGS.items()}
        flag = a[IDX_EXTRAPOLATION]
        if flag not in flags:
            raise ValueError(f"law array extrapolation flag must be 0 or 1, got {flag}")
        return cls(
            *(float(x) for x in a[:8]),
            wbar_scale_N=float(a[IDX_WBAR_SCALE]),
            wbar_min=float(a[IDX_WBAR_MIN]),
            wbar_max=float(a[IDX_WBAR_MAX]),
            extrapolation=flags[flag],
            scale=float(a[IDX_SCALE]),
        )


# --------------------------------------------------------------------------------------------
# numba kernels (mirror TractionLaw.coefficients, eq1_mu and TractionLaw.mu)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def coeffs_kernel_wbar(wbar, law_array):
    """(A, B, C, D) at dimensionless load Wbar; mirrors ``TractionLaw.coefficients_at_wbar``."""
    wmin = law_array[9]
    if wbar <= 0.0:
        wbar = wmin
    if law_array[11] == 0.0:  # clamp
        if wbar < wmin:
            wbar = wmin
        elif wbar > law_array[10]:
            wbar = law_array[10]
    s = law_array[12]
    A = s * (law_array[0] * wbar ** law_array[1])
    B = s * (law_array[2] * wbar ** law_array[3])
    C = law_array[4] * wbar ** law_array[5]
    D = s * (law_array[6] * wbar ** law_array[7])
    return A, B, C, D


@njit(cache=True)
def coeffs_kernel(W, law_array):
    """(A, B, C, D) at load W (N), Wbar = W / law_array[8] (the tribometer's E* R^2);
    mirrors ``TractionLaw.coefficients``. For a contact with its own E* R^2 = S, call
    ``coeffs_kernel_wbar(W / S, law_array)``."""
    return coeffs_kernel_wbar(W / law_array[8], law_array)


@njit(cache=True)
def mu_from_coeffs(dU, A, B, C, D):
    """Eq. (1) for one sliding speed dU (m/s, magnitude); mirrors ``eq1_mu``."""
    u = abs(dU)
    return (A + B * u) * math.exp(-C * u) + D


@njit(cache=True)
def mu_kernel(dU, W, law_array):
    """mu at sliding speed dU (m/s) and load W (N); mirrors ``TractionLaw.mu``."""
    A, B, C, D = coeffs_kernel(W, law_array)
    return mu_from_coeffs(dU, A, B, C, D)


# --------------------------------------------------------------------------------------------
# Data: Table 1 and the user's ball-disc CSV
# --------------------------------------------------------------------------------------------


def _data_lines(path: Path):
    """(line number, text) of the lines that are neither blank nor '#' comments."""
    with open(path, encoding="utf-8-sig", newline="") as f:
        for number, line in enumerate(f, start=1):
            stripped = line.strip()
            if stripped and not stripped.startswith("#"):
                yield number, line


def _read_table(path: Path, required: Sequence[str]):
    """Rows of a comment-tolerant CSV as (line number, {column: float}), checked cell by cell."""
    path = Path(path)
    lines = list(_data_lines(path))
    if not lines:
        raise ValueError(f"{path}: no header found; expected columns {', '.join(required)}")
    header_line, header_text = lines[0]
    header = [name.strip() for name in next(csv.reader([header_text]))]
    seen = set()
    for name in header:
        if name in seen:
            raise ValueError(f"{path}: line {header_line}: column '{name}' appears twice")
        seen.add(name)
    missing = [name for name in required if name not in seen]
    if missing:
        raise ValueError(
            f"{path}: line {header_line}: missing column(s) {', '.join(repr(m) for m in missing)}; "
            f"expected columns {', '.join(required)} (found {', '.join(header) or 'none'})"
        )
    index = {name: header.index(name) for name in required}
    rows = []
    for number, text in lines[1:]:
        cells = next(csv.reader([text]))
        if len(cells) != len(header):
            raise ValueError(
                f"{path}: line {number}: expected {len(header)} comma-separated fields "
                f"({', '.join(header)}), found {len(cells)}"
            )
        values = {}
        for name in required:
            cell = cells[index[name]].strip()
            where = f"{path}: line {number}, column '{name}'"
            if not cell:
                raise ValueError(f"{where}: empty cell; expected a number")
            try:
                value = float(cell)
            except ValueError:
                raise ValueError(f"{where}: {cell!r} is not a number") from None
            if not math.isfinite(value):
                raise ValueError(f"{where}: {cell!r} is not finite; expected a finite number")
            values[name] = value
        rows.append((number, values))
    if not rows:
        raise ValueError(f"{path}: header on line {header_line} but no data rows")
    return rows


def load_table1(path: str | Path = TABLE1_PATH) -> tuple[Eq1Coefficients, ...]:
    """Table 1 of the paper (Eq. 1 coefficients per load), ascending load."""
    rows = _read_table(Path(path), ("load_N", "A", "B", "C", "D"))
    out = []
    for number, r in rows:
        if r["load_N"] <= 0.0:
            raise ValueError(f"{path}: line {number}, column 'load_N': load must be > 0 N")
        out.append(Eq1Coefficients(r["load_N"], r["A"], r["B"], r["C"], r["D"]))
    return tuple(sorted(out, key=lambda c: c.load_N))


def _dense_speeds(n: int = 400, du_max: float = DU_MAX_M_S) -> np.ndarray:
    """n uniform speeds on (0, du_max] together with the paper's test speeds (0 included)."""
    grid = np.linspace(0.0, du_max, n + 1)[1:]
    return np.union1d(grid, [u for u in TEST_SPEEDS_M_S if u <= du_max])


def table1_curves(
    speeds_m_s=None, table: Sequence[Eq1Coefficients] | None = None
) -> CurveSet:
    """Table 1 sampled as curves: Eq. (1) of each row on ``speeds_m_s``.

    Default speeds: 400 uniform points on (0, 4] m/s plus the paper's test speeds (0 included).
    """
    table = load_table1() if table is None else tuple(table)
    u = _dense_speeds() if speeds_m_s is None else np.sort(np.asarray(speeds_m_s, float))
    return CurveSet(
        loads_N=tuple(row.load_N for row in table),
        sliding_speed_m_s=tuple(u.copy() for _ in table),
        traction_coefficient=tuple(row.mu(u) for row in table),
        source="Table 1 (Eq. 1 curves)",
    )


def read_ball_disc_csv(path: str | Path) -> CurveSet:
    """A user's ball-disc measurements, checked.

    Columns (header names, any order, extra columns ignored): ``load_N`` (> 0),
    ``sliding_speed_m_s`` (>= 0, the magnitude), ``traction_coefficient`` (0 <= mu < 1).
    Blank lines and lines starting with '#' are skipped. Each load (rows with the same load_N)
    needs >= 4 distinct sliding speeds, the number of Eq. (1) coefficients. Any violation raises
    ValueError naming the file, the line and column, and what was expected.
    """
    path = Path(path)
    rows = _read_table(path, CSV_COLUMNS)
    groups: dict[float, list[tuple[int, float, float]]] = {}
    for number, r in rows:
        load, u, m = r["load_N"], r["sliding_speed_m_s"], r["traction_coefficient"]
        if load < 0.0:
            raise ValueError(
                f"{path}: line {number}, column 'load_N': negative load {load}; expected > 0 N"
            )
        if load == 0.0:
            raise ValueError(f"{path}: line {number}, column 'load_N': zero load; expected > 0 N")
        if u < 0.0:
            raise ValueError(
                f"{path}: line {number}, column 'sliding_speed_m_s': negative speed {u}; "
                "expected the sliding-speed magnitude >= 0 m/s"
            )
        if not (0.0 <= m < 1.0):
            raise ValueError(
                f"{path}: line {number}, column 'traction_coefficient': {m} is outside [0, 1); "
                "expected a traction coefficient magnitude (not a percentage)"
            )
        groups.setdefault(load, []).append((number, u, m))
    loads, speeds, mus = [], [], []
    for load in sorted(groups):
        pts = groups[load]
        distinct = len({u for _, u, _ in pts})
        if distinct < 4:
            lines = ", ".join(str(n) for n, _, _ in pts)
            raise ValueError(
                f"{path}: load {load:g} N (line(s) {lines}) has {len(pts)} point(s) at "
                f"{distinct} distinct sliding speed(s); expected >= 4 distinct speeds per load "
                "to fit the four Eq. (1) coefficients"
            )
        pts.sort(key=lambda p: p[1])
        loads.append(load)
        speeds.append(np.array([p[1] for p in pts]))
        mus.append(np.array([p[2] for p in pts]))
    return CurveSet(tuple(loads), tuple(speeds), tuple(mus), source=str(path))


def write_ball_disc_csv(path: str | Path, curves: CurveSet) -> Path:
    """Write curves in the format :func:`read_ball_disc_csv` reads (repr precision)."""
    path = Path(path)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for load, u, m in curves:
            for ui, mi in zip(u, m):
                w.writerow([repr(float(load)), repr(float(ui)), repr(float(mi))])
    return path


# --------------------------------------------------------------------------------------------
# Fitting
# --------------------------------------------------------------------------------------------


def _residual_scale(mu_obs: np.ndarray, floor_fraction: float = FIT_FLOOR_FRACTION):
    """Denominator of the fit residuals: max(mu_obs, floor_fraction * max(mu_obs))."""
    peak = float(np.max(np.abs(mu_obs)))
    if peak <= 0.0:
        raise ValueError("a traction curve is identically zero; nothing to fit")
    return np.maximum(np.abs(mu_obs), floor_fraction * peak)


def fit_eq1(speeds_m_s, mu_obs, load_N: float = math.nan) -> Eq1Coefficients:
    """Least-squares fit of Eq. (1) to one load's curve.

    For fixed C, Eq. (1) is linear in (A, B, D): a scan over C (0.01-1000 s/m) with linear
    least squares gives a robust start, then scipy.optimize.least_squares refines all four
    (C > 0). Residuals as described in the module docstring.
    """
    u = np.abs(np.asarray(speeds_m_s, dtype=np.float64))
    m = np.asarray(mu_obs, dtype=np.float64)
    if u.shape != m.shape or u.ndim != 1:
        raise ValueError("speeds and mu must be 1-D arrays of one length")
    if np.unique(u).size < 4:
        raise ValueError(
            f"Eq. (1) has four coefficients; load {load_N} N has only "
            f"{np.unique(u).size} distinct sliding speeds"
        )
    wgt = 1.0 / _residual_scale(m)
    best = None
    for C in np.geomspace(1e-2, 1e3, 121):
        e = np.exp(-C * u)
        design = np.column_stack([e, u * e, np.ones_like(u)]) * wgt[:, None]
        coef, *_ = np.linalg.lstsq(design, m * wgt, rcond=None)
        cost = float(np.sum((design @ coef - m * wgt) ** 2))
        if best is None or cost < best[0]:
            best = (cost, coef[0], coef[1], C, coef[2])
    x0 = np.array(best[1:])

    def residuals(x):
        return (eq1_mu(u, *x) - m) * wgt

    lower = np.array([-np.inf, -np.inf, 1e-9, -np.inf])
    sol = least_squares(
        residuals, x0, bounds=(lower, np.inf), x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14
    )
    A, B, C, D = (float(v) for v in sol.x)
    return Eq1Coefficients(float(load_N), A, B, C, D)


def fit_eq1_per_load(curves: CurveSet) -> tuple[Eq1Coefficients, ...]:
    """:func:`fit_eq1` for every load of ``curves``."""
    return tuple(fit_eq1(u, m, load) for load, u, m in curves)


def _check_loads(loads_N: Sequence[float], wbar_scale_N: float):
    if not (math.isfinite(wbar_scale_N) and wbar_scale_N > 0.0):
        raise ValueError(f"wbar_scale_N must be finite and > 0 N, got {wbar_scale_N!r}")
    loads = np.asarray(loads_N, dtype=np.float64)
    if np.unique(loads).size < 2:
        raise ValueError(
            "Eq. (2) power laws need curves at >= 2 different loads, got "
            f"{sorted(set(loads.tolist()))} N"
        )
    return loads / wbar_scale_N


def fit_eq2_regression(
    coefficients: Sequence[Eq1Coefficients],
    wbar_scale_N: float = DEFAULT_WBAR_SCALE_N,
    extrapolation: str = DEFAULT_EXTRAPOLATION,
) -> TractionLaw:
    """Eq. (2) by the paper's route: regress each coefficient on Wbar separately.

    X0, X1 from a straight line of log|X| against log Wbar (least squares), X0 taking the sign
    of X; raises ValueError when a coefficient changes sign across loads.
    """
    wbar = _check_loads([c.load_N for c in coefficients], wbar_scale_N)
    consts = []
    for k, name in enumerate("ABCD"):
        x = np.array([c.as_tuple()[k] for c in coefficients])
        sign = np.sign(x[0])
        if sign == 0.0 or np.any(np.sign(x) != sign):
            raise ValueError(
                f"coefficient {name} is zero or changes sign across loads ({x.tolist()}); "
                "Eq. (2)'s power law X0 Wbar^X1 cannot represent it"
            )
        slope, intercept = np.polyfit(np.log(wbar), np.log(sign * x), 1)
        consts += [float(sign * math.exp(intercept)), float(slope)]
    return TractionLaw(
        *consts,
        wbar_scale_N=wbar_scale_N,
        wbar_min=float(wbar.min()),
        wbar_max=float(wbar.max()),
        extrapolation=extrapolation,
    )


def fit_eq2_direct(
    curves: CurveSet,
    wbar_scale_N: float = DEFAULT_WBAR_SCALE_N,
    zero_at_rest: bool = True,
    extrapolation: str = DEFAULT_EXTRAPOLATION,
) -> TractionLaw:
    """Fit the Eq. (2) constants to all curves at once (scipy.optimize.least_squares).

    Residuals over every point of every load as in the module docstring. ``zero_at_rest``:
    impose A0 = -D0, A1 = D1 (mu(0, W) = 0 at every W; six free constants). B and C trade
    off against each other, so the fit starts from several points and keeps the lowest cost:
    the per-load Eq. (1) fits regressed on Wbar, and each load's own Eq. (1) coefficients with
    the regressed exponents. Internally X = Xref (Wbar/Wref)^X1 with Wref the geometric mean of
    the calibrated interval, for conditioning.
    """
    wbar = _check_loads(curves.loads_N, wbar_scale_N)
    wref = math.sqrt(wbar.min() * wbar.max())
    data = [
        (w / wref, np.abs(u), m, 1.0 / _residual_scale(m))
        for w, (_, u, m) in zip(wbar, curves)
    ]

    # per-load Eq. (1) fits; C floored > 0 for the starts
    per_load = np.array([c.as_tuple() for c in fit_eq1_per_load(curves)])
    per_load[:, 2] = np.maximum(per_load[:, 2], 1e-6)
    regressed = []  # [Aref, A1, Bref, B1, Cref, C1, Dref, D1]
    for k in range(4):
        x = per_load[:, k]
        sign = np.sign(np.median(x))
        if sign != 0.0 and np.all(np.sign(x) == sign):
            slope, intercept = np.polyfit(np.log(wbar / wref), np.log(sign * x), 1)
            regressed += [sign * math.exp(intercept), slope]
        else:  # no power law through these signs: constant start
            regressed += [float(np.median(x)) or 1e-3, 0.0]
    regressed = np.array(regressed)
    starts = [regressed]
    for row in per_load:
        s = regressed.copy()
        s[0::2] = row
        starts.append(s)

    def expand(p):
        if zero_at_rest:
            return np.array([-p[4], p[5], p[0], p[1], p[2], p[3], p[4], p[5]])
        return p

    def residuals(p):
        q = expand(p)
        out = []
        for w, u, m, wgt in data:
            A, B, C, D = (q[2 * i] * w ** q[2 * i + 1] for i in range(4))
            out.append((eq1_mu(u, A, B, C, D) - m) * wgt)
        return np.concatenate(out)

    c_index = 2 if zero_at_rest else 4
    lower = np.full(6 if zero_at_rest else 8, -np.inf)
    lower[c_index] = 1e-9  # Cref > 0
    sol = None
    for start in starts:
        if zero_at_rest:
            x0 = start[2:].copy()
            x0[4] = 0.5 * (start[6] - start[0])  # D ~ -A
            x0[5] = 0.5 * (start[1] + start[7])
        else:
            x0 = start.copy()
        trial = least_squares(residuals, x0, bounds=(lower, np.inf), x_scale="jac", max_nfev=5000)
        if trial.success and (sol is None or trial.cost < sol.cost):
            sol = trial
    if sol is None:
        raise RuntimeError("Eq. (2) direct fit did not converge from any start")
    q = expand(sol.x)
    consts = []
    for i in range(4):
        xref, x1 = float(q[2 * i]), float(q[2 * i + 1])
        consts += [xref * wref ** (-x1), x1]
    return TractionLaw(
        *consts,
        wbar_scale_N=wbar_scale_N,
        wbar_min=float(wbar.min()),
        wbar_max=float(wbar.max()),
        extrapolation=extrapolation,
    )


# --------------------------------------------------------------------------------------------
# Errors and report
# --------------------------------------------------------------------------------------------


def error_grid(n: int = 400) -> np.ndarray:
    """Speeds on which relative errors are measured: n uniform points on [0.16, 4] m/s plus the
    paper's test speeds in that interval."""
    grid = np.linspace(ERROR_DU_MIN_M_S, DU_MAX_M_S, n)
    return np.union1d(grid, [u for u in TEST_SPEEDS_M_S if u >= ERROR_DU_MIN_M_S])


ERROR_DEFINITION = (
    "pointwise relative error |mu_fit - mu_ref| / mu_ref on 400 uniform sliding speeds over "
    "[0.16, 4] m/s plus the paper's test speeds 0.16, 0.32, 0.48, 0.64, 0.8, 1.6, 4 m/s "
    "(measured data: at the data points with dU >= 0.16 m/s); max and RMS per load. "
    "0.16 m/s is the first non-zero test speed: below it there are no measurements and the "
    "Table 1 curves tend to A + D, a rounding residue of the coefficients (0 to 2e-4), so a "
    "relative error there is not meaningful. peak_normalised_max_error = "
    "max over 0 <= dU <= 4 m/s of |mu_fit - mu_ref| / max(mu_ref) covers the whole range."
)


def _compare(predict, reference) -> list[dict]:
    """Per-load max/RMS relative and peak-normalised errors of ``predict(load_N, dU) -> mu``.

    ``reference``: Eq. (1) rows (curves compared on :func:`error_grid`, and on 0..4 m/s for the
    peak-normalised error) or a measured ``CurveSet`` (compared at its points; relative errors
    at the points with dU >= 0.16 m/s).
    """
    if isinstance(reference, CurveSet):
        cases = [(load, u, m, u >= ERROR_DU_MIN_M_S) for load, u, m in reference]
    else:
        grid = np.union1d(error_grid(), np.linspace(0.0, DU_MAX_M_S, 4001))
        on_grid = np.isin(grid, error_grid())
        cases = [(ref.load_N, grid, ref.mu(grid), on_grid) for ref in reference]
    rows = []
    for load, u, m, sel in cases:
        if not np.any(sel):
            raise ValueError(f"load {load} N has no point with dU >= {ERROR_DU_MIN_M_S} m/s")
        fit = predict(load, u)
        rel = np.abs(fit[sel] - m[sel]) / np.abs(m[sel])
        rows.append(
            {
                "load_N": float(load),
                "max_rel_error": float(np.max(rel)),
                "rms_rel_error": float(np.sqrt(np.mean(rel**2))),
                "peak_normalised_max_error": float(np.max(np.abs(fit - m)) / np.max(np.abs(m))),
            }
        )
    return rows


def curve_errors(law: TractionLaw, reference: Sequence[Eq1Coefficients] | CurveSet) -> list[dict]:
    """Per-load errors of ``law`` (see ``ERROR_DEFINITION``) against Eq. (1) rows (e.g.
    Table 1) or measured ``CurveSet`` data; each row also gives the load's Wbar."""
    rows = _compare(lambda load, u: law.mu(u, load), reference)
    for row in rows:
        row["wbar"] = row["load_N"] / law.wbar_scale_N
    return rows


@functools.lru_cache(maxsize=1)
def default_traction_law() -> TractionLaw:
    """The law fitted directly to the Table 1 curves (zero at rest, power-law extrapolation).

    Fitted lazily on first call (~0.1 s) and cached.
    """
    return fit_eq2_direct(table1_curves())


def _eq1_errors(fits: Sequence[Eq1Coefficients], reference) -> list[dict]:
    """Per-load errors of per-load Eq. (1) fits, with their coefficients."""
    by_load = {fit.load_N: fit for fit in fits}
    rows = _compare(lambda load, u: by_load[load].mu(u), reference)
    for row in rows:
        fit = by_load[row["load_N"]]
        row.update(A=fit.A, B=fit.B, C=fit.C, D=fit.D)
    return rows


def fit_report(law: TractionLaw | None = None, curves: CurveSet | None = None) -> dict:
    """JSON-ready summary of a traction law and its errors (``bearing-sim traction --json``).

    Without ``curves`` the reference is Table 1: ``law`` defaults to
    :func:`default_traction_law`, errors are against the Table 1 curves, the Eq. (1) refits are
    of the sampled Table 1 curves. With ``curves`` (e.g. :func:`read_ball_disc_csv`) the
    reference is those data and ``law`` defaults to :func:`fit_eq2_direct` of them.
    """
    if curves is None:
        reference = load_table1()
        sampled = table1_curves(table=reference)
        law = default_traction_law() if law is None else law
        source = f"Table 1 ({TABLE1_PATH.name}), Eq. (1) curves sampled on 0 < dU <= 4 m/s"
    else:
        reference = sampled = curves
        law = fit_eq2_direct(curves) if law is None else law
        source = curves.source or "user curves"
    per_load = curve_errors(law, reference)
    refits = fit_eq1_per_load(sampled)
    try:
        regression = fit_eq2_regression(refits, law.wbar_scale_N, law.extrapolation)
        reg_errors = curve_errors(regression, reference)
        baseline = {
            "eq2_constants": regression.constants,
            "per_load": [{k: r[k] for k in ("load_N", "max_rel_error")} for r in reg_errors],
            "worst_max_rel_error": max(r["max_rel_error"] for r in reg_errors),
        }
    except ValueError as exc:  # a coefficient changes sign: no per-coefficient power law
        baseline = {"error": str(exc)}
    lo, hi = law.load_range_N
    return {
        "source": source,
        "eq2_constants": law.constants,
        "wbar_scale_N": law.wbar_scale_N,
        "tribometer": (
            "G10 ball, Dw = 7.938 mm, on a flat disc, both G95Cr18 (E = 200 GPa, nu = 0.28), "
            "MoS2 film neglected for stiffness; E* = 108.5 GPa; R = 1/(1/Rx + 1/Ry) = Dw/4"
            if law.wbar_scale_N == DEFAULT_WBAR_SCALE_N
            else "user-supplied wbar_scale_N"
        ),
        "scale": law.scale,
        "per_load": per_load,
        "worst_max_rel_error": max(r["max_rel_error"] for r in per_load),
        "error_definition": ERROR_DEFINITION,
        "extrapolation": {
            "mode": law.extrapolation,
            "flag": EXTRAPOLATION_FLAGS[law.extrapolation],
            "calibrated_load_N": [lo, hi],
            "calibrated_wbar": [law.wbar_min, law.wbar_max],
            "rule": (
                "Eq. (2) power law continued outside the calibrated interval"
                if law.extrapolation == "power"
                else "Wbar clamped to the calibrated interval"
            )
            + "; W <= 0 evaluated at the lower calibrated end",
        },
        "mu_at_zero_slip": {
            f"{w:g} N": law.mu(0.0, w) for w in sorted({15.0, lo, hi, 600.0})
        },
        "eq1_refit": _eq1_errors(refits, reference),
        "regression_baseline": baseline,
    }


if __name__ == "__main__":
    report = fit_report()
    print("Eq. (2) constants (direct fit to Table 1):")
    for name, value in report["eq2_constants"].items():
        print(f"  {name} = {value:+.6g}")
    print(f"wbar_scale_N = E* R^2 = {report['wbar_scale_N']:.6g} N")
    print("per-load error of the Eq. (2) law against Table 1 (dU in [0.16, 4] m/s):")
    reg = {r["load_N"]: r["max_rel_error"] for r in report["regression_baseline"]["per_load"]}
    for r in report["per_load"]:
        print(
            f"  {r['load_N']:5.0f} N  Wbar {r['wbar']:.4e}  max {100 * r['max_rel_error']:5.2f} %"
            f"  rms {100 * r['rms_rel_error']:5.2f} %  peak-normalised (0-4 m/s) "
            f"{100 * r['peak_normalised_max_error']:5.2f} %"
            f"  | per-coefficient regression max {100 * reg[r['load_N']]:5.2f} %"
        )
    print(
        f"worst: direct {100 * report['worst_max_rel_error']:.2f} %, regression "
        f"{100 * report['regression_baseline']['worst_max_rel_error']:.2f} %"
    )
