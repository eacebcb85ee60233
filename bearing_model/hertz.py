r"""Hertzian point contact: curvature sums, exact elliptic solution, Hamrock-Brewe
approximations and cheap numba kernels for the dynamics.

Conventions (SI units throughout: m, N, Pa)
-------------------------------------------
* Effective modulus.  ``E_star`` is Johnson's contact modulus (Johnson, *Contact
  Mechanics*, 1985, Eq. 4.22)

      1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2,

  so steel on steel (E = 200 GPa, nu = 0.28) gives E* = 108.5 GPa.  Harris & Kotzalas
  write their formulas with the sum of (1 - nu^2)/E directly, which is the same 1/E*;
  Hamrock & Brewe (1983) use E' = 2 E* ("reduced modulus").  Every formula below is
  written with E*.

* Curvatures.  Each body has principal radii r_x, r_y in two common perpendicular
  planes: positive = convex, negative = concave, ``numpy.inf`` = flat.  Curvature is
  rho = 1/r.  Summed curvatures per plane rho_x = rho_1x + rho_2x = 1/R_x and
  rho_y = 1/R_y (both must be > 0), curvature sum Sum_rho = rho_x + rho_y and
  curvature difference (Harris & Kotzalas, Eq. 6.2-6.3)

      F(rho) = |rho_x - rho_y| / Sum_rho,     0 <= F < 1.

  For a ball-race contact x is the rolling direction, y the transverse (groove) plane,
  and R_x < R_y; the semi-major axis a of the contact ellipse lies along the plane of
  the *larger* equivalent radius (y for ball-race contacts), the semi-minor axis b
  along the other.

* Ball-race curvature sums (Harris & Kotzalas, Eq. 2.29-2.33 / physics.md Sec. 3),
  with gamma = Dw cos(alpha)/d_m and groove radius r = f Dw:

      inner: rho_x = (2/Dw) [1 + gamma/(1 - gamma)],  rho_y = (1/Dw) [2 - 1/f]
      outer: rho_x = (2/Dw) [1 - gamma/(1 + gamma)],  rho_y = (1/Dw) [2 - 1/f]

  which give Sum_rho_i = (1/Dw)[4 - 1/f_i + 2 gamma/(1 - gamma)],
  F_i = [1/f_i + 2 gamma/(1 - gamma)] / [4 - 1/f_i + 2 gamma/(1 - gamma)] and the
  outer-race equivalents with gamma -> -gamma.

* Ball in a cylindrical pocket of diameter Dp > Dw (cylinder axis along the cage
  radius): along the cylinder axis rho_x = 2/Dw, around the hole circumference
  rho_y = 2/Dw - 2/Dp; the ellipse is elongated around the hole circumference.

Exact (Hertz) solution (Harris & Kotzalas, Eq. 6.4-6.44)
---------------------------------------------------------
k = a/b >= 1 solves

    F(rho) = [(k^2 + 1) E(m) - 2 K(m)] / [(k^2 - 1) E(m)],   m = e^2 = 1 - 1/k^2,

with K(m), E(m) the complete elliptic integrals of the first and second kind in the
*parameter* convention of scipy (``ellipk(m)``, ``ellipe(m)``).  Then

    a* = (2 k^2 E / pi)^(1/3),  b* = (2 E / (pi k))^(1/3),
    delta* = (2 K / pi) (pi / (2 k^2 E))^(1/3),
    a = a* c,  b = b* c,  delta = delta* c^2 Sum_rho / 2,  c = [3 Q / (2 E* Sum_rho)]^(1/3),
    p_max = 3 Q / (2 pi a b),
    Q = K_c delta^1.5,  K_c = (4 sqrt(2)/3) E* Sum_rho^(-1/2) delta*^(-3/2).

Hence a = a_coef Q^(1/3), b = b_coef Q^(1/3), delta = delta_coef Q^(2/3) with constants
that depend only on geometry and material; :class:`ContactConstants` stores them.

Near the circular limit (F -> 0, k -> 1) the quotient above is 0/0: numerator and
denominator are O(m^2) and O(m).  For m < 0.1 the numerator is evaluated from the
power series of K and E with the two cancelling leading terms removed analytically
(F = 3m/8 + O(m^2)), so k is accurate down to F = 0 (k = 1, a* = b* = delta* = 1, i.e.
Johnson's sphere result a = (3 Q R / (4 E*))^(1/3), delta = a^2 / R, Eq. 4.22-4.23).

Hamrock & Brewe (1983) approximations (J. Lubr. Technol. 105:171), alpha_r = R_y/R_x >= 1
------------------------------------------------------------------------------------------
    k ~ 1.0339 alpha_r^0.6360,  E ~ 1.0003 + 0.5968/alpha_r,  K ~ 1.5277 + 0.6023 ln alpha_r,

used in the same a*, b*, delta* formulas.  Measured against the exact solution here
(see tests): for 3 <= alpha_r <= 30 (the ball-race range) the worst errors are k 1.3 %,
load constant K 1.4 %, a 0.9 %, delta 0.9 %, b 0.4 %, p_max 0.5 %; they deteriorate towards the circular limit (alpha_r = 1: k +3.4 %, a +2.8 %,
delta -5.4 %, p_max -2.2 %), so the exact solver is the default.

numba kernels (``@njit(cache=True)``, float64)
----------------------------------------------
:func:`hertz_force` (delta -> Q, dQ/ddelta), :func:`hertz_from_constants` (Q -> a, b),
:func:`hertz_contact_state` (delta -> Q, a, b, p_max) and :func:`hertz_deflection`
(Q -> delta).  Non-positive deflection or load means no contact and gives zeros.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit
from scipy.optimize import brentq
from scipy.special import ellipe, ellipkm1

__all__ = [
    "effective_modulus",
    "curvature_from_radii",
    "ball_race_curvature",
    "ball_pocket_curvature",
    "contact_gamma",
    "solve_ellipticity",
    "hamrock_brewe",
    "ContactConstants",
    "contact_constants",
    "contact_constants_from_radii",
    "ball_race_constants",
    "ball_pocket_constants",
    "hertz_force",
    "hertz_from_constants",
    "hertz_contact_state",
    "hertz_deflection",
]

# Largest ellipticity the exact solver brackets; F(k = 1e4) = 1 - 2e-7.
_K_MAX = 1.0e4
# Below this parameter m the series form of the F(k) numerator is used.
_M_SERIES = 0.1
_N_SERIES = 60


# ---------------------------------------------------------------------------
# input checks
# ---------------------------------------------------------------------------
def _check_positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} = {value!r} is invalid; allowed range: finite > 0")
    return v


def _check_range(name: str, value: float, lo: float, hi: float, lo_open: bool, hi_open: bool) -> float:
    v = float(value)
    ok = math.isfinite(v)
    if ok:
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ValueError(f"{name} = {value!r} is invalid; allowed range: {lb}{lo}, {hi}{rb}")
    return v


# ---------------------------------------------------------------------------
# material and geometry
# ---------------------------------------------------------------------------
def effective_modulus(E1: float, nu1: float, E2: float, nu2: float) -> float:
    """Johnson's contact modulus E* [Pa]: 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2.

    (Johnson 1985, Eq. 4.22.)  Hamrock-Brewe's E' equals 2 E*.

    Parameters: E1, E2 Young's moduli [Pa] (> 0); nu1, nu2 Poisson's ratios [-] in (-1, 0.5].
    """
    E1 = _check_positive("E1", E1)
    E2 = _check_positive("E2", E2)
    nu1 = _check_range("nu1", nu1, -1.0, 0.5, True, False)
    nu2 = _check_range("nu2", nu2, -1.0, 0.5, True, False)
    return 1.0 / ((1.0 - nu1 * nu1) / E1 + (1.0 - nu2 * nu2) / E2)


def _curvature(name: str, r: float) -> float:
    r = float(r)
    if math.isnan(r) or r == 0.0:
        raise ValueError(f"{name} = {r!r} is invalid; allowed: non-zero radius [m] "
                         "(> 0 convex, < 0 concave, +-inf flat)")
    return 0.0 if math.isinf(r) else 1.0 / r


def _sums_from_rho(rho_x: float, rho_y: float) -> tuple[float, float, float, float]:
    rho_x = float(rho_x)
    rho_y = float(rho_y)
    for name, v in (("rho_x", rho_x), ("rho_y", rho_y)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(
                f"{name} = {v!r} 1/m is invalid; the summed curvature in each principal "
                "plane must be finite > 0 (a concave body must be less curved than the "
                "convex one; zero means a line contact, not handled here)")
    s = rho_x + rho_y
    F = abs(rho_x - rho_y) / s
    return s, F, 1.0 / rho_x, 1.0 / rho_y


def curvature_from_radii(r1x: float, r1y: float, r2x: float, r2y: float
                         ) -> tuple[float, float, float, float]:
    """Curvature sum and difference of two bodies with aligned principal planes.

    Parameters: r1x, r1y, r2x, r2y -- principal radii [m] of body 1 and body 2 in planes x
    and y; > 0 convex, < 0 concave, +-inf flat.

    Returns (Sum_rho [1/m], F_rho [-], Rx [m], Ry [m]) with 1/Rx = 1/r1x + 1/r2x,
    1/Ry = 1/r1y + 1/r2y, Sum_rho = 1/Rx + 1/Ry, F_rho = |1/Rx - 1/Ry| / Sum_rho
    (Harris & Kotzalas Eq. 6.2-6.3).  Raises ValueError if either plane is not convex
    overall (1/Rx <= 0 or 1/Ry <= 0).
    """
    rho_x = _curvature("r1x", r1x) + _curvature("r2x", r2x)
    rho_y = _curvature("r1y", r1y) + _curvature("r2y", r2y)
    return _sums_from_rho(rho_x, rho_y)


def contact_gamma(Dw: float, alpha: float, d_m: float) -> float:
    """gamma = Dw cos(alpha) / d_m [-]; Dw ball diameter [m], alpha contact angle [rad]
    in [0, pi/2], d_m pitch diameter [m] (> Dw)."""
    Dw = _check_positive("Dw", Dw)
    d_m = _check_positive("d_m", d_m)
    alpha = _check_range("alpha", alpha, 0.0, 0.5 * math.pi, False, False)
    if d_m <= Dw:
        raise ValueError(f"d_m = {d_m!r} m is invalid; allowed range: > Dw = {Dw!r} m")
    return Dw * math.cos(alpha) / d_m


def _ball_race_rho(Dw: float, f: float, gamma: float, race: str) -> tuple[float, float]:
    Dw = _check_positive("Dw", Dw)
    f = _check_range("f", f, 0.5, math.inf, True, True)
    gamma = _check_range("gamma", gamma, 0.0, 1.0, False, True)
    if race == "inner":
        rho_x = (2.0 / Dw) * (1.0 + gamma / (1.0 - gamma))
    elif race == "outer":
        rho_x = (2.0 / Dw) * (1.0 - gamma / (1.0 + gamma))
    else:
        raise ValueError(f"race = {race!r} is invalid; allowed: 'inner' or 'outer'")
    rho_y = (2.0 - 1.0 / f) / Dw
    return rho_x, rho_y


def ball_race_curvature(Dw: float, f: float, gamma: float, race: str
                        ) -> tuple[float, float, float, float]:
    """Ball-race curvature (Harris & Kotzalas Eq. 2.29-2.33).

    Parameters: Dw ball diameter [m] (> 0); f groove curvature ratio r_groove/Dw [-]
    (> 0.5); gamma = Dw cos(alpha)/d_m [-] in [0, 1); race 'inner' or 'outer'.

    Returns (Sum_rho [1/m], F_rho [-], Rx [m] rolling direction, Ry [m] transverse).
    """
    return _sums_from_rho(*_ball_race_rho(Dw, f, gamma, race))


def _ball_pocket_rho(Dw: float, Dp: float) -> tuple[float, float]:
    Dw = _check_positive("Dw", Dw)
    Dp = _check_positive("Dp", Dp)
    if not Dp > Dw:
        raise ValueError(f"Dp = {Dp!r} m is invalid; allowed range: > Dw = {Dw!r} m "
                         "(pocket must be larger than the ball)")
    return 2.0 / Dw, 2.0 / Dw - 2.0 / Dp


def ball_pocket_curvature(Dw: float, Dp: float) -> tuple[float, float, float, float]:
    """Ball (diameter Dw [m]) inside a concave cylindrical pocket (diameter Dp > Dw [m]).

    x = along the cylinder axis (Rx = Dw/2), y = around the hole circumference
    (1/Ry = 2/Dw - 2/Dp).  Returns (Sum_rho [1/m], F_rho [-], Rx [m], Ry [m]).
    """
    return _sums_from_rho(*_ball_pocket_rho(Dw, Dp))


# ---------------------------------------------------------------------------
# exact elliptic solution
# ---------------------------------------------------------------------------
def _series_coefficients(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of K(m) = (pi/2) sum c_j m^j and E(m) = (pi/2) sum e_j m^j."""
    c = np.empty(n)
    c[0] = 1.0
    for j in range(1, n):
        c[j] = c[j - 1] * ((2.0 * j - 1.0) / (2.0 * j)) ** 2
    e = c / (1.0 - 2.0 * np.arange(n))
    return c, e


