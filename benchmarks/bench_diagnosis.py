"""Concealed-effect benchmark of the diagnosis (issue 4): one command, prints the score table.

    .venv/bin/python benchmarks/bench_diagnosis.py --controls 60 --control-seed 5000 --out /tmp/bench_diag --workers 2  # 84 cases
    .venv/bin/python benchmarks/bench_diagnosis.py --seed 11000 --controls 30 --control-seed 12000 --out /tmp/b5
    .venv/bin/python benchmarks/bench_diagnosis.py --quick --out /tmp/bench_quick      # 4 cases

Cases are generated from seeds (bearing_model.diagnosis.benchmark.case_list): every catalogue
effect at two severities, ``--controls`` controls without an effect, and effects outside the
catalogue. Each case records C1-C4 (diagnosis.md) in ``<out>/<case>_truth.json``; the
diagnosis runs blind on the recording folder. Engine runs are cached (``--cache``), so the
nominal model, its form ensemble and the candidate templates are computed once. With
``--workers`` or ``--scheduler`` the cases run as a resumable study (bearing_model.studies).

The scores reached, per seed set, and the log of every change measured on this benchmark:
benchmarks/DIAGNOSIS_RESULTS.md. How the truth differs from the nominal model and how C1-C4
are checked: bearing_model/diagnosis/benchmark.py.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from bearing_model.diagnosis.benchmark import (OUTSIDE_THETA, CaseSpec, case_list, format_table, run_benchmark,
                                               score_cases)
from bearing_model.diagnosis.catalogue import EFFECT_IDS


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="bench_diagnosis_out", help="work folder (recordings, verdicts, rows.jsonl)")
    ap.add_argument("--cache", default=None, help="engine-run cache folder (default: ~/.cache/bearing_model/diagnosis)")
    ap.add_argument("--controls", type=int, default=30, help="number of control cases (no effect)")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per effect and severity")
    ap.add_argument("--control-seed", type=int, default=None, help="first control seed (fresh controls)")
    ap.add_argument("--seed", type=int, default=1000, help="first seed of the effect cases")
    ap.add_argument("--effects", default=None,
                    help="catalogue effects of the effect cases, comma-separated, or 'none' (default: all)")
    ap.add_argument("--outside", type=int, default=2, help="number of seeds of the effect outside the catalogue")
    ap.add_argument("--outside-severities", type=float, nargs="+", default=None, metavar="M",
                    help="amplitudes [m] of the effect outside the catalogue, each at every seed (default 0.6e-6)")
    ap.add_argument("--quick", action="store_true", help="4 cases: 2 effects, 1 control, 1 outside the catalogue")
    ap.add_argument("--report", action="store_true", help="write the Markdown report of every case")
    ap.add_argument("--rescore", action="store_true", help="only re-score <out>/rows.jsonl and print the table")
    ap.add_argument("--workers", type=int, default=None,
                    help="run the cases as a study on a local pool of this many processes (resumable)")
    ap.add_argument("--scheduler", default=None, help="run the cases as a study on this Dask scheduler (tcp://...)")
    ap.add_argument("--state-bandwidth", action="store_true",
                    help="the recordings state the sensors' cut-off (bandwidth_Hz), as a rig with documented "
                         "sensors would; the sensor filter is then no longer a concealed form difference")
    ap.add_argument("--retry-failed", action="store_true",
                    help="with --workers or --scheduler: on resume, run the cases that failed before again")
    a = ap.parse_args(argv)
    if a.rescore:
        rows = [json.loads(ln) for ln in (Path(a.out) / "rows.jsonl").read_text().splitlines() if ln.strip()]
        print(format_table(rows))
        return 0
    if a.quick:
        cases = [CaseSpec("race_defect_q", 11, "race_defect", 3e-6), CaseSpec("raceway_waviness_q", 12,
                 "raceway_waviness", 0.5e-6), CaseSpec("control_q", 13, None),
                 CaseSpec("outside_q", 14, "out_of_catalogue", 0.6e-6)]
    else:
        effects = EFFECT_IDS
        if a.effects is not None:
            names = a.effects.strip()
            effects = () if names.lower() == "none" else tuple(e.strip() for e in names.split(",") if e.strip())
            bad = [e for e in effects if e not in EFFECT_IDS]
            if bad:
                ap.error(f"--effects: {', '.join(bad)} not in the catalogue ({', '.join(EFFECT_IDS)}, or none)")
        thetas = tuple(a.outside_severities) if a.outside_severities else (OUTSIDE_THETA,)
        bad = [t for t in thetas if not 0.0 < t <= 20e-6]
        if bad:
            ap.error(f"--outside-severities: {bad[0]:g} m outside (0, 2e-05] m")
        cases = case_list(n_controls=a.controls, seeds_per=a.seeds, effects=effects, n_out=a.outside,
                          control_seed0=a.control_seed, seed0=a.seed, out_thetas=thetas)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.workers is None and a.scheduler is None:
        (out / "rows.jsonl").write_text("")
    t0 = time.time()
    rows = run_benchmark(cases, out, cache_dir=a.cache, report=a.report, workers=a.workers, scheduler=a.scheduler,
                         retry_failed=a.retry_failed, state_bandwidth=a.state_bandwidth)
    table = format_table(rows)
    print()
    print(table)
    print(f"\n{len(rows)} cases in {time.time() - t0:.0f} s")
    conc = sum(1 for r in rows if r.get("C1") and r.get("C2") and r.get("C3") and r.get("C4"))
    eff = [r for r in rows if r.get("C1") is not None]
    main = sorted(r["C2_main_ratio"] for r in eff if r.get("C2_main_ratio") is not None)
    print(f"cases meeting C1-C4 (all four): {conc} of {len(eff)} cases with a hidden effect (in and outside the catalogue); C1 {sum(bool(r.get('C1')) for r in eff)} "
          f"(literal, sample-by-sample: {sum(bool(r.get('C1_raw')) for r in eff)}); C2 {sum(bool(r.get('C2')) for r in eff)} "
          f"(literal: {sum(bool(r.get('C2_raw')) for r in eff)}; in the effect's strongest channel alone <= 0.5: "
          f"{sum(x <= 0.5 for x in main)}, ratio median {statistics.median(main) if main else float('nan'):.2f}); "
          f"C3 {sum(bool(r.get('C3')) for r in eff)} (literal: {sum(bool(r.get('C3_raw')) for r in eff)}); "
          f"C4 {sum(bool(r.get('C4')) for r in eff)}")
    (out / "scores.txt").write_text(table + "\n")
    (out / "scores.json").write_text(json.dumps(score_cases(rows), indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
