"""Dynamics engine against independent physics.

Each check compares the dynamic model (static start, compiled Dormand-Prince integrator,
numba right-hand side) with something it does not share code with: the closed-form pure
thrust solution of Harris & Kotzalas, the Jones-Harris quasi-static solver
(:mod:`bearing_model.quasistatic`, a separate implementation of the same contact law), the
epicyclic cage speed, symmetry, the energy balance, and scipy's DOP853 on the same RHS.

Run time: about a minute on two cores once numba has compiled (cached).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from bearing_model import BearingSpec, OperatingPoint
from bearing_model import state as S
from bearing_model.hertz import ball_race_constants, effective_modulus
from bearing_model.integrate import diagnostics, dopri_run, scipy_run
try:
    from bearing_model.integrate import verlet_run
except ImportError:  # pragma: no cover - older engine
    verlet_run = None
from bearing_model.model import assemble
from bearing_model.simulate import SimulationSettings, Simulator, simulate, static_start

try:
    from bearing_model import quasistatic as qs
except ImportError:  # pragma: no cover - written by another engineer
    qs = None

needs_qs = pytest.mark.skipif(qs is None, reason="bearing_model.quasistatic (Jones-Harris) not available")

# Diagnosed defects of static_start (reported to the lead); the xfail markers are strict so
# that a fix shows up as XPASS and the marker must be removed.


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------
def _diag(model, y, t=0.0):
    z = model.n_balls
    return diagnostics(t, y, model.P, model.BP, model.GN, model.GW, model.TL, S.n_diag(z))


def _per_ball(d, name, z):
    return np.asarray(d[S.diag_slice(name, z)])


def _static_P(model):
    """Kernel parameters with the forces static_start switches off (traction, gas, rolling
    resistance, gravity, race-contact damping; pocket and land contacts, as the cage is placed
    after the solve): the equilibrium the start claims to satisfy."""
    P0 = model.P.copy()
    for name in ("mu_scale", "rho_gas", "rr_alpha", "g", "zeta_race", "K_p", "k_land"):
        P0[S.P[name]] = 0.0
    return P0


def _ball_forces(model, y, P=None):
    """Net force on every ball minus the centripetal force of its orbit, (Z, 3) [N]."""
    z = model.n_balls
    P = model.P if P is None else P
    _, dy = diagnostics(0.0, y, P, model.BP, model.GN, model.GW, model.TL, S.n_diag(z))
    f = np.empty((z, 3))
    for j in range(z):
        b = S.NB * j
        m = model.BP[j, S.BP_M]
        by, bz = y[b + 1], y[b + 2]
        rho2 = by * by + bz * bz
        wm = (by * y[b + S.BVZ] - bz * y[b + S.BVY]) / rho2
        # centripetal acceleration of the circular orbit: -wm^2 (0, by, bz)
        a = dy[b + S.BVX:b + S.BVZ + 1] + wm * wm * np.array([0.0, by, bz])
        f[j] = m * a
    return f


def _orbital_speed(y, z):
    by = y[1:S.NB * z:S.NB]
    bz = y[2:S.NB * z:S.NB]
    return (by * y[S.BVZ:S.NB * z:S.NB] - bz * y[S.BVY:S.NB * z:S.NB]) / (by * by + bz * bz)


def _ring(y, z):
    r0 = S.ring0(z)
    return y[r0:r0 + 5].copy()


def _rotate_displacement(d, phi):
    """Ring displacement (dx, dy, dz, ty, tz) expressed in axes turned by phi about x."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([d[0], d[1] * c + d[2] * s, -d[1] * s + d[2] * c, d[3] * c + d[4] * s,
                     -d[3] * s + d[4] * c])


def _pure_thrust(spec, Fa):
    """Classic pure-thrust solution (Harris & Kotzalas): contact angle, ball load and axial
    ring displacement, with the Hertz constants computed here from hertz."""
    from bearing_model.thermal import at_operating_temperature

    hot = at_operating_temperature(spec)
    g, mt = hot.geometry, hot.materials
    dw = g.ball_diameter
    A = (g.f_inner + g.f_outer - 1.0) * dw
    a0 = math.acos(1.0 - g.radial_clearance / (2.0 * A))
    gamma = dw * math.cos(a0) / g.pitch_diameter
    e = effective_modulus(mt.rings.elastic_modulus, mt.rings.poisson_ratio,
                          mt.balls.elastic_modulus, mt.balls.poisson_ratio)
    mo = hot.model
    Ki = ball_race_constants(dw, g.f_inner, gamma, "inner", e, mo.hertz_method).K * mo.inner_stiffness_scale
    Ko = ball_race_constants(dw, g.f_outer, gamma, "outer", e, mo.hertz_method).K * mo.outer_stiffness_scale
    Kn = (Ki ** (-2.0 / 3.0) + Ko ** (-2.0 / 3.0)) ** -1.5
    Z = g.n_balls
    rhs = Fa / (Z * Kn * A ** 1.5)
    alpha = brentq(lambda a: math.sin(a) * (math.cos(a0) / math.cos(a) - 1.0) ** 1.5 - rhs,
                   a0 + 1e-12, math.radians(85.0), xtol=1e-15)
    Q = Fa / (Z * math.sin(alpha))
    dx = A * math.cos(a0) * (math.tan(alpha) - math.tan(a0))  # inner groove centre moves axially
    return {"alpha": alpha, "Q": Q, "dx": dx, "alpha0": a0, "Ki": Ki, "Ko": Ko}


