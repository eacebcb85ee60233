"""The calibrated prediction of a point's cells (the diagnosis's innermost call: every chi^2
of every profile, fold, cut-off and null replicate goes through it).

Run: ``.venv/bin/python benchmarks/bench_predict.py [--repeats 2000] [--cells 188]``

A point of ``--cells`` cells over the standard channels (the diagnosis's own count at one
operating point) with a calibration of five gains and two probe offsets.
:func:`bearing_model.diagnosis.compare.predict` and ``scored_mask`` (channel masks built
once per point) against the reference below, the per-cell dictionary look-ups they replaced
(2026-12-25). Prints the best time per call of each over ``--repeats`` calls, measured in
this run, their ratio, and checks that the predictions are bit-identical.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from bearing_model.diagnosis import compare
from bearing_model.diagnosis.compare import MASKED_CELLS, Calibration, PointData, cell_values


def reference_predict(p: PointData, cal: Calibration) -> np.ndarray:
    """The per-cell implementation of ``predict`` before 2026-12-25."""
    c = compare.calibrated_cells(p, cal)
    g = np.array([cal.gains.get(cell[0], cal.gains.get("cage_y" if cell[0] == "cage_orbit" else "", 1.0))
                  for cell in p.cells])
    v = cell_values(c, p.is_order) * g
    off = np.array([cal.offsets.get(cell[0], 0.0) if cell[2] == "DC" else 0.0 for cell in p.cells])
    return v + off


def reference_scored(p: PointData) -> np.ndarray:
    return np.array([c not in MASKED_CELLS for c in p.cells])


def _point(n: int, rng) -> PointData:
    chans = ("cage_y", "cage_z", "cage_orbit", "cage_speed", "friction_torque", "outer_ring_accel_y",
             "outer_ring_accel_z")
    cells = []
    for k in range(n):
        ch = chans[k % len(chans)]
        j = k // len(chans)
        cells.append((ch, "stationary", "DC") if j == 0 else (ch, "cage" if j % 2 else "shaft", j))
    is_order = np.array([c[2] != "DC" for c in cells])
    z = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    return PointData(None, None, None, "p", 0.08, cells, is_order, z, np.ones(n), z * 0.9, 0.01 * z, np.ones(n))


def _best(f, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return min(ts)


class _Spec:  # calibrated_cells reads spec.traction.scale only
    class traction:
        scale = 1.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=2000)
    ap.add_argument("--cells", type=int, default=188)
    a = ap.parse_args()
    p = _point(a.cells, np.random.default_rng(0))
    p.spec = _Spec()
    cal = Calibration(gains={"cage_y": 1.01, "cage_z": 0.99, "friction_torque": 1.02, "outer_ring_accel_y": 0.97,
                             "outer_ring_accel_z": 1.03}, offsets={"cage_y": 2e-6, "cage_z": -3e-6})
    same = (np.array_equal(compare.predict(p, cal), reference_predict(p, cal))
            and np.array_equal(compare.scored_mask(p), reference_scored(p)))
    tf = _best(lambda: compare.predict(p, cal), a.repeats)
    tr = _best(lambda: reference_predict(p, cal), a.repeats)
    sf = _best(lambda: compare.scored_mask(p), a.repeats)
    sr = _best(lambda: reference_scored(p), a.repeats)
    print(f"cells: {a.cells}; predictions and masks bit-identical: {same}")
    print(f"predict      {1e6 * tf:8.1f} us   reference {1e6 * tr:8.1f} us   ratio {tr / tf:6.1f} x")
    print(f"scored_mask  {1e6 * sf:8.1f} us   reference {1e6 * sr:8.1f} us   ratio {sr / sf:6.1f} x")


if __name__ == "__main__":
    main()