_C_K, _C_E = _series_coefficients(_N_SERIES)
# numerator N(m) = (2 - m) E - 2 (1 - m) K = (pi/2) sum d_j m^j; d_0 = d_1 = 0 exactly
_D_N = np.zeros(_N_SERIES)
_D_N[1:] = 2.0 * _C_E[1:] - _C_E[:-1] - 2.0 * _C_K[1:] + 2.0 * _C_K[:-1]
_D_N[:2] = 0.0


def _elliptic_KE(k: float) -> tuple[float, float]:
    """K(m), E(m) for m = 1 - 1/k^2 (accurate for m -> 1 via ellipkm1)."""
    p = 1.0 / (k * k)
    return float(ellipkm1(p)), float(ellipe(1.0 - p))


def _F_of_k(k: float) -> float:
    """Curvature difference F produced by ellipticity k >= 1 (Harris Eq. 6.24)."""
    p = 1.0 / (k * k)
    m = 1.0 - p
    if m < _M_SERIES:
        # F = N / (m E) with N/(pi/2) = sum_{j>=2} d_j m^j  ->  sum d_j m^(j-1) / sum e_j m^j
        num = np.polynomial.polynomial.polyval(m, _D_N[1:])  # = sum d_j m^(j-1)
        den = np.polynomial.polynomial.polyval(m, _C_E)
        return float(num / den)
    K, E = _elliptic_KE(k)
    return ((k * k + 1.0) * E - 2.0 * K) / ((k * k - 1.0) * E)


