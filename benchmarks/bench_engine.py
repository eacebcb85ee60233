"""Benchmark of the bearing-dynamics engine on the reference case (Section 5: 20,000 r/min,
Fa 2000 N, Fr 800 N, 10 balls and the cage, full DOF and full physics).

Prints, all measured in this one run on one core:
  * wall seconds per simulated second of the fast path (compiled adaptive velocity Verlet,
    the default) after warm-up;
  * the speed ratio against the scipy ``solve_ivp`` reference path (RK45, same right-hand
    side, same tolerances) and against the compiled Dormand-Prince path, on a short window,
    and the accuracy of both compiled paths against a tight scipy DOP853 solution there;
  * peak resident memory of a run of ``--duration`` simulated seconds with outputs every
    ``--output-interval`` seconds;
  * where the time goes: steps per simulated second, right-hand-side evaluations per step,
    microseconds per evaluation, and the share of the traction integration.

Usage: ``python benchmarks/bench_engine.py [--duration 1.0] [--window 0.002]``.
The last line is the headline figure.
"""
from __future__ import annotations

import argparse
import os
import resource
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from bearing_model import BearingSpec, OperatingPoint  # noqa: E402
from bearing_model import state as S  # noqa: E402
from numba import njit  # noqa: E402

from bearing_model.kernels import rhs  # noqa: E402
from bearing_model.simulate import SimulationSettings, Simulator  # noqa: E402


@njit
def _rhs_loop(n, t, y, P, BP, GN, GW, TL, nd):
    dy = np.empty(y.shape[0])
    d = np.empty(nd)
    acc = 0.0
    for _ in range(n):
        rhs(t, y, P, BP, GN, GW, TL, dy, d, False)
        acc += dy[0]
    return acc


