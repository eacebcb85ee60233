"""A minimal FMI host for exit-code and valgrind runs: ``python -m test_harness.compliance.host X.fmu``.

Loads the FMU with fmpy, runs two instances for a few communication steps of the FMU's
DefaultExperiment, terminates and frees them, and exits normally: whatever happens after
the last line (interpreter and library teardown) decides the exit code. That is the part
that the pythonfmu 0.6.4-0.7.0 exit crash breaks. ``--steps 0`` only instantiates and
frees: the same teardown without the model's heavy initialization (used under valgrind,
where numba's JIT would take many minutes).

``--with-numba`` JIT-compiles a kernel in the host first (the bearing engine uses numba;
the crash shows most with it). ``--driver simulate`` uses ``fmpy.simulate_fmu`` instead of ``FMU2Slave``.
"""
from __future__ import annotations

import argparse
import sys


def run_fmu2slave(path: str, steps: int) -> None:
    """Two instances, ``steps`` communication steps each (0: instantiate and free only)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(path)
    h = float(md.defaultExperiment.stepSize) if md.defaultExperiment and md.defaultExperiment.stepSize else 1e-3
    unzip = extract(path)
    slaves = []
    for name in ("first", "second"):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate()
        if steps > 0:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
        slaves.append(s)
    t = 0.0
    for _ in range(steps):
        for s in slaves:
            s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    for s in slaves:
        if steps > 0:
            s.getReal(outs[:4])
            s.terminate()
        s.freeInstance()


def run_simulate(path: str, steps: int) -> None:
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(path)
    h = float(md.defaultExperiment.stepSize) if md.defaultExperiment and md.defaultExperiment.stepSize else 1e-3
    simulate_fmu(path, stop_time=steps * h, output_interval=h)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("fmu")
    ap.add_argument("--driver", choices=("fmu2slave", "simulate"), default="fmu2slave")
    ap.add_argument("--steps", type=int, default=5,
                    help="communication steps per instance; 0 = instantiate and free only (no initialization)")
    ap.add_argument("--with-numba", action="store_true",
                    help="JIT-compile a numba kernel in the host first (as the bearing engine does)")
    a = ap.parse_args(argv)
    if a.with_numba:
        import numba
        import numpy as np

        numba.njit(lambda x: (x * x).sum())(np.ones(8))
    (run_fmu2slave if a.driver == "fmu2slave" else run_simulate)(a.fmu, a.steps)
    print("host: done", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