def solve_ellipticity(F_rho: float) -> tuple[float, float, float]:
    """Exact ellipticity k = a/b and elliptic integrals for curvature difference F_rho.

    Solves F_rho = [(k^2+1) E(m) - 2 K(m)] / [(k^2-1) E(m)], m = 1 - 1/k^2 (Harris &
    Kotzalas Eq. 6.24) by Brent's method; F_rho = 0 returns the circle (1, pi/2, pi/2).

    Parameters: F_rho [-] in [0, F(k=1e4) ~ 1 - 2e-7].
    Returns (k [-], K(m) [-], E(m) [-]).
    """
    F = float(F_rho)
    F_hi = _F_of_k(_K_MAX)
    if not (math.isfinite(F) and 0.0 <= F <= F_hi):
        raise ValueError(f"F_rho = {F_rho!r} is invalid; allowed range: [0, {F_hi:.9f}] "
                         f"(k = a/b up to {_K_MAX:g}; F -> 1 is a line contact)")
    if F == 0.0:
        return 1.0, 0.5 * math.pi, 0.5 * math.pi
    k = brentq(lambda kk: _F_of_k(kk) - F, 1.0, _K_MAX, xtol=1e-15, rtol=4.0 * np.finfo(float).eps,
               maxiter=500)
    K, E = _elliptic_KE(k)
    return float(k), K, E


