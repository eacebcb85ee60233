"""FMU benchmark: ``python benchmarks/bench_fmu.py [--duration 0.01]``.

Prints, from one run on this machine:

1. wall time of the co-simulated rotor (two bearing FMUs through fmpy) against the same
   coupled model stepped through ``bearing_model`` directly (same master, same steps);
   the issue's target is an FMU path within 10 %;
2. the largest stable communication step with the plain (explicit) coupling and with the
   stiffness coupling (stable: the run completes and the rotor orbit stays within twice the
   amplitude of a fine-step run).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from test_harness.built import built  # noqa: E402
from test_harness.cosim import FmuBearing, LibraryBearing, run  # noqa: E402
from test_harness.fmi_host import Model  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=0.01, help="simulated time of the timing runs [s]")
    ap.add_argument("--step", type=float, default=2e-5, help="communication step of the timing runs [s]")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    model = Model.load(built("bearing"))
    run(model, step=a.step, duration=10 * a.step, coupling="plain")  # warm-up (JIT cache load)
    run(model, step=a.step, duration=10 * a.step, coupling="plain", backend=LibraryBearing)
    walls = {}
    for name, backend in (("fmu", FmuBearing), ("library", LibraryBearing)):
        walls[name] = min(run(model, step=a.step, duration=a.duration, coupling="plain", backend=backend).wall
                          for _ in range(a.repeat))
    n = int(round(a.duration / a.step))
    print(f"wall time, {n} communication steps of {a.step:g} s, 2 bearings (min of {a.repeat}):")
    print(f"  FMU path (fmpy FMU2Slave): {walls['fmu']:.3f} s   library path: {walls['library']:.3f} s   "
          f"ratio {walls['fmu'] / walls['library']:.3f}  (target <= 1.10)")
    print(f"  FMI overhead per bearing step: {(walls['fmu'] - walls['library']) / (2 * n) * 1e6:.0f} us")

    fine = run(model, step=1e-5, duration=5e-3, coupling="plain")
    amp = float(np.max(np.abs(fine.q[:, 1:])))
    print(f"largest stable communication step (5 ms runs; fine-step orbit amplitude {amp:.3g} m):")
    for coupling in ("plain", "stiffness"):
        stable = []
        for h in (2e-5, 5e-5, 1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3):
            r = run(model, step=h, duration=5e-3, coupling=coupling, use_exported_stiffness=False)
            ok = r.ok and float(np.max(np.abs(r.q[:, 1:]))) < 2.0 * amp
            stable.append((h, ok))
        best = max((h for h, ok in stable if ok), default=None)
        print(f"  {coupling:9s}: " + "  ".join(f"{h:g}:{'ok' if ok else 'unstable'}" for h, ok in stable)
              + f"  -> largest stable {best:g} s" if best else "  -> none stable")
    model.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
