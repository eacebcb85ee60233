"""Cell extraction of an engine run with and without noise levels (the diagnosis's hot path
when the engine runs are cached: templates, chaos re-runs, the sensor cut-off profile).

Run: ``.venv/bin/python benchmarks/bench_features.py [--repeats 20]``

One record of the diagnosis's length (0.08 s at 50 kHz, every standard channel, random
signals) through :func:`bearing_model.diagnosis.features.extract_features` with
``noise=True`` (recordings: every order cell's incoherent level at four half-orders) and
``noise=False`` (engine runs, compared by value only), each with the phasors exp(-i k theta)
shared by the channels (the default) and computed per channel (the reference path,
``PHASOR_CACHE_SAMPLES = 0``; both take each channel's spectrum once for all its bands, which
until 2026-12-25 was taken once per band: 80 -> 22 ms and 18 -> 4.9 ms with noise levels and
without, the two changes together, measured against the code before them). Prints the best time of each over
``--repeats`` calls, measured in this run, their ratios, and checks that the values agree.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from bearing_model.diagnosis import features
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
    keep = features.PHASOR_CACHE_SAMPLES
    for shared in (True, False):
        features.PHASOR_CACHE_SAMPLES = keep if shared else 0
        for noise in (True, False):
            ts = []
            for _ in range(a.repeats):
                t0 = time.perf_counter()
                f = extract_features(t, sig, wc, ws, noise=noise)
                ts.append(time.perf_counter() - t0)
            best[shared, noise] = (min(ts), f)
    features.PHASOR_CACHE_SAMPLES = keep
    fn, fv = best[True, True][1], best[True, False][1]
    same = all(fn.value[c] == fv.value[c] for c in fn.value)
    ident = all(best[True, x][1].value == best[False, x][1].value and best[True, x][1].sigma == best[False, x][1].sigma
                for x in (True, False))
    print(f"cells: {len(fn.value)}; values identical with and without noise levels: {same}; "
          f"shared and per-channel phasors bit-identical: {ident}")
    print(f"with noise levels    {1e3 * best[True, True][0]:8.2f} ms   per-channel phasors "
          f"{1e3 * best[False, True][0]:8.2f} ms   ratio {best[False, True][0] / best[True, True][0]:5.2f} x")
    print(f"values only          {1e3 * best[True, False][0]:8.2f} ms   per-channel phasors "
          f"{1e3 * best[False, False][0]:8.2f} ms   ratio {best[False, False][0] / best[True, False][0]:5.2f} x")
    print(f"noise levels cost    {best[True, True][0] / best[True, False][0]:8.2f} x the values alone")

if __name__ == "__main__":
    main()