def hamrock_brewe(Rx: float, Ry: float) -> tuple[float, float, float]:
    """Hamrock & Brewe (1983) approximations (k, K, E) for alpha_r = max(Rx,Ry)/min(Rx,Ry).

    k ~ 1.0339 alpha_r^0.6360, E ~ 1.0003 + 0.5968/alpha_r, K ~ 1.5277 + 0.6023 ln(alpha_r).
    Rx, Ry equivalent radii [m] (> 0).  Returns (k [-], K [-], E [-]).
    """
    Rx = _check_positive("Rx", Rx)
    Ry = _check_positive("Ry", Ry)
    ar = max(Rx, Ry) / min(Rx, Ry)
    return 1.0339 * ar ** 0.6360, 1.5277 + 0.6023 * math.log(ar), 1.0003 + 0.5968 / ar


# ---------------------------------------------------------------------------
# constants per contact type
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ContactConstants:
    """Load-independent Hertz constants of one contact type.

    Attributes (SI):
        K        load-deflection constant [N/m^1.5], Q = K delta^1.5
        a_coef   semi-major axis coefficient [m/N^(1/3)], a = a_coef Q^(1/3)
        b_coef   semi-minor axis coefficient [m/N^(1/3)], b = b_coef Q^(1/3)
        delta_coef  approach coefficient [m/N^(2/3)], delta = delta_coef Q^(2/3)
        Sum_rho  curvature sum [1/m]
        F_rho    curvature difference [-]
        k        ellipticity a/b [-]
        ellK, ellE  complete elliptic integrals K(m), E(m), m = 1 - 1/k^2 [-]
        Rx, Ry   equivalent radii [m] (a lies along the plane of max(Rx, Ry))
        E_star   contact modulus [Pa], 1/E* = sum (1 - nu^2)/E
        method   'exact' or 'hamrock_brewe'
    """

    K: float
    a_coef: float
    b_coef: float
    delta_coef: float
    Sum_rho: float
    F_rho: float
    k: float
    ellK: float
    ellE: float
    Rx: float
    Ry: float
    E_star: float
    method: str = "exact"

    def semi_axes(self, Q: float) -> tuple[float, float]:
        """(a, b) [m] at normal load Q [N] (0 for Q <= 0)."""
        c = max(float(Q), 0.0) ** (1.0 / 3.0)
        return self.a_coef * c, self.b_coef * c

    def deflection(self, Q: float) -> float:
        """Elastic approach delta [m] at load Q [N] (0 for Q <= 0)."""
        return self.delta_coef * max(float(Q), 0.0) ** (2.0 / 3.0)

    def load(self, delta: float) -> float:
        """Normal load Q = K delta^1.5 [N] at approach delta [m] (0 for delta <= 0)."""
        return self.K * max(float(delta), 0.0) ** 1.5

    def p_max(self, Q: float) -> float:
        """Maximum contact pressure 3Q/(2 pi a b) [Pa] at load Q [N]."""
        a, b = self.semi_axes(Q)
        return 0.0 if a == 0.0 else 3.0 * Q / (2.0 * math.pi * a * b)


