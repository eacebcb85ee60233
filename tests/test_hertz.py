"""Tests of bearing_model.hertz against independent references.

References used:
* physics.md Sec. 3 table (computed independently from Harris' formulas), 7204AC geometry.
* Johnson, Contact Mechanics (1985) Eq. 4.22-4.23: sphere contacts, with 1/E* = sum (1-nu^2)/E,
  1/R = 1/R1 + 1/R2:  a = (3 Q R / (4 E*))^(1/3),  delta = a^2 / R,  p0 = 3 Q / (2 pi a^2).
* Boussinesq surface displacement (Johnson Eq. 3.?? / Sec. 3.4), evaluated numerically here:
  u_z(x, y) = 1/(pi E*) * integral p(x', y') / r dA'; a Hertz solution must give
  u_z = delta - x^2/(2 R_major) - y^2/(2 R_minor) everywhere inside the ellipse.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from bearing_model import hertz as h

DW = 7.938e-3
DM = 33.5e-3
ALPHA = math.radians(25.0)
E_STEEL = h.effective_modulus(200e9, 0.28, 200e9, 0.28)


def gamma():
    return h.contact_gamma(DW, ALPHA, DM)


# ---------------------------------------------------------------------------
# effective modulus
# ---------------------------------------------------------------------------
def test_effective_modulus_conventions():
    # physics.md: E* = 108.5 GPa steel-steel; 3.32 GPa nylon 66 - steel
    assert E_STEEL == pytest.approx(108.5e9, abs=0.05e9)
    assert h.effective_modulus(2.83e9, 0.4, 200e9, 0.28) == pytest.approx(3.32e9, abs=0.005e9)
    # identical bodies: E* = E / (2 (1 - nu^2))
    assert h.effective_modulus(1e9, 0.3, 1e9, 0.3) == pytest.approx(1e9 / (2 * 0.91), rel=1e-14)
    # rigid body 2 -> E* = E1 / (1 - nu1^2)
    assert h.effective_modulus(1e9, 0.3, 1e30, 0.3) == pytest.approx(1e9 / 0.91, rel=1e-12)


def test_gamma():
    assert gamma() == pytest.approx(0.2148, abs=5e-5)  # physics.md Sec. 1


# ---------------------------------------------------------------------------
# physics.md Sec. 3 table: alpha = 25 deg, f = 0.52 / 0.53
# ---------------------------------------------------------------------------
def test_physics_table_inner():
    S, F, Rx, Ry = h.ball_race_curvature(DW, 0.52, gamma(), "inner")
    assert S * 1e-3 == pytest.approx(0.3305, abs=5e-5)
    assert F == pytest.approx(0.9414, abs=5e-5)
    c = h.ball_race_constants(DW, 0.52, gamma(), "inner", E_STEEL)
    assert c.k == pytest.approx(9.42, abs=5e-3)
    assert c.K == pytest.approx(2.42e10, abs=5e7)
    a, b = c.semi_axes(50.0)
    assert a * 1e6 == pytest.approx(494, abs=0.5)
    assert b * 1e6 == pytest.approx(52, abs=0.5)
    assert c.deflection(50.0) * 1e6 == pytest.approx(1.62, abs=5e-3)
    assert c.p_max(50.0) * 1e-6 == pytest.approx(923, abs=0.5)
    assert Rx < Ry  # rolling direction is the tighter one; a lies transverse


def test_physics_table_outer():
    S, F, _, _ = h.ball_race_curvature(DW, 0.53, gamma(), "outer")
    assert S * 1e-3 == pytest.approx(0.2217, abs=5e-5)
    assert F == pytest.approx(0.8713, abs=5e-5)
    c = h.ball_race_constants(DW, 0.53, gamma(), "outer", E_STEEL)
    assert c.k == pytest.approx(5.69, abs=5e-3)
    assert c.K == pytest.approx(2.25e10, abs=5e7)
    assert c.deflection(50.0) * 1e6 == pytest.approx(1.70, abs=5e-3)
    assert c.p_max(50.0) * 1e-6 == pytest.approx(824, abs=0.5)


def test_ball_race_closed_form_sums():
    # physics.md closed forms, written independently of the module's rho_x / rho_y split
    g = gamma()
    for f in (0.515, 0.525, 0.53618):
        S, F, _, _ = h.ball_race_curvature(DW, f, g, "inner")
        assert S == pytest.approx((4 - 1 / f + 2 * g / (1 - g)) / DW, rel=1e-13)
        assert F == pytest.approx((1 / f + 2 * g / (1 - g)) / (4 - 1 / f + 2 * g / (1 - g)), rel=1e-13)
        S, F, _, _ = h.ball_race_curvature(DW, f, g, "outer")
        assert S == pytest.approx((4 - 1 / f - 2 * g / (1 + g)) / DW, rel=1e-13)
        assert F == pytest.approx((1 / f - 2 * g / (1 + g)) / (4 - 1 / f - 2 * g / (1 + g)), rel=1e-13)


def test_ball_race_equals_general_radii():
    # inner: ball (Dw/2, Dw/2), race r_x = (d_m - Dw cos a)/(2 cos a) convex, groove -f Dw
    g = gamma()
    r_race = DW * (1 - g) / (2 * g)
    S1 = h.ball_race_curvature(DW, 0.525, g, "inner")
    S2 = h.curvature_from_radii(DW / 2, DW / 2, r_race, -0.525 * DW)
    np.testing.assert_allclose(S1, S2, rtol=1e-12)
    r_race_o = -DW * (1 + g) / (2 * g)
    S1 = h.ball_race_curvature(DW, 0.53618, g, "outer")
    S2 = h.curvature_from_radii(DW / 2, DW / 2, r_race_o, -0.53618 * DW)
    np.testing.assert_allclose(S1, S2, rtol=1e-12)


# ---------------------------------------------------------------------------
# Johnson closed forms (circular contacts)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("R1,R2", [(5e-3, math.inf), (5e-3, 12e-3), (4e-3, -4.2e-3), (0.1, -0.5)])
def test_sphere_contacts_match_johnson(R1, R2):
    Q = 37.0
    Es = h.effective_modulus(200e9, 0.3, 70e9, 0.33)
    R = 1.0 / (1.0 / R1 + (0.0 if math.isinf(R2) else 1.0 / R2))
    a_j = (3 * Q * R / (4 * Es)) ** (1 / 3)
    d_j = a_j ** 2 / R
    p_j = 3 * Q / (2 * math.pi * a_j ** 2)
    c = h.contact_constants_from_radii(R1, R1, R2, R2, Es)
    assert c.k == 1.0 and c.F_rho == 0.0
    a, b = c.semi_axes(Q)
    assert a == pytest.approx(a_j, rel=1e-12)
    assert b == pytest.approx(a_j, rel=1e-12)
    assert c.deflection(Q) == pytest.approx(d_j, rel=1e-12)
    assert c.p_max(Q) == pytest.approx(p_j, rel=1e-12)
    # Johnson Eq. 4.23 rearranged: Q = (4/3) E* R^0.5 delta^1.5
    assert c.K == pytest.approx(4 / 3 * Es * math.sqrt(R), rel=1e-12)


def test_circular_limit_is_continuous():
    # F -> 0: k -> 1 smoothly with F = 3 m / 8 + O(m^2), m = 1 - 1/k^2
    base = h.contact_constants(200.0, 200.0, E_STEEL)
    for eps in (1e-12, 1e-9, 1e-6, 1e-4, 1e-2):
        c = h.contact_constants(200.0 * (1 + eps), 200.0 * (1 - eps), E_STEEL)
        m = 1 - 1 / c.k ** 2
        assert m == pytest.approx(8 * c.F_rho / 3, rel=2 * eps + 1e-9 + 3 * c.F_rho)
        assert c.k >= 1.0
        for name in ("K", "a_coef", "b_coef", "delta_coef"):
            assert getattr(c, name) == pytest.approx(getattr(base, name), rel=10 * math.sqrt(eps) + 1e-9)


def test_series_and_direct_branch_agree():
    # F(k) switches from series to scipy elliptic integrals at m = 0.1
    from scipy.special import ellipe, ellipk

    for m in (0.02, 0.0999, 0.1001, 0.3):
        k = 1 / math.sqrt(1 - m)
        K, E = ellipk(m), ellipe(m)
        direct = ((k * k + 1) * E - 2 * K) / ((k * k - 1) * E)
        assert h._F_of_k(k) == pytest.approx(direct, rel=1e-10)


# ---------------------------------------------------------------------------
# Boussinesq check of the exact elliptical solution (independent of Harris' algebra)
# ---------------------------------------------------------------------------
def _boussinesq_uz(x0, y0, a, b, p0, Es):
    """u_z at (x0, y0) under p = p0 sqrt(1 - x^2/a^2 - y^2/b^2): polar integration around the
    point, radial integral analytic (the 1/r singularity cancels with the area element)."""
    c0 = 1 - x0 ** 2 / a ** 2 - y0 ** 2 / b ** 2

    def ray(t):
        c, s = math.cos(t), math.sin(t)
        al = c * c / a ** 2 + s * s / b ** 2
        be = x0 * c / a ** 2 + y0 * s / b ** 2
        R2 = c0 / al + (be / al) ** 2
        R = math.sqrt(R2)
        u0 = be / al
        I0 = 0.5 * (u0 * math.sqrt(max(R2 - u0 * u0, 0.0)) + R2 * math.asin(max(-1.0, min(1.0, u0 / R))))
        return math.sqrt(al) * (R2 * math.pi / 4 - I0)

    val, _ = quad(ray, 0.0, 2 * math.pi, epsabs=0, epsrel=1e-12, limit=400)
    return p0 * val / (math.pi * Es)


@pytest.mark.parametrize("case", ["inner", "outer", "pocket", "crossed"])
def test_exact_solution_satisfies_boussinesq(case):
    Q = 50.0
    if case == "pocket":
        Es = h.effective_modulus(2.83e9, 0.4, 200e9, 0.28)
        c = h.ball_pocket_constants(DW, DW + 0.24e-3, Es)
        Q = 5.0
    elif case == "crossed":
        Es = h.effective_modulus(200e9, 0.3, 200e9, 0.3)
        c = h.contact_constants_from_radii(2e-3, math.inf, math.inf, 9e-3, Es)  # crossed cylinders
    else:
        Es = E_STEEL
        c = h.ball_race_constants(DW, 0.525 if case == "inner" else 0.53618, gamma(), case, Es)
    a, b = c.semi_axes(Q)
    d = c.deflection(Q)
    p0 = c.p_max(Q)
    R_major, R_minor = max(c.Rx, c.Ry), min(c.Rx, c.Ry)  # a lies along the larger radius
    # load balance of the semi-ellipsoid
    assert 2 / 3 * math.pi * a * b * p0 == pytest.approx(Q, rel=1e-13)
    for fx, fy in [(0, 0), (0.5, 0), (0, 0.5), (0.6, 0.6), (-0.9, 0.2)]:
        x, y = fx * a, fy * b
        uz = _boussinesq_uz(x, y, a, b, p0, Es)
        gap = x * x / (2 * R_major) + y * y / (2 * R_minor)
        assert uz == pytest.approx(d - gap, rel=1e-7), (fx, fy)


# ---------------------------------------------------------------------------
# load-deflection and pressure consistency, numba kernels
# ---------------------------------------------------------------------------
def test_load_deflection_and_pressure_consistency():
    for race, f in (("inner", 0.525), ("outer", 0.53618)):
        c = h.ball_race_constants(DW, f, gamma(), race, E_STEEL)
        for Q in (1.0, 15.0, 50.0, 400.0, 3000.0):
            d = c.deflection(Q)
            assert c.K * d ** 1.5 == pytest.approx(Q, rel=1e-12)
            assert c.load(d) == pytest.approx(Q, rel=1e-12)
            a, b = c.semi_axes(Q)
            assert a / b == pytest.approx(c.k, rel=1e-12)
            assert c.p_max(Q) == pytest.approx(3 * Q / (2 * math.pi * a * b), rel=1e-14)


def test_numba_kernels_match_python():
    c = h.ball_race_constants(DW, 0.525, gamma(), "inner", E_STEEL)
    d = c.deflection(123.0)
    Q, a, b, p = h.hertz_contact_state(d, c.K, c.a_coef, c.b_coef)
    assert Q == pytest.approx(123.0, rel=1e-12)
    np.testing.assert_allclose((a, b), c.semi_axes(123.0), rtol=1e-12)
    assert p == pytest.approx(c.p_max(123.0), rel=1e-12)
    np.testing.assert_allclose(h.hertz_from_constants(123.0, c.K, c.a_coef, c.b_coef), c.semi_axes(123.0),
                               rtol=1e-12)
    assert h.hertz_deflection(123.0, c.K) == pytest.approx(d, rel=1e-12)
    F, kstiff = h.hertz_force(d, c.K)
    assert F == pytest.approx(123.0, rel=1e-12)
    eps = 1e-6 * d
    assert kstiff == pytest.approx((h.hertz_force(d + eps, c.K)[0] - h.hertz_force(d - eps, c.K)[0]) / (2 * eps),
                                   rel=1e-6)
    # no contact
    assert h.hertz_force(-1e-9, c.K) == (0.0, 0.0)
    assert h.hertz_contact_state(0.0, c.K, c.a_coef, c.b_coef) == (0.0, 0.0, 0.0, 0.0)
    assert h.hertz_from_constants(-1.0, c.K, c.a_coef, c.b_coef) == (0.0, 0.0)
    assert h.hertz_deflection(0.0, c.K) == 0.0


# ---------------------------------------------------------------------------
# pocket contact
# ---------------------------------------------------------------------------
def test_pocket_contact_constant():
    Es = h.effective_modulus(2.83e9, 0.4, 200e9, 0.28)
    c = h.ball_pocket_constants(DW, DW + 0.24e-3, Es)
    assert c.K == pytest.approx(8.4e8, rel=0.01)  # physics.md "K ~ 8.4e8 N/m^1.5"
    assert c.Rx == pytest.approx(DW / 2, rel=1e-14)
    assert 1 / c.Ry == pytest.approx(2 / DW - 2 / (DW + 0.24e-3), rel=1e-12)
    # same contact through the general radii interface: ball (+) in concave cylinder (inf, -Dp/2)
    c2 = h.contact_constants_from_radii(DW / 2, DW / 2, math.inf, -(DW + 0.24e-3) / 2, Es)
    assert c2.K == pytest.approx(c.K, rel=1e-12)


# ---------------------------------------------------------------------------
# Hamrock-Brewe approximations vs exact
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("alpha_r", [3.0, 4.0, 6.0, 10.0, 15.0, 20.0, 25.0, 30.0])
def test_hamrock_brewe_within_2_percent(alpha_r):
    Rx = 3e-3
    ex = h.contact_constants(1 / Rx, 1 / (alpha_r * Rx), E_STEEL)
    ap = h.contact_constants(1 / Rx, 1 / (alpha_r * Rx), E_STEEL, method="hamrock_brewe")
    Q = 80.0
    for name in ("k", "ellK", "ellE", "K", "a_coef", "b_coef", "delta_coef"):
        assert getattr(ap, name) == pytest.approx(getattr(ex, name), rel=0.02), name
    assert ap.p_max(Q) == pytest.approx(ex.p_max(Q), rel=0.02)


def test_hamrock_brewe_near_circle_errors_documented():
    # The 1983 fits are not exact at alpha_r = 1 (k = 1, K = E = pi/2 exactly); the module
    # docstring quotes these errors, so pin them here.
    ex = h.contact_constants(300.0, 300.0, E_STEEL)
    ap = h.contact_constants(300.0, 300.0, E_STEEL, method="hamrock_brewe")
    assert ap.k / ex.k - 1 == pytest.approx(0.0339, abs=1e-12)
    assert ap.a_coef / ex.a_coef - 1 == pytest.approx(0.028, abs=5e-4)
    assert ap.delta_coef / ex.delta_coef - 1 == pytest.approx(-0.054, abs=5e-4)
    assert ap.p_max(10.0) / ex.p_max(10.0) - 1 == pytest.approx(-0.022, abs=5e-4)


def test_hamrock_brewe_bearing_contacts_within_2_percent():
    # Brief: approximations within 2 % of exact.  Measured worst case: k +1.6 %, K +1.7 % for
    # the inner race with f = 0.52 (alpha_r = 33, just outside [1, 30]); default geometry
    # (f_i = 0.525, alpha_r = 26.7) is within 1.1 %.
    for race, f in (("inner", 0.525), ("outer", 0.53618), ("inner", 0.52), ("outer", 0.53)):
        ex = h.ball_race_constants(DW, f, gamma(), race, E_STEEL)
        ap = h.ball_race_constants(DW, f, gamma(), race, E_STEEL, method="hamrock_brewe")
        for name in ("k", "K", "a_coef", "b_coef", "delta_coef"):
            assert getattr(ap, name) == pytest.approx(getattr(ex, name), rel=0.02), (race, name)


# ---------------------------------------------------------------------------
# invalid inputs
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: h.effective_modulus(-1.0, 0.3, 200e9, 0.3), "E1"),
        (lambda: h.effective_modulus(200e9, 0.6, 200e9, 0.3), "nu1"),
        (lambda: h.effective_modulus(200e9, 0.3, 200e9, -1.0), "nu2"),
        (lambda: h.ball_race_curvature(DW, 0.5, 0.2, "inner"), "f"),
        (lambda: h.ball_race_curvature(DW, 0.52, 1.0, "inner"), "gamma"),
        (lambda: h.ball_race_curvature(0.0, 0.52, 0.2, "inner"), "Dw"),
        (lambda: h.ball_race_curvature(DW, 0.52, 0.2, "middle"), "race"),
        (lambda: h.ball_pocket_curvature(DW, DW), "Dp"),
        (lambda: h.curvature_from_radii(1e-3, 1e-3, -0.9e-3, 2e-3), "rho_x"),
        (lambda: h.curvature_from_radii(1e-3, 0.0, 1e-3, 1e-3), "r1y"),
        (lambda: h.contact_constants(100.0, 100.0, 0.0), "E_star"),
        (lambda: h.contact_constants(100.0, 0.0, 1e9), "rho_y"),
        (lambda: h.contact_constants(100.0, 10.0, 1e9, method="foo"), "method"),
        (lambda: h.solve_ellipticity(1.0), "F_rho"),
        (lambda: h.solve_ellipticity(-0.1), "F_rho"),
        (lambda: h.contact_gamma(DW, ALPHA, DW / 2), "d_m"),
        (lambda: h.contact_gamma(DW, 2.0, DM), "alpha"),
    ],
)
def test_invalid_inputs(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_error_message_names_value_and_range():
    with pytest.raises(ValueError, match=r"f = 0\.49 .*allowed range: \(0\.5, inf\)"):
        h.ball_race_curvature(DW, 0.49, 0.2, "inner")
