"""Stability measures against synthetic orbits with analytically known answers."""
import json
import math

import numpy as np
import pytest

from bearing_model import stability as st
from bearing_model.results import Result

R = 1.0e-4            # orbit radius [m]
GUIDE = 4.0e-4        # diametral guide clearance [m] -> free play 0.2 mm
W = 2 * np.pi * 160   # whirl rate [rad/s]
N = 20000
T = 0.05              # 8 revolutions at W
t_uniform = np.linspace(0.0, T, N)


def circle(t, r=R, w=W, centre=(0.0, 0.0)):
    return centre[0] + r * np.cos(w * t), centre[1] + r * np.sin(w * t)


def polygon(n_sides, revs=8, n=N, r=R):
    """Regular polygon traced at constant speed along its edges."""
    u = np.linspace(0.0, revs, n) * n_sides
    e, v = np.floor(u), u % 1.0
    p = r * ((1 - v) * np.exp(2j * np.pi * e / n_sides) + v * np.exp(2j * np.pi * (e + 1) / n_sides))
    return p.real, p.imag


def logistic(n, x0=0.3, mu=3.9):
    x = np.empty(n)
    x[0] = x0
    for i in range(n - 1):
        x[i + 1] = mu * x[i] * (1 - x[i])
    return x


# --------------------------------------------------------------------------- sigma_v, Eq. (6)
def test_sigma_v_constant_speed_circle_is_zero():
    y, z = circle(t_uniform)
    v = st.whirl_speed(t_uniform, y, z)
    assert np.allclose(v, R * W, rtol=1e-3)  # second-order differences: error ~ (W dt)^2 / 6
    assert st.whirl_speed_deviation(v) < 1e-6


@pytest.mark.parametrize("a", [0.05, 0.3])
def test_sigma_v_modulated_speed_exact(a):
    # v = v0 (1 + a sin(Omega t)) over 5 whole periods, uniform samples without the end point:
    # mean = v0, sum (v - v0)^2 = v0^2 a^2 n / 2 exactly -> sigma_v = a sqrt(n / (2 (n - 1))).
    n, v0, om = 1000, 3.7, 2 * np.pi * 50
    t = np.arange(n) * (5 / 50) / n
    v = v0 * (1 + a * np.sin(om * t))
    phase = 0.4 + 30 * t  # velocity direction is irrelevant for the magnitude
    s = st.whirl_speed_deviation(st.whirl_speed(t, vy=v * np.cos(phase), vz=v * np.sin(phase)))
    assert s == pytest.approx(a * math.sqrt(n / (2 * (n - 1))), rel=1e-9)


def test_sigma_v_from_positions_of_speed_modulated_circle():
    # theta' = W (1 + a sin(Om t)) -> v = R W (1 + a sin(Om t)) -> sigma_v -> a / sqrt(2)
    a, om = 0.2, 2 * np.pi * 60  # 3 whole modulation periods in T
    t = np.linspace(0.0, T, N)
    th = W * t - (W * a / om) * np.cos(om * t)
    v = st.whirl_speed(t, R * np.cos(th), R * np.sin(th))
    assert st.whirl_speed_deviation(v) == pytest.approx(a / math.sqrt(2), rel=2e-3)


def test_sigma_v_noise_adds_in_quadrature():
    # isotropic velocity noise of std s per component adds (s/v0)^2 to sigma_v^2 (first order)
    rng = np.random.default_rng(4)
    n, v0, a, s = 200_000, 2.0, 0.1, 0.1
    t = np.arange(n) * 1e-5
    om = 2 * np.pi * 1000.0  # 20 whole periods
    v = v0 * (1 + a * np.sin(om * t))
    ph = 800.0 * t
    vy = v * np.cos(ph) + s * rng.standard_normal(n)
    vz = v * np.sin(ph) + s * rng.standard_normal(n)
    got = st.whirl_speed_deviation(st.whirl_speed(t, vy=vy, vz=vz))
    assert got == pytest.approx(math.sqrt(a**2 / 2 + (s / v0) ** 2), rel=0.01)


def test_whirl_speed_non_uniform_time():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, T, N))
    y, z = circle(t)
    v = st.whirl_speed(t, y, z)
    assert np.median(np.abs(v / (R * W) - 1)) < 1e-3