def contact_constants(rho_x: float, rho_y: float, E_star: float, method: str = "exact"
                      ) -> ContactConstants:
    """Hertz constants from summed principal curvatures.

    Parameters: rho_x = 1/Rx, rho_y = 1/Ry [1/m] (summed over both bodies, each > 0);
    E_star [Pa] (> 0, Johnson convention); method 'exact' (default, Harris Eq. 6.24-6.44)
    or 'hamrock_brewe' (1983 curve fits).
    """
    E_star = _check_positive("E_star", E_star)
    S, F, Rx, Ry = _sums_from_rho(rho_x, rho_y)
    if method == "exact":
        k, K, E = solve_ellipticity(F)
    elif method == "hamrock_brewe":
        k, K, E = hamrock_brewe(Rx, Ry)
    else:
        raise ValueError(f"method = {method!r} is invalid; allowed: 'exact' or 'hamrock_brewe'")
    a_star = (2.0 * k * k * E / math.pi) ** (1.0 / 3.0)
    b_star = (2.0 * E / (math.pi * k)) ** (1.0 / 3.0)
    d_star = (2.0 * K / math.pi) * (math.pi / (2.0 * k * k * E)) ** (1.0 / 3.0)
    c = (3.0 / (2.0 * E_star * S)) ** (1.0 / 3.0)
    Kc = (4.0 * math.sqrt(2.0) / 3.0) * E_star * S ** -0.5 * d_star ** -1.5
    return ContactConstants(
        K=Kc, a_coef=a_star * c, b_coef=b_star * c, delta_coef=d_star * c * c * S / 2.0,
        Sum_rho=S, F_rho=F, k=k, ellK=K, ellE=E, Rx=Rx, Ry=Ry, E_star=E_star, method=method)


