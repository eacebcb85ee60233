"""Rotor on two bearing FMU instances (test_harness.cosim): convergence, stability of the
stiffness coupling, force balance, and agreement with a standalone library run."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pythonfmu")
pytest.importorskip("fmpy")
pytest.importorskip("fmu_manipulation_toolbox")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from test_harness.built import built  # noqa: E402
from test_harness.cosim import run  # noqa: E402
from test_harness.fmi_host import Model  # noqa: E402
from test_harness.rotor import Rotor  # noqa: E402


@pytest.fixture(scope="module")
def bearing():
    m = Model.load(built("bearing"))
    yield m
    m.cleanup()


def _orbit_error(r, ref, grid):
    dy = np.interp(grid, r.t, r.q[:, 1]) - np.interp(grid, ref.t, ref.q[:, 1])
    dz = np.interp(grid, r.t, r.q[:, 2]) - np.interp(grid, ref.t, ref.q[:, 2])
    return float(np.max(np.hypot(dy, dz)))


def test_cosimulation_converges_as_the_step_shrinks(bearing):
    runs = {h: run(bearing, step=h, duration=2e-3, coupling="plain") for h in (4e-5, 2e-5, 1e-5, 5e-6)}
    assert all(r.ok for r in runs.values())
    ref, grid = runs[5e-6], np.arange(0.0, 2e-3 + 1e-12, 4e-5)
    errs = [_orbit_error(runs[h], ref, grid) for h in (4e-5, 2e-5, 1e-5)]
    amplitude = float(np.max(np.abs(ref.q[:, 1:])))
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[2] < 0.2 * amplitude


def test_stiffness_coupling_stable_where_plain_is_not(bearing):
    plain = run(bearing, step=2e-4, duration=5e-3, coupling="plain")
    coupled = run(bearing, step=2e-4, duration=5e-3, coupling="stiffness", use_exported_stiffness=False)
    fine = run(bearing, step=1e-5, duration=5e-3, coupling="plain")
    assert coupled.ok and fine.ok
    amp = float(np.max(np.abs(fine.q[:, 1:])))
    assert float(np.max(np.abs(coupled.q[:, 1:]))) < 2.0 * amp
    assert (not plain.ok) or float(np.max(np.abs(plain.q[:, 1:]))) > 10.0 * amp
    K = coupled.stiffness
    assert K[1, 1] > 1e8 and K[2, 2] > 1e8 and K[0, 0] > 1e8  # N/m, two 7204AC bearings


def test_shaft_and_bearing_forces_balance(bearing):
    rotor = Rotor(unbalance=0.0, damping=3000.0)
    r = run(bearing, rotor, step=1e-5, duration=5e-3, coupling="plain")
    assert r.ok, r.message
    late = r.t > 3e-3
    f = (r.f_a + r.f_b)[late].mean(axis=0)
    weight = rotor.mass * rotor.gravity
    assert abs(f[1] + weight) < 0.05 * weight, f  # the pair carries the weight
    np.testing.assert_allclose(r.f_a[:, 0], -r.f_b[:, 0], rtol=1e-9, atol=1e-9)  # preload cancels axially
    assert abs(r.f_a[-1, 0] + rotor.preload) < 0.05 * rotor.preload


def test_cage_outputs_agree_with_a_standalone_library_run(bearing):
    from bearing_model import BearingSpec, OperatingPoint
    from bearing_model.simulate import Simulator

    rotor = Rotor(unbalance=0.0, damping=3000.0)
    duration = 5e-3
    r = run(bearing, rotor, step=1e-5, duration=duration, coupling="plain")
    assert r.ok, r.message
    loads = rotor.bearing_static_loads()
    sim = Simulator(BearingSpec(), OperatingPoint(rotor.speed, loads["load.axial"], loads["load.radial"]), "load",
                    keep_history=False)
    sim.initialize()
    assert sim.advance(duration).ok
    out, wm = sim.outputs(), sim.window_metrics(None)
    assert r.cage_a["cage.speed"] == pytest.approx(out["cage_speed"], rel=2e-3)
    assert r.cage_a["cage.slip"] == pytest.approx(out["cage_slip"], abs=2e-3)
    for key, name in (("sigma_v", "stability.sigma_v"), ("max_pocket_force", "stability.max_pocket_force")):
        a, b = r.cage_a[name], wm[key]
        assert math.isnan(a) == math.isnan(b), (name, a, b)
        if not math.isnan(b):
            assert a == pytest.approx(b, rel=0.25, abs=1.0), (name, a, b)


def test_libcosim_runs_the_same_coupled_case(bearing):
    """libcosim (fixed-step, Jacobi) with the rotor as a second FMU = the fmpy master in Jacobi order."""
    pytest.importorskip("libcosimpy")
    from test_harness.libcosim_run import run_libcosim

    h, duration = 1e-5, 2e-3
    lc = run_libcosim(built("bearing"), built("rotor"), step=h, duration=duration)
    fm = run(bearing, step=h, duration=duration, coupling="plain", order="jacobi")
    assert lc.ok and fm.ok
    n = min(len(lc.t), len(fm.t))
    np.testing.assert_allclose(lc.t[:n], fm.t[:n], rtol=0, atol=1e-12)
    amp = float(np.max(np.abs(fm.q)))
    assert amp > 1e-8
    assert float(np.max(np.abs(lc.q[:n] - fm.q[:n]))) < 1e-3 * amp
    assert lc.cage_a["cage.speed"] == pytest.approx(fm.cage_a["cage.speed"], rel=1e-9)
    assert lc.cage_a["cage.slip"] == pytest.approx(fm.cage_a["cage.slip"], rel=1e-6, abs=1e-12)