WIDE_POCKETS = {"cage.pocket_clearance": 0.6e-3}  # pockets out of reach of the static start


# ------------------------------------------------------------------------------------------
# 1. static start vs the closed-form pure-thrust solution
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("changes,Fa", [
    pytest.param(WIDE_POCKETS, 2000.0, id="wide-pockets-2000N"),
    pytest.param(WIDE_POCKETS, 500.0, id="wide-pockets-500N"),
    pytest.param({}, 2000.0, id="default-2000N"),
    # the other contact law (Hamrock-Brewe constants) in the dynamics and its start alike
    pytest.param({**WIDE_POCKETS, "model.hertz_method": "hamrock_brewe"}, 2000.0, id="hamrock-brewe-2000N"),
    # contact stiffness factors, one per race (the diagnosis's contact-law tolerance)
    pytest.param({**WIDE_POCKETS, "model.inner_stiffness_scale": 1.3, "model.outer_stiffness_scale": 0.8},
                 2000.0, id="stiffness-scales-2000N"),
])
def test_static_start_pure_thrust_closed_form(changes, Fa):
    spec = BearingSpec().replace(**changes) if changes else BearingSpec()
    op = OperatingPoint(0.0, Fa, 0.0)
    model = assemble(spec, op)
    ref = _pure_thrust(spec, Fa)
    plain = _pure_thrust(BearingSpec().replace(**WIDE_POCKETS), Fa)
    if spec.model.hertz_method != "exact":  # the option changes the constants (K +1.1 % inner)
        assert abs(ref["Ki"] / plain["Ki"] - 1.0) > 5e-3
    if spec.model.inner_stiffness_scale != 1.0:  # the load sharing is the scaled one
        assert ref["Ki"] / plain["Ki"] == pytest.approx(1.3, rel=1e-12)
        assert ref["Ko"] / plain["Ko"] == pytest.approx(0.8, rel=1e-12)
        assert abs(ref["dx"] / plain["dx"] - 1.0) > 1e-3  # 270 x the tolerance on dx below
    # the Hertz constants in the kernel arrays are the ones computed independently here
    assert model.P[S.P["K_i"]] == pytest.approx(ref["Ki"], rel=1e-12)
    assert model.P[S.P["K_o"]] == pytest.approx(ref["Ko"], rel=1e-12)
    y, info = static_start(model)
    assert info["success"], info
    z = model.n_balls
    d, _ = _diag(model, y)
    Qi, Qo = _per_ball(d, "Qi", z), _per_ball(d, "Qo", z)
    ai, ao = _per_ball(d, "alpha_i", z), _per_ball(d, "alpha_o", z)
    # the start must be an equilibrium of the forces it keeps (residual << 1e-6 Q)
    f = _ball_forces(model, y, _static_P(model))
    assert np.abs(f).max() < 1e-6 * ref["Q"], f
    # all balls carry Q = Fa / (Z sin alpha) at alpha from the pure-thrust equation
    np.testing.assert_allclose(Qi, ref["Q"], rtol=1e-6)
    np.testing.assert_allclose(Qo, ref["Q"], rtol=1e-6)
    np.testing.assert_allclose(ai, ref["alpha"], atol=1e-7)
    np.testing.assert_allclose(ao, ref["alpha"], atol=1e-7)
    assert np.sum(Qi * np.sin(ai)) == pytest.approx(Fa, rel=1e-6)
    ring = _ring(y, z)
    assert ring[0] == pytest.approx(ref["dx"], rel=1e-5)
    assert np.abs(ring[1:3]).max() < 1e-12 and np.abs(ring[3:5]).max() < 1e-9


# ------------------------------------------------------------------------------------------
# 2. static start vs Jones-Harris at the reference case
# ------------------------------------------------------------------------------------------
@needs_qs
@pytest.mark.parametrize("changes", [
    pytest.param({**WIDE_POCKETS, "model.free_tilt": False}, id="fixed-tilt-wide-pockets"),
    pytest.param({**WIDE_POCKETS, "model.free_tilt": True}, id="free-tilt-wide-pockets"),
    pytest.param({}, id="default"),
])
def test_static_start_vs_jones_harris(changes):
    """Reference case 20,000 r/min, Fa 2000 N, Fr 800 N.

    The start has centrifugal loads but no gyroscopic moment (traction off), so it is compared
    with Jones-Harris without the gyroscopic moment (outer-race control for the orbital speed
    in both). The only force the start keeps that Jones-Harris lacks is the contact damping of
    a ball moving through the load zone, left out of the compared loads (the start is solved
    without it). The tolerance on loads is 0.2 % of the largest load (1.4 N), on angles 0.02 deg, on the
    ring displacement 0.2 %, on the orbital speeds (pure rolling in both) 0.1 %.
    For scale: the gyroscopic moment changes the Jones-Harris loads by 5.6 N (0.8 %) and the
    angles by 0.5 deg, well above these tolerances.
    """
    spec = BearingSpec().replace(**changes) if changes else BearingSpec()
    op = OperatingPoint()
    model = assemble(spec, op)
    y, info = static_start(model)
    assert info["success"], info
    z = model.n_balls
    sol = qs.solve(spec, op, include_gyroscopic=False)
    # loads of the forces the start keeps (no contact damping: with a tilted ring the
    # balls' orbit about the bearing axis has a normal velocity against the race)
    d, _ = diagnostics(0.0, y, _static_P(model), model.BP, model.GN, model.GW, model.TL, S.n_diag(z))
    qmax = float(np.max(sol.Qi))
    np.testing.assert_allclose(_per_ball(d, "Qi", z), sol.Qi, atol=2e-3 * qmax)
    np.testing.assert_allclose(_per_ball(d, "Qo", z), sol.Qo, atol=2e-3 * qmax)
    np.testing.assert_allclose(_per_ball(d, "alpha_i", z), sol.alpha_i, atol=math.radians(0.02))
    np.testing.assert_allclose(_per_ball(d, "alpha_o", z), sol.alpha_o, atol=math.radians(0.02))
    np.testing.assert_allclose(_orbital_speed(y, z), sol.omega_m, rtol=1e-3)
    ring = _ring(y, z)
    k = [0, 1] + ([4] if spec.model.free_tilt else [])
    np.testing.assert_allclose(ring[k], sol.displacement[k], rtol=2e-3)
    # in-plane equilibrium of every ball with the forces the start keeps
    f = _ball_forces(model, y, _static_P(model))
    e_r = np.stack([np.zeros(z), np.cos(2 * np.pi * np.arange(z) / z), np.sin(2 * np.pi * np.arange(z) / z)], 1)
    assert np.abs(f[:, 0]).max() < 1e-3 and np.abs(np.sum(f * e_r, axis=1)).max() < 1e-3


