"""Cell extraction of an engine run with and without noise levels (the diagnosis's hot path
when the engine runs are cached: templates, chaos re-runs, the sensor cut-off profile).

Run: ``.venv/bin/python benchmarks/bench_features.py [--repeats 20]``

One record of the diagnosis's length (0.08 s at 50 kHz, every standard channel, random
signals) through :func:`bearing_model.diagnosis.features.extract_features` with
``noise=True`` (recordings: every order cell's incoherent level at four half-orders) and
``noise=False`` (engine runs, compared by value only). Prints the best time of each over
``--repeats`` calls, measured in this run, their ratio, and checks that the values agree.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from bearing_model.diagnosis.features import extract_features


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=20)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    n = 4000
    t = np.arange(n) / 50000.0
    sig = {c: rng.standard_normal(n) for c in ("cage_y", "cage_z", "cage_speed", "friction_torque",
                                               "outer_ring_accel_y", "outer_ring_accel_z")}
    wc, ws = np.full(n, 600.0), np.full(n, 1500.0)
    best = {}
    for noise in (True, False):
        ts = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            f = extract_features(t, sig, wc, ws, noise=noise)
            ts.append(time.perf_counter() - t0)
        best[noise] = (min(ts), f)
    same = all(best[True][1].value[c] == best[False][1].value[c] for c in best[True][1].value)
    print(f"cells: {len(best[True][1].value)}; values identical: {same}")
    print(f"with noise levels    {1e3 * best[True][0]:8.2f} ms")
    print(f"values only          {1e3 * best[False][0]:8.2f} ms")
    print(f"ratio                {best[True][0] / best[False][0]:8.2f} x")


if __name__ == "__main__":
    main()
