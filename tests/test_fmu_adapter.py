"""The FMU adapters through fmpy: plumbing semantics on the toy FMU, the bearing FMU against
the library it wraps (bit-exact: the adapter adds no physics)."""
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
from test_harness.fmi_host import DISCARD, FATAL, OK, Model, Slave  # noqa: E402


@pytest.fixture(scope="module")
def toy():
    m = Model.load(built("toy"))
    yield m
    m.cleanup()


@pytest.fixture(scope="module")
def bearing():
    m = Model.load(built("bearing"))
    yield m
    m.cleanup()


# -- plumbing on the toy ------------------------------------------------------------------
def test_toy_matches_the_analytic_oscillation(toy):
    s = Slave(toy)
    assert s.initialize(real={"damping": 0.0, "stiffness": 1.0e4, "mass": 1.0, "x0": 1e-3}) == OK
    h, t = 1e-3, 0.0
    for _ in range(100):
        assert s.do_step(t, h) == OK
        t += h
    x, v = s.get_real(["x", "v"])
    w = 100.0
    assert x == pytest.approx(1e-3 * math.cos(w * t), abs=1e-9)
    assert v == pytest.approx(-1e-3 * w * math.sin(w * t), abs=1e-7)
    s.free()


def test_communication_point_must_continue(toy):
    s = Slave(toy)
    s.initialize()
    assert s.do_step(0.0, 1e-3) == OK
    assert s.do_step(5e-3, 1e-3) == DISCARD
    assert any("does not continue" in m and "expected 0.001" in m for m in s.errors())
    s.free()
    s = Slave(toy)
    s.initialize()
    assert s.do_step(0.0, 0.0) == DISCARD and s.do_step(0.0, -1e-3) == DISCARD
    assert s.do_step(0.0, 1e-3) == OK  # a refused step leaves the instance usable
    s.free()


def test_out_of_range_parameter_refused_and_latched(toy):
    s = Slave(toy)
    s.call("setupExperiment", None, 0.0)
    s.call("enterInitializationMode")
    assert s.set_real({"mass": -1.0}) != FATAL
    assert s.get_real(["mass"]) == [1.0]
    assert any("mass = -1.0 kg is out of range [1e-06, 1e+06] kg" in m for m in s.errors())
    s.call("exitInitializationMode")
    assert s.do_step(0.0, 1e-3) == DISCARD
    assert "mass" in s.errors()[-1]
    # reset clears the refusal
    assert s.call("reset") == OK
    assert s.initialize() == OK and s.do_step(0.0, 1e-3) == OK
    s.free()


def test_garbage_state_refused_not_fatal(toy):
    s = Slave(toy)
    s.initialize()
    st = s.fmu.deSerializeFMUstate(b"\x00not a state")
    assert s.call("setFMUstate", st) != FATAL
    assert any("fmi2SetFMUstate refused" in m for m in s.errors())
    assert s.get_real(["x"])[0] == pytest.approx(1e-3)
    s.free()


def test_output_and_wrong_type_cannot_be_set(toy):
    s = Slave(toy)
    s.initialize()
    assert s.set_real({"x": 1.0}) != FATAL
    assert s.call("setInteger", [s.vr("force")], [3]) != FATAL
    errs = s.errors()
    assert any("x is an output" in m for m in errs) and any("force" in m and "not a Integer" in m for m in errs)
    s.free()


# -- the bearing FMU against the library -----------------------------------------------------
def _library(mode: str, steps, h):
    from bearing_model import BearingSpec, OperatingPoint
    from bearing_model.simulate import SimulationSettings, Simulator

    sim = Simulator(BearingSpec(), OperatingPoint(), mode, SimulationSettings(max_step=2e-5, metric_window=0.02),
                    keep_history=False)
    sim.initialize()
    out = []
    for k, loads in enumerate(steps):
        sim.set_shaft_speed(OperatingPoint().shaft_speed)
        sim.set_loads(*loads)
        assert sim.advance(k * h + h).ok  # the FMU ends a step at t + h
        out.append(np.concatenate([sim.reactions(), [sim.outputs()["cage_speed"], sim.outputs()["cage_slip"]]]))
    return np.array(out), sim.window_metrics(None)