# ------------------------------------------------------------------------------------------
# 3. dynamic settling to the quasi-static solution at low speed
# ------------------------------------------------------------------------------------------
LOW = {"rpm": 1000.0, "Fa": 2000.0, "Fr": 800.0, "settle": 0.02, "end": 0.03}


@pytest.fixture(scope="module")
def low_speed_run():
    spec = BearingSpec()
    op = OperatingPoint.from_rpm(LOW["rpm"], LOW["Fa"], LOW["Fr"])
    sim = Simulator(spec, op)
    sim.initialize()
    st = sim.advance(LOW["settle"])
    assert st.ok, st.message
    snaps = []
    for k in range(5):
        st = sim.advance(LOW["settle"] + (k + 1) * (LOW["end"] - LOW["settle"]) / 5)
        assert st.ok, st.message
        snaps.append((sim.t, sim.y.copy()))
    return spec, op, sim, sim.result(), snaps


@needs_qs
def test_low_speed_ring_reactions_balance_applied_loads(low_speed_run):
    """Time-averaged reaction of the balls on the load-driven ring = -applied load.

    Newton for the ring: mean(F_reaction + F_applied) = m_r (v(T1) - v(T0)) / (T1 - T0), with
    m_r = 0.028 kg and |v| < 1e-4 m/s over 10 ms: < 3e-4 N; tolerance 1e-3 of Fa + Fr (2.8 N)
    leaves room only for the sampling of the average at 20 us.
    """
    spec, op, sim, res, _ = low_speed_run
    w = res.t >= LOW["settle"] - 1e-12
    F0 = op.axial_load + op.radial_load
    print("mean reactions", [float(np.mean(res[k][w])) for k in ("ring_Fx", "ring_Fy", "ring_Fz", "ring_My", "ring_Mz")])
    assert np.mean(res["ring_Fx"][w]) == pytest.approx(-op.axial_load, abs=1e-3 * F0)
    assert np.mean(res["ring_Fy"][w]) == pytest.approx(-op.radial_load, abs=1e-3 * F0)
    assert abs(np.mean(res["ring_Fz"][w])) < 1e-3 * F0
    m0 = 1e-3 * F0 * 0.5 * spec.geometry.pitch_diameter
    assert abs(np.mean(res["ring_My"][w])) < m0
    if spec.model.free_tilt:
        assert abs(np.mean(res["ring_Mz"][w]) + op.moment_load) < m0
    elif qs is not None:
        # tilt held by the shaft: the bearing's moment on the ring is the Jones-Harris one
        sol = qs.solve(spec, op)
        assert np.mean(res["ring_Mz"][w]) == pytest.approx(sol.reaction_moment[2], abs=m0)


@needs_qs
def test_low_speed_ring_position_matches_jones_harris(low_speed_run):
    """Mean ring displacement = Jones-Harris displacement. At 1000 r/min the gyroscopic and
    centrifugal terms are ~1e-3 of the loads; the dynamic model adds traction, rolling
    resistance and drag, whose effect on the ring position is a few 1e-4. Tolerance: 0.5 %
    on the axial and radial displacement and the tilt (the 0.5 % start error decays)."""
    spec, op, sim, res, _ = low_speed_run
    sol = qs.solve(spec, op)
    w = res.t >= LOW["settle"] - 1e-12
    dyn = np.array([np.mean(res[k][w]) for k in ("ring_x", "ring_y", "ring_z", "ring_ty", "ring_tz")])
    print("ring dyn", dyn, "JH", sol.displacement)
    assert dyn[0] == pytest.approx(sol.displacement[0], rel=5e-3)
    assert dyn[1] == pytest.approx(sol.displacement[1], rel=5e-3)
    # out-of-plane components: zero in Jones-Harris by symmetry; small compared with the
    # in-plane ones in the dynamics (traction breaks the mirror symmetry)
    assert abs(dyn[2]) < 1e-2 * abs(dyn[1])
    if spec.model.free_tilt:
        assert dyn[4] == pytest.approx(sol.displacement[4], rel=5e-3)
        assert abs(dyn[3]) < 2e-2 * abs(dyn[4])
    else:
        assert dyn[3] == 0.0 and dyn[4] == 0.0  # held by the shaft


