"""The coupled rotor-bearing case in libcosim (Open Simulation Platform, via libcosimpy).

Three FMUs: two Bearing7204AC instances (coupling.mode 0) and the RigidRotorPair FMU,
connected reaction -> rotor input and rotor output -> inner-ring input; libcosim's fixed-step
algorithm steps them with step sizes in nanoseconds. Nobody here wrote the engine: this is
the check that the bearing FMU works in a third-party master.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from test_harness.rotor import Rotor

__all__ = ["LibcosimResult", "run_libcosim"]


@dataclass
class LibcosimResult:
    t: np.ndarray  # [s]
    q: np.ndarray  # rotor centre (n, 3) [m]
    cage_a: dict
    ok: bool


def run_libcosim(bearing_fmu: str, rotor_fmu: str, rotor: Rotor = Rotor(), step: float = 1e-5,
                 duration: float = 2e-3) -> LibcosimResult:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ns = int(round(step * 1e9))
    ex = CosimExecution.from_step_size(ns)
    idx = {name: ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name=name))
           for name, path in (("A", bearing_fmu), ("B", bearing_fmu), ("rotor", rotor_fmu))}

    def refs(i):
        return {(v.name.decode() if isinstance(v.name, bytes) else v.name): v.reference for v in ex.slave_variables(i)}

    vr = {name: refs(i) for name, i in idx.items()}
    loads = rotor.bearing_static_loads()
    for b in ("A", "B"):
        ex.integer_initial_value(idx[b], vr[b]["coupling.mode"], 0)
        for n in ("load.axial", "load.radial"):
            ex.real_initial_value(idx[b], vr[b][n], loads[n])
        ex.real_initial_value(idx[b], vr[b]["inner_ring.speed"], rotor.speed)
    r = idx["rotor"]
    for n, x in (("rotor.mass", rotor.mass), ("rotor.unbalance", rotor.unbalance), ("rotor.gravity", rotor.gravity),
                 ("rotor.damping", rotor.damping), ("rotor.speed", rotor.speed), ("rotor.side_load", rotor.side_load)):
        ex.real_initial_value(r, vr["rotor"][n], x)
    for b, lb in (("A", "a"), ("B", "b")):
        for c in ("Fx", "Fy", "Fz"):
            ex.connect_real_variables(idx[b], vr[b][f"reaction.{c}"], r, vr["rotor"][f"bearing_{lb}.{c}"])
        for c in ("x", "y", "z", "vx", "vy", "vz"):
            ex.connect_real_variables(r, vr["rotor"][f"bearing_{lb}.{c}"], idx[b], vr[b][f"inner_ring.{c}"])

    last = CosimObserver.create_last_value()
    series = CosimObserver.create_time_series()
    ex.add_observer(last)
    ex.add_observer(series)
    qrefs = [vr["rotor"][f"rotor.{c}"] for c in "xyz"]
    for ref in qrefs:
        series.start_time_series(r, ref, CosimVariableType.REAL)
    n = int(round(duration / step))
    ok = bool(ex.simulate_until(n * ns))
    cols, times = [], None
    for ref in qrefs:
        t_ns, _steps, vals = series.time_series_real_samples(r, ref, 0, n + 1)  # (times, steps, values)
        cols.append(np.asarray(vals, dtype=float))
        times = np.asarray(t_ns, dtype=float) * 1e-9
    names = ["cage.speed", "cage.slip", "stability.sigma_v", "stability.max_pocket_force", "stability.max_land_force"]
    cage = dict(zip(names, last.last_real_values(idx["A"], [vr["A"][x] for x in names])))
    return LibcosimResult(times, np.column_stack(cols), cage, ok)
