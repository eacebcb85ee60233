"""Tests of bearing_model.quasistatic against independent references.

References:
* Harris & Kotzalas, Rolling Bearing Analysis 5th ed. (Vol. 1 Ch. 7 / Vol. 2 Ch. 3):
  pure thrust load, Fa / (Z K_n A^1.5) = sin a (cos a0 / cos a - 1)^1.5, solved here with brentq;
  K_n = (K_i^(-2/3) + K_o^(-2/3))^(-3/2) for the two contacts in series.
* Stribeck / Harris radial load integral J_r(eps = 0.5) = 0.2288 for zero clearance, and the
  discrete sum it approximates, Fr = Q_max sum cos^2.5 psi_j.
* Harris' ball kinematics in the tan(beta) form (written out again here) and physics.md Sec. 4
  (epicyclic cage speed 0.3926 x shaft, 7852 r/min at 20,000 r/min).
* Newton's third law and the ring/ball force balances, recomputed from the reported per-ball
  quantities with geometry written independently in this file.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from bearing_model import hertz as h
from bearing_model import quasistatic as qs
from bearing_model.parameters import BearingSpec, OperatingPoint, rpm_to_rad_s
from bearing_model.thermal import at_operating_temperature

SPEC = BearingSpec()


@pytest.fixture(scope="module")
def default_solution():
    # the free-tilt solution (the spec's default holds the tilt)
    return qs.solve(SPEC, OperatingPoint(), tilt="free")


def _series_constant(spec_t):
    """K_n of one ball (both contacts in series) at gamma = Dw cos(alpha0)/d_m [N/m^1.5]."""
    g = spec_t.geometry
    E = h.effective_modulus(200e9, 0.28, 200e9, 0.28)
    gam = g.ball_diameter * math.cos(g.free_contact_angle) / g.pitch_diameter
    Ki = h.ball_race_constants(g.ball_diameter, g.f_inner, gam, "inner", E).K
    Ko = h.ball_race_constants(g.ball_diameter, g.f_outer, gam, "outer", E).K
    return (Ki ** (-2 / 3) + Ko ** (-2 / 3)) ** -1.5


# ---------------------------------------------------------------------------
# static references
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("tilt", ["fixed", "free"])
def test_pure_axial_static_matches_harris_closed_form(tilt):
    Fa = 2000.0
    s = qs.solve(SPEC, OperatingPoint(0.0, Fa, 0.0), tilt=tilt)
    g = at_operating_temperature(SPEC).geometry
    Z, A = g.n_balls, g.groove_center_distance
    a0 = math.acos(1.0 - g.radial_clearance / (2.0 * A))
    Kn = _series_constant(at_operating_temperature(SPEC))
    lhs = Fa / (Z * Kn * A ** 1.5)
    alpha = brentq(lambda a: math.sin(a) * (math.cos(a0) / math.cos(a) - 1.0) ** 1.5 - lhs,
                   a0 + 1e-9, 0.5 * math.pi - 1e-6, xtol=1e-15)
    Q = Fa / (Z * math.sin(alpha))
    # every ball carries the same load, at both races (no speed)
    np.testing.assert_allclose(s.Qi, Q, rtol=1e-9)
    np.testing.assert_allclose(s.Qo, Q, rtol=1e-9)
    np.testing.assert_allclose(s.alpha_i, alpha, atol=1e-10)
    np.testing.assert_allclose(s.alpha_o, alpha, atol=1e-10)
    # axial displacement: (A + delta_n) sin a - A sin a0 with delta_n = A (cos a0/cos a - 1)
    da = A * math.cos(a0) * math.tan(alpha) - A * math.sin(a0)
    assert s.displacement[0] == pytest.approx(da, rel=1e-8)
    np.testing.assert_allclose(s.displacement[1:3], 0.0, atol=1e-15)
    np.testing.assert_allclose(s.displacement[3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(s.omega_m, 0.0)
    assert s.residual_norm < 1e-9


def test_axial_stiffness_matches_closed_form_derivative():
    Fa = 1000.0
    op = OperatingPoint(0.0, Fa, 0.0)
    s = qs.solve(SPEC, op, tilt="fixed")
    K = qs.stiffness(SPEC, op, tilt="fixed", solution=s)
    g = at_operating_temperature(SPEC).geometry
    Z, A = g.n_balls, g.groove_center_distance
    a0 = g.free_contact_angle
    Kn = _series_constant(at_operating_temperature(SPEC))
    u = A * math.sin(a0) + s.displacement[0]
    w = A * math.cos(a0)
    L = math.hypot(u, w)
    # Fa(u) = Z Kn (L - A)^1.5 u / L, differentiated by hand
    dF = Z * Kn * (1.5 * (L - A) ** 0.5 * (u / L) ** 2 + (L - A) ** 1.5 * (1.0 / L - u * u / L ** 3))
    assert K[0, 0] == pytest.approx(dF, rel=1e-6)
    # axisymmetric load and Z = 10 balls: isotropic radial and tilt stiffness
    assert K[1, 1] == pytest.approx(K[2, 2], rel=1e-6)
    assert K[3, 3] == pytest.approx(K[4, 4], rel=1e-6)
    assert np.all(np.diag(K) > 0)


def test_stiffness_symmetric_at_zero_speed_and_consistent_with_solve():
    # conservative (Hertz potential) at zero speed: K symmetric up to the first-order tilt model
    op = OperatingPoint(0.0, 2000.0, 800.0)
    s = qs.solve(SPEC, op, tilt="fixed")
    K = qs.stiffness(SPEC, op, tilt="fixed", solution=s)
    scale = np.sqrt(np.outer(np.diag(K), np.diag(K)))
    assert np.max(np.abs(K - K.T) / scale) < 1e-3
    # a small load increment moves the ring by K^-1 dF (translations, tilts held)
    dF = 5.0
    s2 = qs.solve(SPEC, OperatingPoint(0.0, 2000.0, 800.0 + dF), tilt="fixed")
    dd = np.linalg.solve(K[:3, :3], np.array([0.0, dF, 0.0]))
    np.testing.assert_allclose(s2.displacement[:3] - s.displacement[:3], dd, rtol=2e-2, atol=1e-12)


def test_radial_zero_clearance_stribeck_distribution():
    spec = SPEC.replace(**{"geometry.radial_clearance": 0.0, "environment.thermal_contraction": False})
    dy = 10e-6
    br = qs.ring_response(spec, OperatingPoint(0.0, 1.0, 0.0), [0.0, dy, 0.0, 0.0, 0.0])
    Kn = _series_constant(spec)
    psi = 2 * np.pi * np.arange(10) / 10
    cp = np.cos(psi)
    # ball on the load line: groove centres stay collinear, exact
    assert br.Qi[0] == pytest.approx(Kn * dy ** 1.5, rel=1e-9)
    # other balls (alpha0 = 0): the total approach is r - rho, rho = distance of the ball
    # centre from the displaced ring axis: r - sqrt(r^2 - 2 r dy cos psi + dy^2), r = d_m/2;
    # = dy cos psi - (dy sin psi)^2/(2 r) + ..., the Stribeck value to first order
    r = 0.5 * spec.geometry.pitch_diameter
    s_tot = r - np.sqrt(r * r - 2 * r * dy * cp + dy * dy)
    Qref = Kn * np.maximum(s_tot, 0.0) ** 1.5
    loaded = cp > 0
    np.testing.assert_allclose(br.Qi[loaded], Qref[loaded], rtol=1e-5)
    np.testing.assert_allclose(br.Qi[loaded], Kn * (dy * cp[loaded]) ** 1.5, rtol=2e-3)  # Stribeck
    assert np.all(br.Qi[~loaded] == 0.0)
    # each normal passes through the displaced ring axis: y-direction cosine (r cos psi - dy)/rho
    rho = np.sqrt(r * r - 2 * r * dy * cp + dy * dy)
    Fr = -br.reaction_force[1]
    assert Fr == pytest.approx(np.sum(Qref * (r * cp - dy) / rho), rel=1e-5)
    assert Fr == pytest.approx(np.sum(Kn * (dy * cp[loaded]) ** 1.5 * cp[loaded]), rel=2e-3)  # Stribeck
    # Harris J_r(0.5) = 0.2288 is the integral the discrete Z = 10 sum (0.2284) approximates
    Jr = quad(lambda p: math.cos(p) ** 2.5, -0.5 * math.pi, 0.5 * math.pi)[0] / (2 * math.pi)
    assert Jr == pytest.approx(0.2288, abs=1e-4)
    assert Fr / (10 * br.Qi[0]) == pytest.approx(Jr, rel=3e-3)


# ---------------------------------------------------------------------------
# global and per-ball equilibrium, symmetry
# ---------------------------------------------------------------------------
def _inner_groove_centre(b, d, x_ci, R_ci):
    """Independent re-implementation: nearest point of the tilted inner groove-centre circle."""
    O = np.asarray(d[:3])
    # R = Rz(theta_z) Ry(theta_y), composed from the two elementary rotations
    cy, sy, cz, sz = math.cos(d[3]), math.sin(d[3]), math.cos(d[4]), math.sin(d[4])
    Ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    Rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    R = Rz @ Ry
    up = R.T @ (b - O)
    rho = math.hypot(up[1], up[2])
    gp = np.array([x_ci, R_ci * up[1] / rho, R_ci * up[2] / rho])
    return O + R @ gp


@pytest.mark.parametrize("tilt", ["fixed", "free"])
def test_newton_third_law_and_ball_balance_default_case(tilt, default_solution):
    op = OperatingPoint()
    s = default_solution if tilt == "free" else qs.solve(SPEC, op, tilt=tilt)
    assert s.tilt == tilt
    F = s.force_on_ring.sum(axis=0)
    applied = np.array([op.axial_load, op.radial_load, 0.0])
    np.testing.assert_allclose(F, -applied, rtol=0, atol=1e-8 * np.linalg.norm(applied))
    np.testing.assert_allclose(s.reaction_force, F, rtol=1e-14, atol=1e-12)
    if tilt == "free":
        np.testing.assert_allclose(s.reaction_moment[1:], [0.0, -op.moment_load],
                                   atol=1e-8 * np.linalg.norm(applied) * 0.0167)
    else:
        # pressure centre of the ACBB: Mz ~ Fr (d_m/2) tan(alpha) (sign: ring frame convention)
        a = np.mean(s.alpha_i)
        assert abs(s.reaction_moment[2]) == pytest.approx(op.radial_load * 0.5 * 33.5e-3 * math.tan(a),
                                                          rel=0.15)
    # per ball: loads from the reported positions and the geometry, Q = K delta^1.5
    g = s.spec.geometry
    Dw = g.ball_diameter
    x_ci = g.groove_center_distance * math.sin(g.free_contact_angle)
    R_ci = 0.5 * g.inner_raceway_diameter + g.f_inner * Dw
    R_co = 0.5 * g.outer_raceway_diameter - g.f_outer * Dw
    E = h.effective_modulus(200e9, 0.28, 200e9, 0.28)
    gam = Dw * math.cos(g.free_contact_angle) / g.pitch_diameter
    Ki = h.ball_race_constants(Dw, g.f_inner, gam, "inner", E).K
    Ko = h.ball_race_constants(Dw, g.f_outer, gam, "outer", E).K
    gp = Dw / g.pitch_diameter
    for j in range(s.n_balls):
        c, sn = math.cos(s.psi[j]), math.sin(s.psi[j])
        b = np.array([s.x_b[j], s.r_b[j] * c, s.r_b[j] * sn])
        gi = _inner_groove_centre(b, s.displacement, x_ci, R_ci)
        go = np.array([0.0, R_co * c, R_co * sn])
        di = np.linalg.norm(b - gi) + 0.5 * Dw - g.f_inner * Dw
        do = np.linalg.norm(b - go) + 0.5 * Dw - g.f_outer * Dw
        assert s.Qi[j] == pytest.approx(Ki * di ** 1.5, rel=1e-9)
        assert s.Qo[j] == pytest.approx(Ko * do ** 1.5, rel=1e-9)
        ai, ao = s.alpha_i[j], s.alpha_o[j]
        # Harris kinematics, tan(beta) form, outer-race control
        tb = math.sin(ao) / (math.cos(ao) + gp)
        assert math.tan(s.beta[j]) == pytest.approx(tb, rel=1e-12)
        co, ci = math.cos(ao) + tb * math.sin(ao), math.cos(ai) + tb * math.sin(ai)
        wm = op.shaft_speed * (1 - gp * math.cos(ai)) * co / (
            (1 + gp * math.cos(ao)) * ci + (1 - gp * math.cos(ai)) * co)
        wR = -op.shaft_speed / ((co / (1 + gp * math.cos(ao)) + ci / (1 - gp * math.cos(ai)))
                                * gp * math.cos(s.beta[j]))
        assert s.omega_m[j] == pytest.approx(wm, rel=1e-12)
        assert s.omega_R[j] == pytest.approx(wR, rel=1e-12)
        m = 7800.0 * math.pi * SPEC.geometry.ball_diameter ** 3 / 6  # mass conserved on cooling
        J = m * Dw ** 2 / 10
        Fc = m * s.r_b[j] * wm ** 2
        Mg = J * abs(wR) * wm * math.sin(s.beta[j])
        assert s.centrifugal[j] == pytest.approx(Fc, rel=1e-12)
        assert s.gyro_moment[j] == pytest.approx(Mg, rel=1e-12)
        f = 2 * Mg / Dw  # lambda_o = 2
        # ball balance in its plane (normals lean out of the plane by < 1e-3 rad: cos ~ 1 - 5e-7)
        ax = s.Qi[j] * math.sin(ai) - s.Qo[j] * math.sin(ao) - f * math.cos(ao)
        rad = s.Qi[j] * math.cos(ai) - s.Qo[j] * math.cos(ao) + f * math.sin(ao) + Fc
        assert abs(ax) < 1e-5 * s.Qo[j]
        assert abs(rad) < 1e-5 * s.Qo[j]
        assert abs(s.cage_force[j]) < 2e-3 * s.Qo[j]
        np.testing.assert_allclose(s.spin[j], [wm + wR * math.cos(s.beta[j]),
                                               -wR * math.sin(s.beta[j]), 0.0], rtol=1e-12)


def test_mirror_symmetry_about_the_load_line(default_solution):
    s = default_solution
    Z = s.n_balls
    for j in range(1, Z):
        k = Z - j
        assert s.Qi[j] == pytest.approx(s.Qi[k], rel=1e-8)
        assert s.Qo[j] == pytest.approx(s.Qo[k], rel=1e-8)
        assert s.alpha_o[j] == pytest.approx(s.alpha_o[k], abs=1e-10)
    assert abs(s.displacement[2]) < 1e-12  # delta_z
    assert abs(s.displacement[3]) < 1e-10  # theta_y
    # tilt held: the load peaks on the load line (+y) and falls monotonically to the opposite side
    sf = qs.solve(SPEC, OperatingPoint(), tilt="fixed")
    assert np.all(np.diff(sf.Qi[: Z // 2 + 1]) < 0)
    np.testing.assert_allclose(sf.Qi[1:], sf.Qi[1:][::-1], rtol=1e-8)


def test_pure_axial_at_speed_all_balls_equal_and_centrifugal_balance():
    op = OperatingPoint.from_rpm(20000.0, 400.0)
    s = qs.solve(SPEC, op, include_gyroscopic=False)
    for arr in (s.Qi, s.Qo, s.alpha_i, s.alpha_o, s.omega_m):
        np.testing.assert_allclose(arr, arr[0], rtol=1e-9)
    # without gyroscopic friction: Qo cos ao - Qi cos ai = Fc, Qo sin ao = Qi sin ai
    np.testing.assert_allclose(s.Qo * np.cos(s.alpha_o) - s.Qi * np.cos(s.alpha_i), s.centrifugal, rtol=1e-8)
    np.testing.assert_allclose(s.Qo * np.sin(s.alpha_o), s.Qi * np.sin(s.alpha_i), rtol=1e-9)
    # ball mass 2.043 g (physics.md); F_c ~ 23-26 N at 20,000 r/min
    assert s.centrifugal[0] == pytest.approx(2.043e-3 * s.r_b[0] * s.omega_m[0] ** 2, rel=2e-3)
    assert 20.0 < s.centrifugal[0] < 30.0
    assert np.all(s.Qo > s.Qi)


def test_contact_angles_with_speed():
    ao, ai, dq = [], [], []
    for n in (0.0, 10000.0, 20000.0, 30000.0):
        s = qs.solve(SPEC, OperatingPoint.from_rpm(n, 1000.0))
        ao.append(s.alpha_o[0])
        ai.append(s.alpha_i[0])
        dq.append(s.Qo[0] - s.Qi[0])
    assert np.all(np.diff(ao) < 0)  # outer contact angle falls with speed
    assert np.all(np.diff(ai) > 0)  # inner one rises
    assert np.all(np.diff(dq) > 0)
    assert dq[0] == pytest.approx(0.0, abs=1e-6)


def test_low_speed_limit_is_the_static_solution():
    op0 = OperatingPoint(0.0, 2000.0, 800.0)
    s0 = qs.solve(SPEC, op0)
    s1 = qs.solve(SPEC, OperatingPoint.from_rpm(1.0, 2000.0, 800.0))
    np.testing.assert_allclose(s1.Qi, s0.Qi, rtol=1e-6)
    np.testing.assert_allclose(s1.displacement, s0.displacement, rtol=1e-6, atol=1e-14)
    # switching both inertia effects off at speed is the static solution
    s2 = qs.solve(SPEC, OperatingPoint(), include_centrifugal=False, include_gyroscopic=False)
    np.testing.assert_allclose(s2.Qi, s0.Qi, rtol=1e-9)


def test_defaults_converge(default_solution):
    s = default_solution
    assert s.residual_norm < 1e-9
    assert s.spec.environment.thermal_contraction is False  # contracted spec is reported
    assert s.n_balls == 10
    assert np.all(s.Qi > 0) and np.all(s.Qo > s.Qi)
    assert np.all(s.alpha_o < s.alpha_i)
    ratio = s.cage_speed / OperatingPoint().shaft_speed
    assert 0.38 < ratio < 0.41
    K = qs.stiffness(SPEC, OperatingPoint(), solution=s)
    assert K.shape == (5, 5) and np.all(np.diag(K) > 0)


def test_inner_race_control_beta():
    s = qs.solve(SPEC, OperatingPoint(), race_control="inner")
    gp = s.spec.geometry.ball_diameter / s.spec.geometry.pitch_diameter
    np.testing.assert_allclose(np.tan(s.beta), np.sin(s.alpha_i) / (np.cos(s.alpha_i) - gp), rtol=1e-12)
    F = s.force_on_ring.sum(axis=0)
    np.testing.assert_allclose(F, [-2000.0, -800.0, 0.0], atol=1e-8 * 2154)


def test_larger_ball_carries_more_load():
    dev = (2e-6,) + (0.0,) * 9
    spec = SPEC.replace(**{"geometry.ball_diameter_deviation": dev})
    s = qs.solve(spec, OperatingPoint(0.0, 1000.0, 0.0), tilt="fixed")
    assert s.Qi[0] > 1.2 * np.median(s.Qi[1:])
    np.testing.assert_allclose(s.force_on_ring.sum(axis=0)[0], -1000.0, rtol=1e-9)


# ---------------------------------------------------------------------------
# kinematics
# ---------------------------------------------------------------------------
def test_epicyclic_cage_speed():
    w = rpm_to_rad_s(20000.0)
    wc = qs.epicyclic_cage_speed(SPEC, w)
    assert wc / w == pytest.approx(0.3926, abs=1e-4)  # physics.md Sec. 4
    assert wc * 30 / math.pi == pytest.approx(7852.0, abs=1.0)
    g = SPEC.geometry
    assert wc == pytest.approx(0.5 * w * (1 - g.ball_diameter * math.cos(math.radians(25.0)) / g.pitch_diameter),
                               rel=1e-6)
    # at the loaded contact angle of a pure thrust case at low speed (ai = ao), the
    # quasi-static orbital speed is exactly the epicyclic one
    op = OperatingPoint.from_rpm(1000.0, 2000.0)
    s = qs.solve(SPEC, op)
    assert abs(s.alpha_i[0] - s.alpha_o[0]) < 2e-3
    wc_a = qs.epicyclic_cage_speed(SPEC, op.shaft_speed, float(np.mean(s.alpha_o)))
    gp = s.spec.geometry.ball_diameter / s.spec.geometry.pitch_diameter
    da = s.alpha_i[0] - s.alpha_o[0]
    assert s.cage_speed == pytest.approx(wc_a, rel=2 * gp * abs(da) + 1e-9)
    assert qs.epicyclic_cage_speed(SPEC, w, math.radians(28.0)) > wc


def test_pure_rolling_ball_spin_physics_md():
    # physics.md: ball spin ~ 40,256 r/min at 20,000 r/min for beta = alpha = 25 deg.
    # |w_R| cos(alpha - beta) = w_i (1 - gamma^2) / (2 gamma') is that pure-rolling value.
    op = OperatingPoint.from_rpm(200.0, 1.0)
    s = qs.solve(SPEC, op)
    gp = s.spec.geometry.ball_diameter / s.spec.geometry.pitch_diameter
    v = abs(s.omega_R[0]) * math.cos(s.alpha_o[0] - s.beta[0]) * 20000.0 / 200.0
    gam = gp * math.cos(s.alpha_o[0])
    assert v == pytest.approx(rpm_to_rad_s(20000.0) * (1 - gam ** 2) / (2 * gp), rel=1e-3)
    assert v * 30 / math.pi == pytest.approx(40256.0, rel=1e-3)


# ---------------------------------------------------------------------------
# input checks
# ---------------------------------------------------------------------------
def test_invalid_inputs_rejected():
    op = OperatingPoint()
    with pytest.raises(ValueError, match="race_control"):
        qs.solve(SPEC, op, race_control="cage")
    with pytest.raises(ValueError, match="tilt"):
        qs.solve(SPEC, op, tilt="loose")
    with pytest.raises(ValueError, match="spec"):
        qs.solve(None, op)
    with pytest.raises(ValueError, match="op"):
        qs.solve(SPEC, {"shaft_speed": 1.0})
    with pytest.raises(ValueError, match="tol"):
        qs.solve(SPEC, op, tol=0.0)
    with pytest.raises(ValueError, match="step"):
        qs.stiffness(SPEC, op, step=-1e-9)
    with pytest.raises(ValueError, match="tilt_step"):
        qs.stiffness(SPEC, op, tilt_step=1.0)
    with pytest.raises(ValueError, match="displacement"):
        qs.ring_response(SPEC, op, [0.0, 1e-6])
    with pytest.raises(ValueError, match="displacement.dy"):
        qs.ring_response(SPEC, op, [0.0, 2e-3, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="alpha"):
        qs.epicyclic_cage_speed(SPEC, 100.0, alpha=2.0)
    with pytest.raises(ValueError, match="omega_i"):
        qs.epicyclic_cage_speed(SPEC, float("nan"))