@needs_qs
def test_low_speed_ball_loads_match_jones_harris(low_speed_run):
    """Instantaneous ball loads and angles = Jones-Harris balls at the same ring position and
    the same azimuths (the balls orbit through the load zone, so each ball is compared with
    the quasi-static ball at its own azimuth: the ring displacement is turned into that
    ball's frame). Tolerance 1 % of the largest load: traction and rolling resistance move
    the contact forces by mu * Q ~ 1e-2 Q tangentially and change the normal loads by much
    less; angles 0.1 deg."""
    spec, op, sim, res, snaps = low_speed_run
    z = sim.z
    m = sim.model
    worst_q, worst_a = 0.0, 0.0
    for t, y in snaps:
        d, _ = _diag(m, y, t)
        Qi, Qo = _per_ball(d, "Qi", z), _per_ball(d, "Qo", z)
        ai, ao = _per_ball(d, "alpha_i", z), _per_ball(d, "alpha_o", z)
        psi = np.arctan2(y[2:S.NB * z:S.NB], y[1:S.NB * z:S.NB])
        ring = _ring(y, z)
        for j in range(z):
            off = psi[j] - 2.0 * math.pi * j / z
            br = qs.ring_response(spec, op, _rotate_displacement(ring, off))
            qmax = max(float(np.max(br.Qi)), 1.0)
            worst_q = max(worst_q, abs(Qi[j] - br.Qi[j]) / qmax, abs(Qo[j] - br.Qo[j]) / qmax)
            worst_a = max(worst_a, abs(ai[j] - br.alpha_i[j]), abs(ao[j] - br.alpha_o[j]))
    print(f"worst load diff {worst_q:.3%} of Qmax, worst angle diff {math.degrees(worst_a):.4f} deg")
    assert worst_q < 1e-2, f"worst load difference {worst_q:.3%} of the largest load"
    assert math.degrees(worst_a) < 0.1, f"worst angle difference {math.degrees(worst_a):.3f} deg"


# ------------------------------------------------------------------------------------------
# 4. cage speed vs the epicyclic speed under heavy thrust
# ------------------------------------------------------------------------------------------
@needs_qs
def test_cage_speed_epicyclic_heavy_thrust():
    """Fa 4000 N, Fr 0, 10,000 r/min: little slip. The cage is started 5 % slow, so its final
    speed is set by the dynamics (pocket contacts), not by the start. Mean cage speed and
    mean ball orbital speed over the last 10 ms equal (w_i/2)(1 - gamma), gamma at the mean
    contact angle (of inner and outer), within 2 %; and equal the Harris pure-rolling speed
    (outer-race control, Jones-Harris) within 2 %."""
    spec = BearingSpec()
    op = OperatingPoint.from_rpm(10000.0, 4000.0, 0.0)
    sim = Simulator(spec, op)
    sim.initialize()
    c0 = S.cage0(sim.z)
    w_start = sim.y[c0 + S.CWX]
    sim.y[c0 + S.CWX] = 0.95 * w_start
    st = sim.advance(0.02)
    assert st.ok, st.message
    res = sim.result()
    w = res.t >= 0.01
    alpha = 0.5 * (np.mean(res["alpha_i"][w]) + np.mean(res["alpha_o"][w]))
    epi = qs.epicyclic_cage_speed(spec, op.shaft_speed, alpha)
    wc = float(np.mean(res["cage_speed"][w]))
    wb = float(np.mean(res["ball_orbital_speed"][w]))
    sol_cage = qs.solve(spec, op).cage_speed
    print(f"cage {wc:.3f} balls {wb:.3f} epicyclic {epi:.3f} (alpha {math.degrees(alpha):.3f} deg) JH {sol_cage:.3f} "
          f"start {w_start:.3f} -> {0.95 * w_start:.3f} rad/s")
    assert wc == pytest.approx(epi, rel=2e-2)
    assert wb == pytest.approx(epi, rel=2e-2)
    sol = qs.solve(spec, op)
    assert wc == pytest.approx(sol.cage_speed, rel=2e-2)
    # the cage really was pulled back from its slow start
    assert abs(wc - epi) < 0.5 * abs(0.95 * w_start - epi)


# ------------------------------------------------------------------------------------------
# 5. symmetry under pure thrust
# ------------------------------------------------------------------------------------------
VERLET_EDGE = (
    "default integrator 'verlet' at the default rtol 1e-6 runs at ~5 us steps, h|lambda| ~ 1.7 of "
    "its stability bound 2 on the 3.3e5 1/s contact modes at 20,000 r/min: round-off differences "
    "between the balls are amplified, Qi spread 9e-5 after 1 ms, 3.5e-4 after 5 ms (ring 1e-10 m, "
    "cage 7e-10 m off axis); the same RHS and start keep 5e-12 with dopri or with verlet at rtol 1e-7")