def test_sigma_v_errors():
    with pytest.raises(ValueError, match="n >= 3"):
        st.whirl_speed_deviation([1.0, 2.0])
    with pytest.raises(ValueError, match="v_m"):
        st.whirl_speed_deviation(np.zeros(10))
    with pytest.raises(ValueError, match="finite"):
        st.whirl_speed_deviation([1.0, np.nan, 2.0])
    with pytest.raises(ValueError, match="len\\(z\\)"):
        st.whirl_speed(t_uniform, np.zeros(N), np.zeros(N - 1))
    with pytest.raises(ValueError, match="both vy and vz"):
        st.whirl_speed(t_uniform, vy=np.zeros(N))
    with pytest.raises(ValueError, match="strictly increasing"):
        st.whirl_speed(t_uniform[::-1], np.zeros(N), np.zeros(N))


# --------------------------------------------------------------------------- whirl rate
def test_whirl_angular_speed_and_ratio():
    y, z = circle(t_uniform, centre=(3e-5, -2e-5))
    w = st.whirl_angular_speed(t_uniform, y, z, cage_speed=0.5 * W)
    assert w.mean == pytest.approx(W, rel=1e-9)
    assert np.allclose(w.omega, W, rtol=1e-4)
    assert w.ratio == pytest.approx(2.0, rel=1e-9)
    # about the origin the offset circle still turns once per revolution on average
    wo = st.whirl_angular_speed(t_uniform, y, z, center="origin")
    assert wo.mean == pytest.approx(W, rel=1e-3) and wo.ratio is None
    back = st.whirl_angular_speed(t_uniform, y, -z)
    assert back.mean == pytest.approx(-W, rel=1e-9)
    with pytest.raises(ValueError, match="center"):
        st.whirl_angular_speed(t_uniform, y, z, center="axis")


# --------------------------------------------------------------------------- orbit classes
def label(y, z, t=t_uniform, clearance=GUIDE):
    return st.classify_orbit(t, y, z, clearance, cage_speed=W).label


def test_circle():
    oc = st.classify_orbit(t_uniform, *circle(t_uniform), GUIDE, cage_speed=W)
    assert oc.label == st.CIRCLE and oc.stable
    f = oc.features
    assert f["size_ratio"] == pytest.approx(R / (GUIDE / 2), rel=1e-3)
    assert f["revolutions"] == pytest.approx(8, abs=0.1)
    assert f["whirl_ratio"] == pytest.approx(1.0, rel=1e-2)
    assert f["period"] == pytest.approx(2 * np.pi / W, rel=1e-3)
    json.dumps(f)


def test_circle_offset_and_modulated_speed_is_still_circle():
    a, om = 0.3, 2 * np.pi * 60
    th = W * t_uniform - (W * a / om) * np.cos(om * t_uniform)
    oc = st.classify_orbit(t_uniform, 5e-5 + R * np.cos(th), -3e-5 + R * np.sin(th), GUIDE)
    assert oc.label == st.CIRCLE
    assert oc.features["rate_cv"] == pytest.approx(a / math.sqrt(2), rel=0.02)


@pytest.mark.parametrize("noise", [0.01, 0.03])
def test_noisy_circle(noise):
    rng = np.random.default_rng(2)
    y, z = circle(t_uniform)
    assert label(y + noise * R * rng.standard_normal(N), z + noise * R * rng.standard_normal(N)) == st.CIRCLE


def test_circle_non_uniform_sampling():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, T, N))
    assert label(*circle(t), t=t) == st.CIRCLE


def test_point_with_noise():
    rng = np.random.default_rng(5)
    y = 1.5e-4 + 1e-7 * rng.standard_normal(N)
    z = -0.5e-4 + 1e-7 * rng.standard_normal(N)
    oc = st.classify_orbit(t_uniform, y, z, GUIDE)
    assert oc.label == st.POINT and oc.stable
    assert oc.features["centre_y"] == pytest.approx(1.5e-4, rel=1e-3)
    # the same jitter is no point if the clearance is tiny compared with it
    assert label(y, z, clearance=2e-6) != st.POINT
    assert label(np.full(N, 1e-5), np.zeros(N)) == st.POINT  # exactly still


@pytest.mark.parametrize("k, rho", [(4, 0.2), (3, 0.1), (5, 0.1)])
def test_epitrochoid_is_periodic(k, rho):
    # commensurate two-frequency orbit, no cusps (rho k < 1): exactly periodic, not a circle
    s = R * (np.exp(1j * W * t_uniform) + rho * np.exp(1j * k * W * t_uniform))
    oc = st.classify_orbit(t_uniform, s.real, s.imag, GUIDE)
    assert oc.label == st.PERIODIC and oc.stable
    assert oc.features["period"] == pytest.approx(2 * np.pi / W, rel=1e-3)