def test_bearing_fmu_reproduces_the_library_bit_exactly(bearing):
    h = 1e-4
    loads = [(2000.0, 800.0, 0.0)] * 30 + [(2500.0, 600.0, 0.0)] * 30
    ref, wm = _library("load", loads, h)
    s = Slave(bearing)
    assert s.initialize() == OK, s.messages
    names = ["reaction.Fx", "reaction.Fy", "reaction.Fz", "reaction.My", "reaction.Mz", "cage.speed", "cage.slip"]
    got = []
    for k, (fa, fr, _) in enumerate(loads):
        assert s.set_real({"load.axial": fa, "load.radial": fr}) == OK
        assert s.do_step(k * h, h) == OK, s.errors()
        got.append(s.get_real(names))
    np.testing.assert_array_equal(np.array(got), ref)
    sv, mp, ml = s.get_real(["stability.sigma_v", "stability.max_pocket_force", "stability.max_land_force"])
    np.testing.assert_array_equal([sv, mp, ml], [wm["sigma_v"], wm["max_pocket_force"], wm["max_land_force"]])
    assert s.get_integer(["stability.orbit_class"]) == [wm["orbit_class_code"]]
    assert math.isnan(s.get_real(["static_stiffness.axial"])[0])  # opt-in
    K = s.get_real(["stiffness.axial", "stiffness.radial_y", "stiffness.tilt_z"])  # contact stiffness, always
    assert all(math.isfinite(k) and k > 0 for k in K), K
    s.free()


def test_bearing_refuses_inputs_of_the_other_mode_and_bad_specs(bearing):
    s = Slave(bearing)
    s.initialize()
    assert s.set_real({"inner_ring.y": 1e-5}) != FATAL
    assert any("inner_ring.y is an input of coupling.mode 0" in m for m in s.errors())
    assert s.do_step(0.0, 1e-4) == DISCARD
    s.free()
    s = Slave(bearing)
    # within the table's range, but the cage bore would leave the ball circle (bearing_model's check)
    assert s.initialize(real={"cage.guide_clearance": 2.9e-3}) != FATAL
    assert any("cage.guide_clearance" in m and "initialization refused" in m for m in s.errors())
    assert s.do_step(0.0, 1e-4) == DISCARD
    s.free()


def test_bearing_displacement_mode_carries_the_static_load_at_zero_input(bearing):
    s = Slave(bearing)
    assert s.initialize(integer={"coupling.mode": 0}) == OK, s.errors()
    fx, fy = s.get_real(["reaction.Fx", "reaction.Fy"])
    assert fx == pytest.approx(-2000.0, rel=0.02) and fy == pytest.approx(-800.0, rel=0.02)
    assert s.set_real({"load.axial": 2500.0}) != FATAL  # fixed after initialization in mode 0
    assert any("load.axial is an input of coupling.mode 1" in m for m in s.errors())
    s.free()
    s = Slave(bearing)
    s.initialize(integer={"coupling.mode": 0})
    assert s.set_real({"inner_ring.y": 2e-6}) == OK
    assert s.do_step(0.0, 1e-4) == OK, s.errors()
    fy2 = s.get_real(["reaction.Fy"])[0]
    assert fy2 < fy - 20.0  # pushing the ring along +y raises the bearing's restoring force
    s.free()


def test_two_project_fmus_in_one_process_after_the_first_is_deleted():
    """fmpy's simulate_fmu deletes its extraction after each run; the support package imported
    from the first FMU must still serve the second (all its submodules are imported at once)."""
    from fmpy import simulate_fmu

    r1 = simulate_fmu(built("toy"), stop_time=0.01)
    r2 = simulate_fmu(built("rotor"), stop_time=1e-4, output_interval=1e-5)
    assert len(r1) > 1 and len(r2) > 1
    assert np.all(np.isfinite(r2["rotor.y"]))
