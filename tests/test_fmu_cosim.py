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


def test_exported_stiffness_is_the_probed_one_and_stabilises_the_loop(bearing):
    """The FMU's stiffness.* (contact stiffness, balls held) against the master's own probe
    through get/set FMU state and a 0.1 us step (a second method), and the coupling with it
    stable at 200 us steps on a loaded rotor (Fr ~ 807 N per bearing) where plain diverges."""
    rotor = Rotor(side_load=1600.0)
    exported = run(bearing, rotor, step=2e-4, duration=5e-3, coupling="stiffness", use_exported_stiffness=True)
    probed = run(bearing, rotor, step=2e-4, duration=5e-3, coupling="stiffness", use_exported_stiffness=False)
    fine = run(bearing, rotor, step=1e-5, duration=5e-3, coupling="plain")
    plain = run(bearing, rotor, step=2e-4, duration=5e-3, coupling="plain")
    assert exported.ok and probed.ok and fine.ok, (exported.message, probed.message)
    for i, j in ((0, 0), (1, 1), (2, 2)):
        assert exported.stiffness[i, j] == pytest.approx(probed.stiffness[i, j], rel=2e-2)
    amp = float(np.max(np.abs(fine.q[:, 1:])))
    assert float(np.max(np.abs(exported.q[:, 1:]))) < 2.0 * amp
    assert (not plain.ok) or float(np.max(np.abs(plain.q[:, 1:]))) > 10.0 * amp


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
    """Rotor with a 1600 N side load (each bearing ~Fa 2000 N, Fr 807 N, the reference case:
    a whirling cage on a circle orbit), 0.6 s co-simulated with the stiffness coupling; the
    FMU's window outputs over the last 0.3 s against a standalone load-driven library run at
    the bearing loads the co-simulation measured. The whirl is chaotic, so the two runs are
    two realisations of the same motion: the tolerances come from the spread of the library
    run itself over six 50 ms blocks of the window (3 standard errors of a difference).
    Cage slip is referenced to each run's own start (its contact angle), so the absolute cage
    speed is compared."""
    from bearing_model import BearingSpec, OperatingPoint
    from bearing_model.simulate import SimulationSettings, Simulator
    from bearing_model.stability import whirl_speed_deviation

    duration, window = 0.6, 0.3
    rotor = Rotor(unbalance=0.0, damping=3000.0, side_load=1600.0)
    r = run(bearing, rotor, step=1e-4, duration=duration, coupling="stiffness", use_exported_stiffness=False,
            rotor_substep=1e-5, window=window, record_cage=True)
    assert r.ok, r.message
    late = r.t >= duration - window
    f = r.f_a[late].mean(axis=0)  # bearing A on the shaft = minus the FMU's reaction on its ring
    fa, fr = -f[0], float(np.hypot(f[1], f[2]))
    assert fa == pytest.approx(rotor.preload, rel=0.05) and fr == pytest.approx(0.5 * rotor.static_radial_load(),
                                                                                 rel=0.05)
    sim = Simulator(BearingSpec(), OperatingPoint(rotor.speed, fa, fr), "load", SimulationSettings(metric_window=window),
                    keep_history=True)
    sim.initialize()
    assert sim.advance(duration).ok
    wm, res = sim.window_metrics(None), sim.result()
    s, t = res.series, res.t
    blocks = [(t >= lo) & (t < lo + 0.05) for lo in np.arange(duration - window, duration - 1e-9, 0.05)]
    assert len(blocks) == 6

    def tol(per_block):  # 3 standard errors of the difference of two window means
        return 3.0 * math.sqrt(2.0) * float(np.std(per_block, ddof=1)) / math.sqrt(len(per_block))

    fmu = r.cage_a
    assert fmu["stability.orbit_class"] == wm["orbit_class_code"] == 1  # circle, both
    sv_blocks = [whirl_speed_deviation(np.hypot(s["cage_vy"][b], s["cage_vz"][b])) for b in blocks]
    assert abs(fmu["stability.sigma_v"] - wm["sigma_v"]) <= tol(sv_blocks), (fmu["stability.sigma_v"], wm["sigma_v"],
                                                                              sv_blocks)
    speed_fmu = float(r.cage_a_series[late[1:], 0].mean())
    speed_lib = float(s["cage_speed"][t >= duration - window].mean())
    speed_blocks = [float(s["cage_speed"][b].mean()) for b in blocks]
    assert abs(speed_fmu - speed_lib) <= tol(speed_blocks), (speed_fmu, speed_lib, speed_blocks)
    for name, series in (("stability.max_pocket_force", "pocket_force"), ("stability.max_land_force", "land_force")):
        block_max = [float(np.max(s[series][b])) for b in blocks]
        # an independent 0.3 s window: at least the smallest 50 ms block maximum of the library
        # run, at most 1.5 x its window maximum
        assert min(block_max) <= fmu[name] <= 1.5 * wm[name.replace("stability.", "")], (name, fmu[name], block_max)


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