def contact_constants_from_radii(r1x: float, r1y: float, r2x: float, r2y: float,
                                 E_star: float, method: str = "exact") -> ContactConstants:
    """Hertz constants from the principal radii [m] of two bodies (sign convention of
    :func:`curvature_from_radii`) and E_star [Pa]."""
    rho_x = _curvature("r1x", r1x) + _curvature("r2x", r2x)
    rho_y = _curvature("r1y", r1y) + _curvature("r2y", r2y)
    return contact_constants(rho_x, rho_y, E_star, method)


def ball_race_constants(Dw: float, f: float, gamma: float, race: str, E_star: float,
                        method: str = "exact", stiffness_scale: float = 1.0) -> ContactConstants:
    """Hertz constants of a ball-race contact (see :func:`ball_race_curvature`).

    ``stiffness_scale`` s multiplies the load-deflection constant only, Q = s K delta^1.5
    (``ModelOptions.inner_stiffness_scale`` / ``outer_stiffness_scale``); the semi-axes at a
    given load are kept."""
    rho_x, rho_y = _ball_race_rho(Dw, f, gamma, race)
    c = contact_constants(rho_x, rho_y, E_star, method)
    return c if stiffness_scale == 1.0 else replace(c, K=c.K * stiffness_scale)


def ball_pocket_constants(Dw: float, Dp: float, E_star: float, method: str = "exact"
                          ) -> ContactConstants:
    """Hertz constants of a ball in a cylindrical pocket (see :func:`ball_pocket_curvature`)."""
    rho_x, rho_y = _ball_pocket_rho(Dw, Dp)
    return contact_constants(rho_x, rho_y, E_star, method)


# ---------------------------------------------------------------------------
# numba kernels for the dynamics
# ---------------------------------------------------------------------------
@njit(cache=True)
def hertz_force(delta: float, K: float) -> tuple[float, float]:
    """Q = K delta^1.5 [N] and contact stiffness dQ/ddelta = 1.5 K delta^0.5 [N/m];
    (0, 0) for delta <= 0.  delta [m], K [N/m^1.5]."""
    if delta <= 0.0:
        return 0.0, 0.0
    s = math.sqrt(delta)
    return K * delta * s, 1.5 * K * s


@njit(cache=True)
def hertz_from_constants(Q: float, K: float, a_coef: float, b_coef: float) -> tuple[float, float]:
    """Semi-axes (a, b) [m] at load Q [N]: a = a_coef Q^(1/3), b = b_coef Q^(1/3).

    K [N/m^1.5] is accepted for a uniform call signature and is not needed here.
    (0, 0) for Q <= 0.
    """
    if Q <= 0.0:
        return 0.0, 0.0
    c = Q ** (1.0 / 3.0)
    return a_coef * c, b_coef * c


@njit(cache=True)
def hertz_deflection(Q: float, K: float) -> float:
    """Approach delta = (Q/K)^(2/3) [m] at load Q [N]; 0 for Q <= 0."""
    if Q <= 0.0:
        return 0.0
    return (Q / K) ** (2.0 / 3.0)


@njit(cache=True)
def hertz_contact_state(delta: float, K: float, a_coef: float, b_coef: float
                        ) -> tuple[float, float, float, float]:
    """From approach delta [m]: (Q [N], a [m], b [m], p_max [Pa]); zeros if delta <= 0.

    Q = K delta^1.5, a = a_coef Q^(1/3), b = b_coef Q^(1/3), p_max = 3Q/(2 pi a b).
    """
    if delta <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    Q = K * delta * math.sqrt(delta)
    c = Q ** (1.0 / 3.0)
    a = a_coef * c
    b = b_coef * c
    return Q, a, b, 1.5 * Q / (math.pi * a * b)
