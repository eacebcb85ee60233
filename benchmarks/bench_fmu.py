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
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from test_harness.built import built  # noqa: E402
from test_harness.cosim import FmuBearing, LibraryBearing, run  # noqa: E402
from test_harness.fmi_host import Model  # noqa: E402
from test_harness.rotor import Rotor  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=0.01, help="simulated time of the timing runs [s]")
    ap.add_argument("--step", type=float, default=2e-5, help="communication step of the timing runs [s]")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--coupling", choices=("plain", "stiffness"), default="plain",
                    help="coupling of the timing runs (plain is unstable above 50 us steps)")
    ap.add_argument("--side-load", type=float, default=0.0,
                    help="steady radial side load on the rotor [N] (1600: each bearing ~Fa 2000 N, Fr 807 N)")
    a = ap.parse_args(argv)
    rotor = Rotor(side_load=a.side_load)
    print(f"rotor: {rotor.mass} kg, unbalance {rotor.unbalance:g} kg m, side load {rotor.side_load:g} N, "
          f"per bearing Fa {rotor.preload:g} N, Fr {0.5 * rotor.static_radial_load():.1f} N")
    model = Model.load(built("bearing"))
    for backend in (FmuBearing, LibraryBearing):  # warm-up (JIT cache load)
        run(model, rotor, step=a.step, duration=10 * a.step, coupling="plain", backend=backend)
    walls = {k: math.inf for k in ("fmu", "library", "fmu_steps", "library_steps")}
    for _ in range(a.repeat):  # interleaved, min of the repeats: robust to load from other processes
        for name, backend in (("fmu", FmuBearing), ("library", LibraryBearing)):
            r = run(model, rotor, step=a.step, duration=a.duration, coupling=a.coupling, backend=backend,
                    use_exported_stiffness=False)
            walls[name] = min(walls[name], r.wall)
            walls[name + "_steps"] = min(walls[name + "_steps"], r.wall_steps)
    n = int(round(a.duration / a.step))
    print(f"wall time, {n} communication steps of {a.step:g} s, 2 bearings, {a.coupling} coupling (min of {a.repeat}):")
    print(f"  stepping loop: FMU path (fmpy FMU2Slave) {walls['fmu_steps']:.3f} s, library path "
          f"{walls['library_steps']:.3f} s, ratio {walls['fmu_steps'] / walls['library_steps']:.3f} (target <= 1.10)")
    print(f"  whole run (with both static starts): {walls['fmu']:.3f} s vs {walls['library']:.3f} s, "
          f"ratio {walls['fmu'] / walls['library']:.3f}")
    print(f"  FMI overhead per bearing step: "
          f"{(walls['fmu_steps'] - walls['library_steps']) / (2 * n) * 1e6:.0f} us")

    fine = run(model, rotor, step=1e-5, duration=5e-3, coupling="plain")
    amp = float(np.max(np.abs(fine.q[:, 1:])))
    print(f"largest stable communication step (5 ms runs; fine-step orbit amplitude {amp:.3g} m):")
    for coupling in ("plain", "stiffness"):
        stable = []
        for h in (2e-5, 5e-5, 1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3):
            r = run(model, rotor, step=h, duration=5e-3, coupling=coupling, use_exported_stiffness=False)
            ok = r.ok and float(np.max(np.abs(r.q[:, 1:]))) < 2.0 * amp
            err = math.nan
            if r.ok:
                grid = np.arange(0.0, r.t[-1] + 1e-12, h)
                err = max(float(np.max(np.abs(np.interp(grid, r.t, r.q[:, c]) - np.interp(grid, fine.t, fine.q[:, c]))))
                          for c in (1, 2)) / amp
            stable.append((h, ok, err))
        best = max((h for h, ok, _ in stable if ok), default=None)
        print(f"  {coupling:9s}: " + "  ".join(f"{h:g}:{'ok' if ok else 'unstable'}({e:.2f})" for h, ok, e in stable)
              + (f"  -> largest stable {best:g} s" if best else "  -> none stable"))
    print("  (in brackets: max orbit error against the 10 us run, relative to its amplitude)")
    model.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