def _rhs_cost(sim: Simulator, n: int = 50000, **changes) -> float:
    """Microseconds per right-hand-side evaluation at the simulator's current state (a
    compiled loop, no Python or allocation overhead per call)."""
    m = sim.model
    P = m.P.copy()
    for k, v in changes.items():
        P[S.P[k]] = v
    nd = S.n_diag(sim.z)
    _rhs_loop(10, sim.t, sim.y, P, m.BP, m.GN, m.GW, m.TL, nd)
    t0 = time.perf_counter()
    _rhs_loop(n, sim.t, sim.y, P, m.BP, m.GN, m.GW, m.TL, nd)
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=1.0, help="simulated seconds of the timed run [s]")
    ap.add_argument("--window", type=float, default=0.01, help="window of the scipy comparison [s]")
    ap.add_argument("--window-start", type=float, default=0.15,
                    help="start of the comparison window [s] (the cage whirls on the land by then)")
    ap.add_argument("--output-interval", type=float, default=1e-4,
                    help="output spacing [s] (1e-4 s: ~75 samples per cage revolution, as the studies)")
    args = ap.parse_args()

    spec, op = BearingSpec(), OperatingPoint()
    settings = SimulationSettings(output_interval=args.output_interval)

    # warm-up (JIT compile or cache load) outside the timings
    t0 = time.perf_counter()
    for integ in ("verlet", "dopri"):
        sim = Simulator(spec, op, settings=SimulationSettings(output_interval=args.output_interval,
                                                              integrator=integ))
        sim.initialize()
        sim.advance(1e-4)
    print(f"warm-up (compile or cache load, static start): {time.perf_counter() - t0:.2f} s")

    # --- timed run -----------------------------------------------------------------------
    sim = Simulator(spec, op, settings=settings)
    sim.initialize()
    t0 = time.perf_counter()
    chunk = 0.01
    t = 0.0
    while t < args.duration - 1e-12:
        st = sim.advance(min(args.duration, t + chunk))
        t = sim.t
        if not st.ok:
            print("run stopped:", st.message)
            break
    wall = time.perf_counter() - t0
    res = sim.result()
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    per_s = wall / max(sim.t, 1e-12)
    steps_per_s = sim.n_steps / sim.t
    print(f"timed run: {sim.t:.3f} simulated s in {wall:.2f} s wall; {sim.n_steps} steps "
          f"({sim.n_rejected} rejected), {sim.n_rhs} RHS evaluations, {res.t.size} output samples")
    print(f"  mean step {1e6 * sim.t / sim.n_steps:.2f} us, {steps_per_s:,.0f} steps per simulated s, "
          f"{sim.n_rhs / sim.n_steps:.2f} RHS evaluations per step")
    full = _rhs_cost(sim)
    no_traction = _rhs_cost(sim, mu_scale=0.0)
    print(f"  RHS cost at the final state: {full:.2f} us per evaluation; without traction "
          f"{no_traction:.2f} us (traction over the ellipse = {100 * (full - no_traction) / full:.0f} %)")
    print(f"  RHS evaluations account for {100 * sim.n_rhs * full * 1e-6 / wall:.0f} % of the wall time")
    print(f"peak resident memory: {rss_mb:.0f} MiB (outputs every {args.output_interval:g} s)")

    # --- fast path vs scipy reference on a short window ----------------------------------
    base = Simulator(spec, op, settings=settings)
    base.initialize()
    base.advance(args.window_start)
    state0 = base.get_state()
    t_a = base.t
    runs = {}
    for label, s in (
        ("verlet", settings),
        ("dopri", SimulationSettings(output_interval=args.output_interval, integrator="dopri")),
        ("scipy RK45", SimulationSettings(output_interval=args.output_interval, integrator="RK45")),
        ("scipy DOP853 tight", SimulationSettings(output_interval=args.output_interval, integrator="DOP853",
                                                  rtol=1e-10, atol_position=1e-12, atol_velocity=1e-8,
                                                  atol_rate=1e-5)),
    ):
        r = Simulator(spec, op, settings=s)
        r.initialize()
        r.set_state(state0)
        t0 = time.perf_counter()
        r.advance(t_a + args.window)
        runs[label] = (time.perf_counter() - t0, r.result())
    ref = runs["scipy DOP853 tight"][1]
    for label in ("verlet", "dopri", "scipy RK45"):
        fast = runs[label][1]
        n = min(ref.t.size, fast.t.size)
        dq = np.max(np.abs(fast["Qi"][:n] - ref["Qi"][:n])) / np.max(ref["Qi"][:n])
        dc = np.max(np.hypot(fast["cage_y"][:n] - ref["cage_y"][:n], fast["cage_z"][:n] - ref["cage_z"][:n]))
        dp = np.max(np.abs(fast["pocket_force"][:n] - ref["pocket_force"][:n]))
        dw = np.max(np.abs(fast["cage_speed"][:n] - ref["cage_speed"][:n]))
        print(f"accuracy of {label:10s} (default tolerances) against scipy DOP853 rtol 1e-10 over "
              f"{args.window * 1e3:g} ms: max|dQi|/max Qi {dq:.1e}, cage centre {dc * 1e9:.1f} nm, "
              f"pocket force {dp:.3f} N (max {ref['pocket_force'][:n].max():.2f} N), cage speed {dw:.1e} rad/s")
    ratio = runs["scipy RK45"][0] / runs["verlet"][0]
    print("window wall times: " + ", ".join(f"{k} {v[0]:.3f} s" for k, v in runs.items()))
    print(f"speed ratio verlet vs scipy RK45 (same RHS, same tolerances): {ratio:.1f}x; "
          f"verlet vs compiled dopri: {runs['dopri'][0] / runs['verlet'][0]:.1f}x")
    print(f"HEADLINE: {per_s:.2f} s wall per simulated second (target <= 2), {ratio:.0f}x faster than the "
          f"scipy path, peak {rss_mb:.0f} MiB")


if __name__ == "__main__":
    main()