def test_noisy_epitrochoid_is_periodic():
    rng = np.random.default_rng(6)
    s = R * (np.exp(1j * W * t_uniform) + 0.2 * np.exp(4j * W * t_uniform))
    s += 0.01 * R * (rng.standard_normal(N) + 1j * rng.standard_normal(N))
    assert label(s.real, s.imag) == st.PERIODIC


@pytest.mark.parametrize("sides", [3, 4, 5, 6])
def test_polygon_is_unstable_even_if_periodic(sides):
    rng = np.random.default_rng(sides)
    y, z = polygon(sides)
    oc = st.classify_orbit(t_uniform, y + 0.01 * R * rng.standard_normal(N),
                           z + 0.01 * R * rng.standard_normal(N), GUIDE)
    assert oc.label == st.CHAOTIC and not oc.stable
    assert oc.features["recurrence_error"] < st.PERIODIC_RECURRENCE_ERROR  # it does repeat


def test_triangular_hypotrochoid_is_polygonal():
    s = R * (np.exp(1j * W * t_uniform) + 0.3 * np.exp(-2j * W * t_uniform))
    assert label(s.real, s.imag) == st.CHAOTIC


def test_random_walk_is_chaotic():
    rng = np.random.default_rng(7)
    steps = 0.01 * R * rng.standard_normal((2, N))
    y, z = np.cumsum(steps, axis=1)
    assert label(y, z) == st.CHAOTIC