@pytest.mark.parametrize("rpm,settings", [
    pytest.param(10000.0, None, id="10000rpm-default"),
    pytest.param(20000.0, None, id="20000rpm-default",
                 marks=pytest.mark.xfail(strict=True, reason=VERLET_EDGE)),
    pytest.param(20000.0, {"integrator": "dopri"}, id="20000rpm-dopri"),
    pytest.param(20000.0, {"rtol": 1e-7, "atol_position": 1e-9, "atol_velocity": 1e-5, "atol_rate": 1e-2},
                 id="20000rpm-verlet-rtol1e-7"),
])
def test_pure_thrust_symmetry(rpm, settings):
    """Fr 0, gravity off (default): the bearing is Z-fold symmetric, so every ball must carry
    the same load. Round-off alone gives ~1e-12; the tolerance is 1e-9 at the start (solver)
    and 1e-6 after 5 ms (0.4 mN of 420 N: any amplification of round-off shows). Cage centre
    within 1e-6 of the radial guide clearance of the axis; ring radial displacement below
    1e-6 of the radial clearance; ring tilts below 1e-9 rad."""
    spec = BearingSpec()
    assert spec.environment.gravity == 0.0
    op = OperatingPoint.from_rpm(rpm, 2000.0, 0.0)
    st = SimulationSettings(**settings) if settings else None
    res = simulate(spec, op, duration=0.005, settings=st)
    assert res.status == "ok"
    Qi = res["Qi"]
    spread = np.ptp(Qi, axis=1) / np.mean(Qi, axis=1)
    print(f"Qi spread start {spread[0]:.2e}, max over 5 ms {spread.max():.2e}")
    assert spread[0] < 1e-9
    assert spread.max() < 1e-6, f"largest Qi spread {spread.max():.3g}"
    gc = res.meta["guide_clearance"]
    assert np.hypot(res["cage_y"], res["cage_z"]).max() < 1e-6 * 0.5 * gc
    pd = res.meta["radial_clearance"]
    assert np.hypot(res["ring_y"], res["ring_z"]).max() < 1e-6 * pd
    assert np.abs(res["ring_ty"]).max() < 1e-9 and np.abs(res["ring_tz"]).max() < 1e-9


# ------------------------------------------------------------------------------------------
# 6. power balance
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reference_run():
    return simulate(BearingSpec(), OperatingPoint(), duration=0.008)


def test_power_balance_reference_case(reference_run):
    """W_in - W_diss = Delta(KE + PE) at every output, reference case, 8 ms.

    The accounts are integrals of the RHS's drive/load power and dissipation, carried by the
    same Runge-Kutta steps but outside the error control, and every force acts at one
    material point on both bodies, so the balance holds up to the integration error of the
    energies: with rtol 1e-6 the relative truncation error is ~1e-4. Tolerance: 1e-3 of the
    work dissipated over the run (0.43 J)."""
    res = reference_run
    assert res.status == "ok"
    e = res["kinetic_energy"] + res["potential_energy"]
    bal = (res["work_in"] - res["work_dissipated"]) - (e - e[0])
    w_diss = res["work_dissipated"][-1]
    assert w_diss > 0.1  # 0.43 J with the tilt held (1.3 J free): a real amount of work is exchanged
    print(f"imbalance {np.abs(bal).max():.3g} J of {w_diss:.3g} J dissipated")
    assert np.abs(bal).max() < 1e-3 * w_diss, f"imbalance {np.abs(bal).max():.3g} J of {w_diss:.3g} J"




def _power_residual(model, y, t):
    """d(KE + PE)/dt along dy/dt (central difference) minus (P_in - P_diss) [W], and P_in."""
    z = model.n_balls
    nd = S.n_diag(z)
    d, dy = diagnostics(t, y, model.P, model.BP, model.GN, model.GW, model.TL, nd)

    def energy(yy):
        dd, _ = diagnostics(t, yy, model.P, model.BP, model.GN, model.GW, model.TL, nd)
        return dd[S.D["kinetic_energy"]] + dd[S.D["potential_energy"]]

    eps = 1e-9
    de = (energy(y + eps * dy) - energy(y - eps * dy)) / (2 * eps)
    return de - (d[S.D["power_in"]] - d[S.D["power_dissipated"]]), d[S.D["power_in"]], d[S.D["power_dissipated"]]


@pytest.fixture(scope="module")
def tilted_state():
    sim = Simulator(BearingSpec().replace(**{"model.free_tilt": True}), OperatingPoint())
    sim.initialize()
    assert sim.advance(3e-4).ok
    return sim.model, sim.y.copy(), sim.t


@pytest.mark.parametrize("tilt", [
    pytest.param("zeroed", id="tilt-zeroed"),
    pytest.param("as-run", id="tilt-as-run"),
])
def test_instantaneous_power_balance(tilted_state, tilt):
    """dW_in/dt - dW_diss/dt = d(KE + PE)/dt at one state, all forces on (traction, damping,
    drag, rolling resistance, pockets). The central difference along dy/dt with eps 1e-9 s
    is exact to ~2e-5 W; tolerance 1 mW (50x that, 1e-5 of the 92 W that flow in and out
    at the as-run state)."""
    model, y, t = tilted_state
    y = y.copy()
    if tilt == "zeroed":
        r0 = S.ring0(model.n_balls)
        y[r0 + S.RTY] = y[r0 + S.RTZ] = 0.0
    res, p_in, p_diss = _power_residual(model, y, t)
    print(f"power residual {res:.3g} W of P_in {p_in:.3g} W, P_diss {p_diss:.3g} W")
    assert abs(res) < 1e-3


