"""FMI 2.0 co-simulation compliance suite: ``pytest test_harness [--fmu X.fmu]``.

Generic: any FMU path works; values to set are picked from its model description.
A refusal must never be fmi2Fatal. Because pythonfmu's export library returns fmi2OK from
every setter whose Python side does not raise, a refused set counts when the call returns
Warning/Error/Discard *or* it logs a message of status >= Warning naming the variable and
the next fmi2DoStep is not fmi2OK (the project's FMUs do the latter).
"""
from __future__ import annotations

import shutil
import struct

import pytest

from test_harness.compliance import checks
from test_harness.fmi_host import DISCARD, ERROR, FATAL, OK, WARNING, Slave

N_STEPS = 3
REL_STEP = 1e-3  # output agreement between communication grids (error-controlled engines)


def bits(values) -> list[bytes]:
    return [struct.pack("<d", float(v)) for v in values]


def started(model, name: str, real: dict | None = None) -> Slave:
    s = Slave(model, name)
    assert s.initialize(real=real) <= WARNING, s.messages
    return s


def step_n(s: Slave, n: int, h: float, t0: float = 0.0) -> float:
    t = t0
    for _ in range(n):
        st = s.do_step(t, h)
        assert st <= WARNING, (st, s.messages[-3:])
        t += h
    return t


def first(model, **attrs):
    for v in model.md.modelVariables:
        if all(getattr(v, k) == x for k, x in attrs.items()):
            return v
    return None


def refused(s: Slave, status: int, name: str, h: float, t: float) -> tuple[bool, str]:
    """Was the last set refused? Returns (refused, how)."""
    assert status != FATAL, f"set of {name} gave fmi2Fatal: {s.messages[-2:]}"
    if status in (WARNING, DISCARD, ERROR):
        return True, f"status {status}"
    named = [m for st, _, m in s.messages if st >= WARNING and name in m]
    if not named:
        return False, "fmi2OK and no message"
    nxt = s.do_step(t, h)
    assert nxt != FATAL
    return nxt != OK, f"fmi2OK + message {named[-1]!r}, next doStep status {nxt}"


# ------------------------------------------------------------------------------------------
def test_fmpy_validate_clean(fmu_path):
    assert checks.fmpy_problems(fmu_path) == []


def test_toolbox_checker_clean(fmu_path):
    assert checks.toolbox_problems(fmu_path) == []


def test_two_instances_step_independently(model):
    h, outs = model.step_size, checks.real_outputs(model)
    ref = started(model, "reference")
    step_n(ref, N_STEPS, h)
    expected = bits(ref.get_real(outs))
    ref.free()

    inp = first(model, causality="input", type="Real")
    a = started(model, "a")
    b = started(model, "b", real={inp.name: checks.perturbed_value(inp)} if inp else None)
    t = 0.0
    for _ in range(N_STEPS):  # interleaved
        assert a.do_step(t, h) <= WARNING and b.do_step(t, h) <= WARNING
        t += h
    got_a, got_b = bits(a.get_real(outs)), bits(b.get_real(outs))
    assert got_a == expected, "instance a was disturbed by instance b"
    if inp is not None:
        assert got_b != expected, f"changing input {inp.name} of b changed nothing (or b shares a's state)"
    a.free()
    b.free()


def test_reset_restarts(model):
    h, outs = model.step_size, checks.real_outputs(model)
    s = started(model, "reset")
    step_n(s, N_STEPS, h)
    before = bits(s.get_real(outs))
    assert s.call("reset") <= WARNING, s.messages[-2:]
    assert s.initialize() <= WARNING
    step_n(s, N_STEPS, h)
    assert bits(s.get_real(outs)) == before
    s.free()


def test_get_set_state_round_trip_bit_exact(model):
    if not model.md.coSimulation.canGetAndSetFMUstate:
        pytest.skip("canGetAndSetFMUstate is false")
    h, outs = model.step_size, checks.real_outputs(model)
    s = started(model, "state")
    t = step_n(s, N_STEPS, h)
    state = s.fmu.getFMUstate()
    step_n(s, N_STEPS, h, t)
    first_run = bits(s.get_real(outs))
    s.fmu.setFMUstate(state)
    step_n(s, N_STEPS, h, t)
    assert bits(s.get_real(outs)) == first_run
    s.fmu.freeFMUstate(state)
    s.free()