def test_logistic_driven_orbit_is_chaotic():
    # radius and whirl-rate steps driven by the chaotic logistic map (mu = 3.9), held for
    # 1/20 revolution each: no repetition, no steady circle
    hold = N // 160
    x = np.repeat(logistic(N // hold + 1), hold)[:N]
    dth = W * (t_uniform[1] - t_uniform[0]) * (0.5 + x)
    s = R * (0.5 + 0.5 * x) * np.exp(1j * np.cumsum(dth))
    oc = st.classify_orbit(t_uniform, s.real, s.imag, GUIDE)
    assert oc.label == st.CHAOTIC
    assert oc.features["recurrence_error"] > st.PERIODIC_RECURRENCE_ERROR


def test_classify_errors():
    y, z = circle(t_uniform)
    for bad in (0.0, -1e-4, np.nan, "x"):
        with pytest.raises(ValueError, match="clearance"):
            st.classify_orbit(t_uniform, y, z, bad)
    with pytest.raises(ValueError, match="at least"):
        st.classify_orbit(t_uniform[:10], y[:10], z[:10], GUIDE)


# --------------------------------------------------------------------------- summarize
def make_result(a=0.2, n=30000, t_end=0.075, n_balls=10):
    """Transient (random) for 30 % of the run, then a speed-modulated circle of radius R."""
    rng = np.random.default_rng(8)
    t = np.linspace(0.0, t_end, n)
    om = 2 * np.pi * 400.0
    th = W * t - (W * a / om) * np.cos(om * t)
    y, z = R * np.cos(th), R * np.sin(th)
    thd = W * (1 + a * np.sin(om * t))
    vy, vz = -R * thd * np.sin(th), R * thd * np.cos(th)
    tr = t < 0.3 * t_end
    vy[tr] += rng.standard_normal(tr.sum())
    y[tr] += 1e-5 * rng.standard_normal(tr.sum())
    pocket = np.abs(np.sin(np.outer(t, np.arange(1, n_balls + 1)) * 100.0)) * 5.0
    pocket[tr] = 99.0  # start-up peaks must be excluded
    land = np.full(n, 2.0)
    land[n - 5] = 7.5
    series = dict(cage_y=y, cage_z=z, cage_vy=vy, cage_vz=vz,
                  cage_speed=np.full(n, W), pocket_force=pocket, land_force=land,
                  friction_torque=np.full(n, 0.012))
    meta = dict(guide_clearance=GUIDE, pocket_clearance=2.4e-4, epicyclic_cage_speed=1.25 * W, n_balls=n_balls)
    return Result(t=t, series=series, params={"load": {"Fa": 100.0}}, meta=meta)


def test_summarize_default_window_and_values():
    a = 0.2
    res = make_result(a)
    s = st.summarize(res)
    json.dumps(s)
    assert s["t_start"] == pytest.approx(0.3 * 0.075)
    assert s["sigma_v"] == pytest.approx(a / math.sqrt(2), rel=5e-3)
    assert s["orbit_class"] == st.CIRCLE and s["orbit_stable"] is True
    assert s["mean_orbit_radius"] == pytest.approx(R, rel=1e-9)
    assert s["max_orbit_radius_rel"] == pytest.approx(R / (GUIDE / 2), rel=1e-9)
    assert s["mean_cage_speed"] == pytest.approx(W)
    assert s["mean_cage_slip"] == pytest.approx(1 - 1 / 1.25)
    assert s["max_pocket_force"] <= 5.0 and s["max_pocket_force"] > 4.99
    assert s["max_land_force"] == pytest.approx(7.5)
    assert s["mean_friction_torque"] == pytest.approx(0.012)
    assert s["mean_drive_torque"] is None  # series not in the result
    assert s["whirl_ratio"] == pytest.approx(1.0, rel=1e-2)
    assert set(s) == set(st.SUMMARY_FIELDS)


def test_summarize_explicit_window_includes_transient():
    res = make_result()
    s = st.summarize(res, t_start=0.0)
    assert s["max_pocket_force"] == pytest.approx(99.0)
    assert s["sigma_v"] > 1.0  # the unit-variance velocity noise dominates


def test_summarize_errors():
    res = make_result()
    with pytest.raises(ValueError, match="window"):
        st.summarize(res, t_start=0.05, t_end=0.04)
    with pytest.raises(ValueError, match="window"):
        st.summarize(res, t_start=-1.0)
    res.meta.pop("guide_clearance")
    with pytest.raises(ValueError, match="guide_clearance"):
        st.summarize(res)
    with pytest.raises(ValueError, match="Result"):
        st.summarize({"t": [0, 1]})


# ---------------------------------------------------------------------------- settling
def test_settled_time_of_a_spiral_onto_a_circle():
    """An orbit spiralling out from the axis (r = R (1 - exp(-t/tau))) onto a whirl circle:
    settled once R exp(-t/tau) < 0.1 R, i.e. at t = tau ln 10 (independent closed form)."""
    from bearing_model.stability import settled_time

    R, tau, w = 0.2e-3, 0.3, 2 * np.pi * 130.0
    t = np.linspace(0.0, 3.0, 30001)
    r = R * (1.0 - np.exp(-t / tau))
    y, z = r * np.cos(w * t), r * np.sin(w * t)
    ts = settled_time(t, y, z, clearance=0.4e-3)
    assert ts == pytest.approx(tau * np.log(10.0), abs=2e-3)


def test_settled_time_none_when_still_growing():
    from bearing_model.stability import settled_time

    t = np.linspace(0.0, 1.0, 10001)
    r = 1e-6 * np.exp(5.0 * t)  # still growing at the end
    assert settled_time(t, r * np.cos(800 * t), r * np.sin(800 * t), clearance=0.4e-3) is None


def test_summarize_skips_the_spiral_growth():
    """sigma_v of the settled whirl is small; the fixed 30 % window would include the growth
    (tau = 0.8 s: settled at ~1.8 s of 3 s)."""
    R, tau, w = 0.2e-3, 0.8, 2 * np.pi * 130.0
    t = np.linspace(0.0, 3.0, 30001)
    r = R * (1.0 - np.exp(-t / tau))
    y, z = r * np.cos(w * t), r * np.sin(w * t)
    res = Result(t=t, series={"cage_y": y, "cage_z": z}, meta={"guide_clearance": 0.4e-3})
    s_auto = st.summarize(res)
    s_fixed = st.summarize(res, settle=False)
    assert s_auto["settled"] is True
    # settled when R - r(t) = R exp(-t/tau) falls to 0.1 r_f + (R - r_f), r_f the mean radius
    # of the last 20 % (the orbit centre there is ~0 by symmetry of the circle)
    r_f = float(np.mean(r[int(0.8 * t.size):]))
    expected = tau * np.log(R / (0.1 * r_f + R - r_f))
    assert s_auto["t_start"] == pytest.approx(expected, abs=1e-3)
    # the speed of the settled part varies by less than the 10 % band; the fixed window keeps
    # the growth and scores the same whirl several times less stable
    assert s_auto["sigma_v"] < 0.1
    assert s_auto["sigma_v"] < 0.5 * s_fixed["sigma_v"]