def test_power_balance_converges_with_tolerance():
    """With the ring tilt held (model.free_tilt False) the imbalance is integration error
    only: tightening the tolerances 1000x shrinks it by more than 100x (2 ms window)."""
    spec = BearingSpec().replace(**{"model.free_tilt": False})
    out = {}
    for name, st in (("default", SimulationSettings()),
                     ("tight", SimulationSettings(rtol=1e-9, atol_position=1e-11, atol_velocity=1e-7,
                                                  atol_rate=1e-4))):
        res = simulate(spec, OperatingPoint(), duration=0.002, settings=st)
        e = res["kinetic_energy"] + res["potential_energy"]
        bal = (res["work_in"] - res["work_dissipated"]) - (e - e[0])
        out[name] = (float(np.abs(bal).max()), float(res["work_dissipated"][-1]))
    print(out)
    assert out["default"][0] < 1e-3 * out["default"][1], out
    assert out["tight"][0] < 1e-2 * out["default"][0], out


# ------------------------------------------------------------------------------------------
# 7. compiled integrators vs scipy's DOP853 on the same RHS
# ------------------------------------------------------------------------------------------
def _compiled(kind, model, y0, T, dt, rtol, atol, h_max=2e-5):
    n = y0.size
    z = model.n_balls
    nd = S.n_diag(z)
    m = int(round(T / dt)) + 2
    Y, Dd, To = np.empty((m, n)), np.empty((m, nd)), np.empty(m)
    args = (0.0, y0.copy(), T, 1e-7, h_max, 1e-14, rtol, atol, model.P, model.BP, model.GN,
            model.GW, model.TL, 0.0, dt, Y, Dd, To, 10_000_000)
    if kind == "dopri":
        out = dopri_run(*args)
    else:
        out = verlet_run(*args, S.position_partners(z))
    k = out[3]
    assert out[4] == 0
    return To[:k], Y[:k], Dd[:k]


@pytest.fixture(scope="module")
def scipy_reference():
    # free ring tilt: the cage is pushed into motion within the 1 ms window
    spec, op = BearingSpec().replace(**{"model.free_tilt": True}), OperatingPoint()
    model = assemble(spec, op)
    y0, _ = static_start(model)
    z = model.n_balls
    T, dt = 1e-3, 2.5e-5
    t_eval = np.arange(0.0, T + 1e-12, dt)
    # DOP853 tries a few steps too long for the ~50 kHz contact modes (5 of 12,461
    # evaluations, from 0.46 ms on): their stages overflow (|y| up to 1e259), the error
    # estimate is NaN and the controller rejects the step. Those rejected trials are what numpy would
    # warn of inside scipy ("invalid value encountered in dot"); the accepted solution is finite.
    with np.errstate(invalid="ignore", over="ignore"):
        ref = scipy_run(model, y0, 0.0, T, t_eval, method="DOP853", rtol=1e-12, atol=S.default_atol(z) * 1e-5)
    assert ref.success and np.all(np.isfinite(ref.y))
    Yr = ref.y.T
    Qr = np.array([_per_ball(_diag(model, Yr[k], ref.t[k])[0], "Qi", z) for k in range(ref.t.size)])
    return model, y0, T, dt, ref.t, Yr, Qr


DOPRI_DEFAULT_TOL = (
    "dopri at the shared default tolerances (set for the verlet fast path, whose steps are "
    "bounded by stability, not by them) misses the accuracy target in this 1 ms window with a "
    "pocket impact: cage position 155 nm against 128 nm (1e-3 of the radial pocket gap), ring "
    "15.04 nm against 15 nm; at rtol 1e-10 it is 2.3 nm and 0.12 nm. The velocity tolerance "
    "binds its step, not the position one. Not a model defect; the verlet default passes.")


@pytest.mark.parametrize("kind", [
    pytest.param("dopri", marks=pytest.mark.xfail(strict=True, reason=DOPRI_DEFAULT_TOL)),
    pytest.param("verlet", marks=pytest.mark.skipif(verlet_run is None, reason="no verlet_run")),
])
def test_compiled_integrator_matches_scipy_reference(scipy_reference, kind):
    """Reference case, 1 ms from the static start, outputs every 25 us, against DOP853 at
    rtol 1e-12 (atol 1e-5 of the defaults). Default tolerances: ball axial and radial
    positions (the contact directions) and ring position to < 1e-3 of the contact deflection
    (15 um -> 15 nm); ball position along the orbit and cage position to < 1e-3 of the radial
    pocket gap (0.128 mm -> 128 nm: what the pocket contacts and the cage orbit are measured
    against); contact loads to < 0.5 % of the largest load; cage speed to < 1e-4 relative.
    Tight tolerances (rtol 1e-10, atol 1e-4 x default) must be at least 5x better (dopri's
    outputs come from a cubic Hermite interpolant, 4th order, which limits its output error
    at tight tolerance to ~1e-9 m along the orbit)."""
    model, y0, T, dt, tr, Yr, Qr = scipy_reference
    z = model.n_balls
    s = SimulationSettings()
    c0, r0 = S.cage0(z), S.ring0(z)
    bx = np.arange(z) * S.NB
    rho = np.hypot(Yr[:, bx + 1], Yr[:, bx + 2])
    ca, sa = Yr[:, bx + 1] / rho, Yr[:, bx + 2] / rho
    errs = {}
    for name, rtol, atol in (("default", s.rtol, s.atol(z)), ("tight", 1e-10, s.atol(z) * 1e-4)):
        t, Y, Dd = _compiled(kind, model, y0, T, dt, rtol, atol)
        assert t.size == tr.size
        np.testing.assert_allclose(t, tr, atol=1e-15)
        Q = Dd[:, S.diag_slice("Qi", z)]
        ex, ey, ez = (Y[:, bx + k] - Yr[:, bx + k] for k in range(3))
        errs[name] = {
            "ball_axial": float(np.abs(ex).max()),
            "ball_radial": float(np.abs(ey * ca + ez * sa).max()),
            "ball_orbit": float(np.abs(-ey * sa + ez * ca).max()),
            "cage_pos": float(np.abs(Y[:, c0:c0 + 3] - Yr[:, c0:c0 + 3]).max()),
            "ring_pos": float(np.abs(Y[:, r0:r0 + 3] - Yr[:, r0:r0 + 3]).max()),
            "Qi": float(np.abs(Q - Qr).max() / Qr.max()),
            "cage_speed": float(np.abs(Y[:, c0 + S.CWX] - Yr[:, c0 + S.CWX]).max() / abs(Yr[-1, c0 + S.CWX])),
        }
    print(kind, errs)
    delta = 15e-6
    gap = 0.5 * model.spec.cage.pocket_clearance
    e = errs["default"]
    assert e["ball_axial"] < 1e-3 * delta, errs
    assert e["ball_radial"] < 1e-3 * delta, errs
    assert e["ring_pos"] < 1e-3 * delta, errs
    assert e["ball_orbit"] < 1e-3 * gap, errs
    assert e["cage_pos"] < 1e-3 * gap, errs
    assert e["Qi"] < 5e-3, errs
    assert e["cage_speed"] < 1e-4, errs
    for key in ("ball_axial", "ball_radial", "ball_orbit", "cage_pos", "ring_pos", "Qi"):
        assert errs["tight"][key] < 0.2 * e[key], (key, errs)
    # the cage really moves in the window (the comparison is not of a resting body)
    assert max(np.ptp(Yr[:, c0 + 1]), np.ptp(Yr[:, c0 + 2])) > 1e-6