def test_serialize_into_another_instance(model):
    if not model.md.coSimulation.canSerializeFMUstate:
        pytest.skip("canSerializeFMUstate is false")
    h, outs = model.step_size, checks.real_outputs(model)
    a = started(model, "source")
    t = step_n(a, N_STEPS, h)
    st = a.fmu.getFMUstate()
    blob = a.fmu.serializeFMUstate(st)
    a.fmu.freeFMUstate(st)
    b = started(model, "target")
    st_b = b.fmu.deSerializeFMUstate(blob)
    b.fmu.setFMUstate(st_b)
    b.fmu.freeFMUstate(st_b)
    step_n(a, N_STEPS, h, t)
    step_n(b, N_STEPS, h, t)
    assert bits(b.get_real(outs)) == bits(a.get_real(outs))
    a.free()
    b.free()


def test_step_that_does_not_divide_the_interval(model):
    """Steps of 0.7 h to 2.5 h (the last one shorter) agree with steps of 0.5 h."""
    h, outs = model.step_size, checks.real_outputs(model)
    stop = 2.5 * h
    results = []
    for k in (0.7 * h, 0.5 * h):
        s = started(model, "uneven")
        t = 0.0
        while t < stop - 1e-15 * stop:
            dt = min(k, stop - t)
            st = s.do_step(t, dt)
            assert st <= WARNING, (t, dt, s.messages[-2:])
            t += dt
        assert s.fmu.getRealStatus(2) == pytest.approx(stop, rel=1e-12)  # fmi2LastSuccessfulTime
        results.append(s.get_real(outs))
        s.free()
    uneven, even = results
    # tolerance: REL_STEP of the largest output of the same unit (a near-zero force component
    # is compared on the scale of the bearing's forces, not on its own)
    unit = {v.name: v.unit or v.declaredType for v in model.md.modelVariables}
    scale: dict = {}
    for name, a in zip(outs, even):
        if a == a:
            scale[unit[name]] = max(scale.get(unit[name], 0.0), abs(a))
    for name, a, b in zip(outs, uneven, even):
        assert (a != a) == (b != b), f"{name}: {a} vs {b}"
        if a == a:
            assert abs(a - b) <= REL_STEP * scale[unit[name]] + 1e-12, f"{name}: {a} vs {b}"


def test_illegal_value_reference_refused(model):
    h = model.step_size
    bad = max(v.valueReference for v in model.md.modelVariables) + 1000
    s = started(model, "illegal")
    st = s.call("setReal", [bad], [1.0])
    ok, how = refused(s, st, str(bad), h, 0.0)
    assert ok, how
    st = s.call("getReal", [bad])
    assert st != FATAL
    outs = checks.real_outputs(model)
    assert len(s.get_real(outs[:1])) == 1  # instance still answers
    s.free()


def test_fixed_parameter_after_initialization_refused(model):
    p = first(model, causality="parameter", variability="fixed", type="Real")
    if p is None:
        pytest.skip("no fixed Real parameter")
    s = started(model, "fixed")
    old = s.get_real([p.name])[0]
    st = s.set_real({p.name: checks.perturbed_value(p)})
    ok, how = refused(s, st, p.name, model.step_size, 0.0)
    assert ok, how
    assert bits(s.get_real([p.name])) == bits([old]), "the fixed parameter changed after initialization"
    s.free()


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_input_gives_error_and_message(model, value):
    inp = first(model, causality="input", type="Real")
    if inp is None:
        pytest.skip("no Real input")
    s = started(model, "nonfinite")
    st = s.set_real({inp.name: value})
    ok, how = refused(s, st, inp.name, model.step_size, 0.0)
    assert ok, how
    assert any(inp.name in m for m in s.errors()), s.messages
    s.free()


def test_terminate_and_free_clean(model):
    s = started(model, "terminate")
    step_n(s, 1, model.step_size)
    assert s.call("terminate") <= WARNING
    s.free()
    assert s.freed


def test_host_process_exits_zero(fmu_path, fmu_runs):
    codes = checks.exit_codes(fmu_path, runs=fmu_runs)
    bad = [c for c in codes if c != 0]
    assert not bad, f"{len(bad)}/{len(codes)} host runs exited non-zero: {sorted(set(bad))}"


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
def test_valgrind_no_invalid_access_from_the_fmu(fmu_path, model):
    rc, hits, log = checks.valgrind_invalid_accesses(fmu_path, model.md.coSimulation.modelIdentifier)
    assert rc == 0, log[-2000:]
    assert not hits, "\n\n".join(hits[:3])
