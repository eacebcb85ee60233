"""Parallel efficiency of a parametric study: 1 and 2 local workers, and a 2-worker Dask cluster.

Run: ``.venv/bin/python benchmarks/bench_studies.py [--points 24] [--duration 0.1] [--repeats 2]``

The study is a grid of real bearing points (``simulate`` + ``summarize``, Fa 500-3000 N x
Fr 0-800 N at 20,000 r/min; each point writes its Result and summary as in production).
Efficiency with n workers is E_n = T_1 / (n T_n), T the wall time of the whole study with the
workers already started and warmed (start-up is printed separately: it is paid once per
worker, not per point); each executor runs the study ``--repeats`` times and the best wall
time counts, which filters out other processes sharing the cores. Also printed: the worker
busy fraction (sum of point times / (workers x wall)), which shows the runner's own overhead
even when other load on the machine makes the efficiency itself unmeasurable; a
load-independent estimate, busy_n / busy_1 x cpu_1 / cpu_n (cpu: summed thread CPU time of
the points), i.e. the efficiency with the cores to ourselves; and the load average, which
says whether other processes were competing. The last line is the headline: the lower of the two 2-worker
efficiencies, against the 85 % target.

How the same study runs on a many-node Dask cluster, and what limits it
------------------------------------------------------------------------
Start a scheduler (``dask scheduler``) and, on every node, workers with one thread each and
as many processes as cores (``dask worker tcp://<host>:8786 --nworkers <cores> --nthreads 1``;
or dask-jobqueue on a batch system, dask-kubernetes in a cloud), with the same version of this
package installed on every node. Then ``bearing-sim study <file> <out> --scheduler
tcp://<host>:8786`` (or ``run_study(..., scheduler=...)``) submits one task per point. A worker
plugin limits numba/BLAS to one thread and warms the compiled kernels once per worker process.
Results come back to the driver, which alone writes the study folder: no shared file system is
needed, and a study interrupted on the cluster resumes from the driver's folder.
What limits the scaling:
(1) granularity: a point is one indivisible task, so N points cannot use more than N cores,
    and the last wave idles cores when N is not a multiple of the core count (with points of
    unequal cost, sorting the longest first or oversubscribing points per core helps);
(2) the driver: it receives and compresses every Result (a 0.3 s run sampled every 1e-4 s is
    ~1-3 MB); at thousands of points per minute its network and disk saturate, so tolerance
    studies should set ``run.save_series = false`` (summaries are ~1 kB);
(3) scheduler overhead (~1 ms per task) and the manifest rewrite (throttled to every 2 s) are
    negligible for points of seconds to minutes;
(4) start-up: worker processes, imports and the numba kernels (from the on-disk cache, else a
    compile of some seconds) cost a fixed time per worker, amortised over its points;
(5) memory: one point holds its full time history until it returns (tens of MB for long runs).
The same code path is measured here on a 2-worker LocalCluster; what changes on many nodes is
the network between driver and workers, which matters only through (2).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bearing_model.studies import Grid, Study, run_study  # noqa: E402
from bearing_model.studies.runner import DaskRunner, LocalPool, default_workers  # noqa: E402


def make_study(n_points: int, duration: float, model: str) -> Study:
    """A grid of about ``n_points`` points (axial x radial load)."""
    n_fr = 2
    n_fa = max(1, n_points // n_fr)
    fa = [500.0 + (3000.0 - 500.0) * i / max(1, n_fa - 1) for i in range(n_fa)]
    base = {"operating.shaft_speed_rpm": 20000.0}
    if model == "surrogate":
        base["surrogate.cost"] = duration * 20.0  # CPU seconds per point, ~ a bearing point
    return Study(name="bench", model=model, base=base,
                 run={"duration": duration, "output_interval": 1e-4},
                 variations=(Grid({"operating.axial_load": fa, "operating.radial_load": [0.0, 800.0]}),))


def timed(study: Study, runner, root: Path, tag: str, repeats: int) -> tuple[float, float, float, float]:
    """(start-up [s], best study wall time over ``repeats`` [s], its busy fraction, its point CPU time [s]).

    Start-up covers opening the executor and warming every worker (``runner.start``). The busy
    fraction is sum(point wall times) / (workers x study wall time): the share of worker time
    spent inside points, i.e. what the runner loses to scheduling, transfer and writing.
    """
    t0 = time.perf_counter()
    with runner:
        runner.start()
        t_start = time.perf_counter() - t0
        walls = []
        for k in range(repeats):
            t0, p0 = time.perf_counter(), time.process_time()
            res = run_study(study, root / f"{tag}-{k}", runner=runner, progress=False)
            wall = time.perf_counter() - t0
            driver = time.process_time() - p0
            bad = {k: v for k, v in res.statuses.items() if v != "done"}
            if bad:
                raise SystemExit(f"{tag}: points not done: {bad}; errors {res.failed}")
            busy = sum(e["elapsed"] for e in res.manifest["points"].values()) / (runner.workers * wall)
            cpu = sum(res.store.read_point(p)["worker"]["cpu_time"] for p in res.statuses)
            walls.append((wall, busy, cpu, driver))
    best = min(walls)
    print(f"  [{tag}: driver CPU {best[3]:.2f} s = {100 * best[3] / best[0]:.0f} % of one core while running]")
    return t_start, best[0], best[1], best[2]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=24, help="study points (default 24)")
    ap.add_argument("--duration", type=float, default=0.1, help="simulated time per point [s] (default 0.1)")
    ap.add_argument("--model", default="bearing", help="point model (bearing or surrogate)")
    ap.add_argument("--repeats", type=int, default=2,
                    help="runs per executor; the best wall time counts (default 2: filters other load)")
    args = ap.parse_args(argv)
    study = make_study(args.points, args.duration, args.model)
    n = len(study.validate())
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"study: {n} points, {args.model}, {args.duration} s simulated each; cores here: {default_workers()}; "
          f"load average before: {load:.2f}")
    root = Path(tempfile.mkdtemp(prefix="bench_studies_"))
    try:
        s1, t1, b1, c1 = timed(study, LocalPool(1, model=args.model), root, "local1", args.repeats)
        print(f"local pool, 1 worker : start-up {s1:6.2f} s, study {t1:7.2f} s ({t1 / n:.2f} s/point), "
              f"busy {100 * b1:5.1f} %")
        s2, t2, b2, c2 = timed(study, LocalPool(2, model=args.model), root, "local2", args.repeats)
        e2 = t1 / (2 * t2)
        print(f"local pool, 2 workers: start-up {s2:6.2f} s, study {t2:7.2f} s, efficiency {100 * e2:5.1f} %, "
              f"busy {100 * b2:5.1f} %")
        from distributed import LocalCluster

        t0 = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=40) as cluster:
            t_cluster = time.perf_counter() - t0
            sd, td, bd, cd = timed(study, DaskRunner(cluster.scheduler_address, model=args.model), root, "dask2",
                           args.repeats)
        ed = t1 / (2 * td)
        print(f"Dask LocalCluster, 2 workers x 1 thread: start-up {t_cluster + sd:6.2f} s (cluster "
              f"{t_cluster:.2f} s), study {td:7.2f} s, efficiency {100 * ed:5.1f} %, busy {100 * bd:5.1f} %")
        incl = (t1 + s1) / (2 * (t2 + s2))
        print(f"(local 2-worker efficiency including worker start-up: {100 * incl:5.1f} %)")
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"load average after: {load:.2f} (other processes on these cores lower every figure)")
        # What the efficiency would be with the cores to ourselves: the runner's busy fraction times
        # the CPU-time ratio (parallel points needing more CPU than serial ones is a real loss).
        est2 = b2 / b1 * c1 / c2
        estd = bd / b1 * c1 / cd
        print(f"load-independent estimate (busy_n / busy_1 x cpu_1 / cpu_n): local {100 * est2:.1f} %, "
              f"Dask {100 * estd:.1f} %")
        head = min(e2, ed)
        verdict = "meets" if head >= 0.85 else "BELOW"
        print(f"parallel efficiency on 2 workers: measured local {100 * e2:.1f} %, Dask {100 * ed:.1f} % "
              f"(load average {load:.1f}); load-independent estimate local {100 * est2:.1f} %, "
              f"Dask {100 * estd:.1f} %; headline (measured) {100 * head:.1f} % ({verdict} the 85 % target)")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