# ------------------------------------------------------------------------------------------
# 8. determinism
# ------------------------------------------------------------------------------------------
def test_reruns_are_bit_identical():
    spec, op = BearingSpec(), OperatingPoint()
    a = simulate(spec, op, duration=0.002)
    b = simulate(spec, op, duration=0.002)
    assert a.status == b.status == "ok"
    assert np.array_equal(a.t, b.t)
    assert sorted(a.names) == sorted(b.names)
    for name in a.names:
        assert np.array_equal(a[name], b[name], equal_nan=True), name


@pytest.mark.parametrize("integrator", ["verlet", "dopri"])
def test_a_clipped_last_step_does_not_stop_the_next_call(integrator):
    """An integrator run whose last step is clipped to land on t_end (here 5 ps past the
    current time, half of min_step) returns the controller's proposal as the step to start
    from, not the 5 ps step; before, the next call stopped at once with "step size fell below
    h_min" (an FMU's doStep failed so). Simulator.advance also floors a stored step that is
    below min_step."""
    from bearing_model.integrate import verlet_run

    settings = SimulationSettings(integrator=integrator)
    sim = Simulator(BearingSpec(), OperatingPoint(), settings=settings)
    sim.initialize()
    assert sim.advance(2e-4).ok
    h_before = sim.h
    assert h_before > settings.min_step
    run_fn = verlet_run if integrator == "verlet" else dopri_run
    m, nd = sim.model, S.n_diag(sim.z)
    Yo, Do, To = np.empty((2, sim.y.size)), np.empty((2, nd)), np.empty(2)
    dt = 0.5 * settings.min_step
    args = (sim.t, sim.y.copy(), sim.t + dt, sim.h, settings.max_step, settings.min_step, settings.rtol,
            sim._atol, m.P, m.BP, m.GN, m.GW, m.TL, sim.t + 1.0, settings.output_interval, Yo, Do, To, 1000)
    out = run_fn(*args, sim._partner) if integrator == "verlet" else run_fn(*args)
    t, h, status, steps = out[0], out[2], out[4], out[5]
    assert status == 0 and steps == 1 and t == pytest.approx(sim.t + dt, abs=1e-18)
    # the proposal it started with (not the 5 ps step it took)
    assert h == h_before
    # the Simulator from a stored step below min_step (a state set from outside)
    sim.h = dt
    st = sim.advance(sim.t + 1e-4)
    assert st.ok, st.message
    assert sim.h >= settings.min_step


# ------------------------------------------------------------------------------------------
# 9. divergence detection
# ------------------------------------------------------------------------------------------
def test_divergence_penetration_keeps_history():
    sim = Simulator(BearingSpec(), OperatingPoint())
    sim.initialize()
    assert sim.advance(1e-3).ok
    n_good = sim.result().t.size
    # push ball 1 200 um radially into the outer race: absurd penetration (bound 50 um)
    sim.y[1] *= 1.0 + 200e-6 / abs(sim.y[1])
    st = sim.advance(2e-3)
    assert not st.ok
    assert "penetration" in st.message or "step size" in st.message, st.message
    res = sim.result(st.message)
    assert res.status != "ok" and not res.ok
    assert res.t.size >= n_good and res.t[n_good - 1] == pytest.approx(1e-3)
    assert np.all(np.isfinite(res["Qi"][:n_good]))
    assert sim.t == pytest.approx(1e-3)  # stays at the last good point
    assert np.all(np.isfinite(sim.y))


def test_divergence_non_finite_state():
    sim = Simulator(BearingSpec(), OperatingPoint())
    sim.initialize()
    assert sim.advance(5e-4).ok
    n_good = sim.result().t.size
    sim.y[S.cage0(sim.z) + S.CVY] = np.nan
    st = sim.advance(1e-3)
    assert not st.ok and "non-finite" in st.message, st.message
    res = sim.result(st.message)
    assert res.status != "ok"
    assert res.t.size == n_good and np.all(np.isfinite(res["cage_y"]))


def test_simulate_reports_divergence_with_outputs():
    """simulate() with a penetration bound below the static contact deflection (~15 um) stops
    at once with the cause in Result.status and keeps the outputs recorded so far."""
    spec = BearingSpec().replace(**{"model.max_penetration": 5e-6})
    res = simulate(spec, OperatingPoint(), duration=0.002)
    assert res.status != "ok" and "penetration" in res.status, res.status
    assert res.t.size >= 1 and res.t[0] == 0.0
    assert np.all(np.isfinite(res["Qi"]))


@needs_qs
def test_simulator_stiffness_matches_jones_harris():
    """Simulator.stiffness (finite differences of the static start, balls re-equilibrated)
    against the independent Jones-Harris stiffness without the gyroscopic moment (the start
    has none), tilt held: the diagonal within 1 % (both solve the same contact laws; the
    difference is the finite-difference step and the kinematics of the centrifugal load), and
    the axial-radial coupling term K[0, 1] within 5 % of it."""
    spec, op = BearingSpec(), OperatingPoint()
    sim = Simulator(spec, op, mode="displacement")
    sim.initialize()
    K = sim.stiffness()
    Kq = qs.stiffness(spec, op, include_gyroscopic=False, tilt="fixed")
    print("diag", np.diag(K), np.diag(Kq))
    np.testing.assert_allclose(np.diag(K), np.diag(Kq), rtol=1e-2)
    assert K[0, 1] == pytest.approx(Kq[0, 1], rel=5e-2)
    assert np.all(np.diag(K) > 0)


def test_contact_stiffness_matches_hertz_closed_form_and_a_time_step_probe():
    """Simulator.contact_stiffness (balls held) under pure thrust at 1000 r/min against the
    closed form of rigid balls on Hertz springs: per inner contact the normal stiffness
    dQ/d(delta) = 1.5 Q / delta along the contact normal n plus the geometric stiffness
    Q / L t t^T of the normal turning about the groove's curvature centre in the ball's
    radial plane (t the in-plane unit vector normal to n, L = (f_i - 1/2) D_w + delta, ball
    centre to curvature centre; circumferentially the groove is a torus and the normal turns
    about the ring axis, Q / (d_m / 2) ~ 1e-4 of the total, neglected), summed over the
    balls; and against a
    second method: central differences of the reaction after 10 ns of integration from
    displaced imposed positions (get/set_state)."""
    from bearing_model.thermal import at_operating_temperature

    spec = BearingSpec()
    sim = Simulator(spec, OperatingPoint(2 * math.pi * 1000 / 60, 2000.0, 0.0), "displacement", keep_history=False)
    sim.initialize()
    K = sim.contact_stiffness()
    d, _ = diagnostics(sim.t, sim.y, sim.model.P, sim.model.BP, sim.model.GN, sim.model.GW, sim.model.TL,
                       S.n_diag(spec.geometry.n_balls))
    z = spec.geometry.n_balls
    Qi, ai = d[S.diag_slice("Qi", z)], d[S.diag_slice("alpha_i", z)]
    hot = at_operating_temperature(spec)
    g, m = hot.geometry, hot.materials
    ci = ball_race_constants(g.ball_diameter, g.f_inner, g.gamma, "inner",
                             effective_modulus(m.rings.elastic_modulus, m.rings.poisson_ratio,
                                               m.balls.elastic_modulus, m.balls.poisson_ratio))
    delta = np.array([ci.deflection(q) for q in Qi])
    L = (g.f_inner - 0.5) * g.ball_diameter + delta
    psi = 2 * np.pi * np.arange(z) / z
    Kh = np.zeros((3, 3))
    for j in range(z):
        n = np.array([math.sin(ai[j]), math.cos(ai[j]) * math.cos(psi[j]), math.cos(ai[j]) * math.sin(psi[j])])
        t = np.array([math.cos(ai[j]), -math.sin(ai[j]) * math.cos(psi[j]), -math.sin(ai[j]) * math.sin(psi[j])])
        Kh += 1.5 * Qi[j] / delta[j] * np.outer(n, n) + Qi[j] / L[j] * np.outer(t, t)
    np.testing.assert_allclose(np.diag(K)[:3], np.diag(Kh), rtol=3e-3)
    assert abs(K[1, 2]) < 1e-2 * K[1, 1] and abs(K[0, 1]) < 1e-6 * K[0, 0]
    # roughly twice the quasi-static stiffness (outer contacts in series there)
    Kq = sim.stiffness()
    assert 1.7 < K[0, 0] / Kq[0, 0] < 2.5 and 1.7 < K[1, 1] / Kq[1, 1] < 2.5
    st = sim.get_state()
    base = np.array([sim.model.P[S.P[n]] for n in ("imp_x", "imp_y", "imp_z", "imp_ty", "imp_tz")])
    for j in range(3):
        f = []
        for sgn in (1.0, -1.0):
            sim.set_state(st)
            pos = base.copy()
            pos[j] += sgn * 1e-8
            sim.set_ring_motion(pos, np.zeros(5))
            assert sim.advance(sim.t + 1e-8).ok
            f.append(sim.reactions()[j])
        assert -(f[0] - f[1]) / 2e-8 == pytest.approx(K[j, j], rel=1e-3)
