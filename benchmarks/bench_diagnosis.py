"""Concealed-effect benchmark of the diagnosis (issue 4): one command, prints the score table.

    .venv/bin/python benchmarks/bench_diagnosis.py --out /tmp/bench_diag            # full
    .venv/bin/python benchmarks/bench_diagnosis.py --quick --out /tmp/bench_quick   # 4 cases

Cases are generated from seeds (bearing_model.diagnosis.benchmark.case_list): every catalogue
effect at two severities, ``--controls`` controls without an effect, and effects outside the
catalogue. Each case records C1-C4 (diagnosis.md) in ``<out>/<case>_truth.json``; the
diagnosis runs blind on the recording folder. Engine runs are cached (``--cache``), so the
nominal model, its form ensemble and the candidate templates are computed once.

Fifth seed set, never run before and run once (2026-12-20, ``--seed 11000 --controls 30
--control-seed 12000 --workers 2``, 54 cases in 670 s from an empty cache but for the standard
set's runs, at the current code): locate 17/21 of the C4-detectable, top-1 16/21, none named
wrongly, parameter within 20 % 13/16, interval coverage 12/16, false discoveries 0/30,
out-of-catalogue "unexplained" 2/2 (correction: held-out located gain median 0.34, >= 30 % in
2/2), held-out located NRMSE gain median 0.60 (>= 30 % in 12/16), no held-out channel worse by
> 5 % in 14/16. C4_nominal: locate 17/18, top-1 16/18. By z_nominal band: < 3.09 0/3; 3.09-6
0/1; 6-12 5/5 located, 4/5 named (gravity_11020 "unexplained"); >= 12 12/12 located and named.
thermal_contraction_11005 failed at first (its truth's cage-guide clearance closed at -175 C,
benchmark.runnable_truth now draws the tolerances again) and was run alone after the fix
(3 redraws, named, -20 %); the figures include it. Over the five sets: located 80/105, named
70/105, none wrongly; false discoveries 0/180.

Correction of an unexplained residual (2026-12-20, bearing_model.diagnosis.discrepancy; new
rows outside_corr_*): out-of-catalogue cases alone (``CaseSpec(f"outside_{s}", s,
"out_of_catalogue", 0.6e-6)``, a script over run_benchmark), 12 fresh seeds 30000-30011 run
once the shared relative term was chosen: all 12 answered "unexplained", held-out located
NRMSE gain median 0.20, >= 30 % with no channel more than 5 % worse in 5/12, worse in 0/12
(the per-cell fits before: median -0.12, 0/12, worse in 11/12). Seen while choosing (the 7
unexplained of the four seed sets and 11 of seeds 20000-20011): median 0.29, 8/18, worse in
4/18. Verdicts do not depend on the correction (it is fitted after the verdict), so the
four sets' other scores stand.

Fourth seed set, never run before (2026-12-20, ``--seed 9000 --controls 30 --control-seed
10000 --workers 2``, 54 cases in 1803 s, part of the engine runs cached; the code before the
leave-one-point-out null of bearing_model.diagnosis.signature, whose three verdicts on this
set's whole-signature route, rerun at that code, are unchanged): locate 16/22 (all 22 effect
cases in the catalogue are C4-detectable), top-1 15/22, none named wrongly, parameter within
20 % 13/15, interval coverage 12/15, false discoveries 0/30, out-of-catalogue "unexplained"
1/2 (outside_9023 "none"), held-out located NRMSE gain median 0.54 (>= 30 % in 11/15), no
held-out channel worse by > 5 % in 14/15. C4_nominal: locate 16/18, top-1 15/18. By
z_nominal band: < 3.09 0/4; 3.09-6 1/2 located, 0/2 named; 6-12 5/6 located and named; >= 12
10/10 located and named. Control p-values of the signature route: 0/330 below the threshold,
0 below 0.01, 5 below 0.05.

With that leave-one-point-out null the third set's pocket_wear_7002 (below) is answered
"unexplained" instead of gravity (gravity's leave-one-point-out gain 1.3 is reached by 3 of
the 24 null replicates, p 0.16); no other verdict of the four sets moves (the 15 recordings
of the first and third sets whose whole-signature route reaches that test, rerun).

Third seed set, never run before (2026-12-19, ``--seed 7000 --controls 30 --control-seed 8000
--workers 2``, 54 cases in 981 s, the nominal runs cached; the code of the run below): locate
19/21 of the C4-detectable, top-1 14/21, one named wrongly (pocket_wear_7002 as gravity: p
2.1e-5, held-out null p 0.04, leave-one-point-out gain 1.3; its nominal signature has
z_nominal 1.5), parameter within 20 % 11/14, interval coverage 12/14, false discoveries 0/30,
out-of-catalogue "unexplained" 2/2, held-out located NRMSE gain median 0.53 (>= 30 % in 8/14),
no held-out channel worse by > 5 % in 12/14. C4_nominal: locate 17/18, top-1 14/18. By
z_nominal band: < 3.09 2/3 located, 0/3 named; 3.09-6 1/1 located, 0/1 named; 6-12 5/6
located and named; >= 12 11/11 located, 9/11 named (land_damping_7009 "ambiguous" with
thermal_contraction, Delta BIC 611 against 609; traction_change_7011 "unexplained": its
leave-one-point-out gain -32.5, calibrated traction.scale at its bound 0.8). gravity_7020 (p
4.2e-17) fails the held-out null at p 0.12, as gravity_1021 does. Control p-values of the
signature route: 0/330 below the threshold, 0 below 0.01, 5 below 0.05.

Last full run (2026-12-19, ``--controls 60 --control-seed 5000 --workers 2``, 634 s with the
engine runs of the run below cached): all 84 verdict.json identical to the run below but for
the NRMSE, whose located row is now the RMS over channels of each channel's NRMSE on its
located cells (pooled over cells of four units it was the accelerometer cells' gain alone;
bearing_model.diagnosis.pipeline.nrmse_table): held-out located NRMSE gain median 0.59
instead of 0.31, >= 30 % in 10/14 instead of 7/14 (below: traction_change_1011 0.02,
ball_diameter_variation_1012 0.04, misalignment_1017 0.24, gravity_1020 0.00, whose "after"
prediction keeps 52-192 of 1146 changed cells, bearing_model.diagnosis.formerror). New rows:
C4_nominal, the oracle matched filter along the signature the nominal model predicts for the
effect at its true size (z_nominal_signature; bearing_model.diagnosis.benchmark): it fails
for both cage_imbalance cases (z_nominal 1.3 and 1.7 against z_oracle 5.7 and 7.4: the
truth's form turns the imbalance's signature orthogonal to the nominal's), so locate 16/18
and top-1 14/18 of the C4_nominal cases. By z_nominal band (C4 cases): < 3.09 0/2 located;
3.09-6 1/2 located and named; 6-12 5/6 located, 3/6 named; >= 12 10/10 located and named.
The fresh seeds below, run again the same way (394 s cached): all 54 verdict.json identical
but for the NRMSE; held-out located NRMSE gain median 0.76, >= 30 % in 9/10; C4_nominal
fails for cage_imbalance_3001 (z_nominal -0.1) and pocket_wear_3002 (1.6): locate 12/19,
top-1 11/19; by band: < 3.09 0/2; 3.09-6 0/3; 6-12 2/6 located and named; >= 12 10/10
located, 9/10 named (land_damping_3008 "unexplained").

Full run before (2026-12-19, same options, on a 2-core AVX-512 machine, from an empty cache in
1600 s): the engine without any fast-math flags (bearing_model/kernels.py: reassociation made
compiled and cached kernels round differently on this machine), so every chaotic realisation
is new; the diagnosis code is that of the run below. locate 16/20 of the C4-detectable
(16/22 of all effect cases; pocket_wear_1002 and traction_change_1010 fail C4 and are
answered "none"), top-1 14/20 (none named wrongly), parameter within 20 % 12/14 (outside:
gas_drag_1006 +28 %, gravity_1020 +64 %), interval coverage 11/14, false discoveries 0/60,
out-of-catalogue "unexplained" 2/2, held-out located NRMSE gain median 0.31 (>= 30 % in
7/14), no held-out channel worse by > 5 % in 13/14 (ball_diameter_variation_1012: -11 %).
Missed among the detectable: cage_imbalance_1000 ("unexplained" along raceway_waviness, p
4.4e-4, held-out null p 0.32), cage_imbalance_1001 and pocket_wear_1003 ("none"),
misalignment_1016 ("none", p 1.4e-3 against 9.1e-4), gas_drag_1007 ("unexplained": Delta BIC
71, held-out chi^2 gain +76, leave-one-point-out gain -13.5), gravity_1021 ("unexplained":
p 1.3e-7, held-out null p 0.12).

Fresh effect seeds, never run before this one (``--seed 3000 --controls 30 --control-seed
6000 --workers 2``, 54 cases in 987 s, the nominal runs cached): locate 12/21 of the C4-detectable, top-1 11/21 (none named
wrongly), parameter within 20 % 9/11, interval coverage 9/11, false discoveries 0/30,
out-of-catalogue "unexplained" 2/2, held-out located NRMSE gain median 0.78 (>= 30 % in
8/10), no held-out channel worse by > 5 % in 10/11. Misses: cage_imbalance_3001,
pocket_wear_3002 and _3003, gas_drag_3006, traction_change_3010 and _3011,
ball_diameter_variation_3012, misalignment_3016 and gravity_3020 "none" (pocket wear and
traction change at both severities, cage imbalance at the larger, the smaller failing C4, the
others at the smaller: best signature p 0.0028-0.4 against 9.1e-4), land_damping_3008
"unexplained" (cell route). Control p-values of the signature route: 0/330 below the
threshold, 4/330 below 0.01.

Full run before (2026-12-19, same options, 687 s with the engine runs of the run below cached):
the signature route's held-out gain judged against the same gain on the null replicates'
held-out points (bearing_model.diagnosis.signature.HeldoutNull, bootstrap p < 0.1) instead
of against zero. One verdict moved: misalignment_1016 unexplained -> named (3.98e-4 against
4e-4; held-out gain -5.3, null p 0.08; leave-one-point-out gain 39.4). locate 18/22, top-1
16/22 (16/20 of the C4-detectable, none named wrongly), parameter within 20 % 15/16,
interval coverage 13/16, false discoveries 1/60, out-of-catalogue "unexplained" 2/2,
held-out located NRMSE gain median 0.18 (>= 30 % in 8/16), no held-out channel worse by > 5 %
in 14/16. The significant candidates of the controls: control_5053 race_defect null p 0.92.
On the realisation of 2026-12-18 (its engine, its cached runs; 728 s) all 84 verdicts are
unchanged; control_5006's cage_imbalance has null p 0.76 there.

Full run before (2026-12-19, same options, from an empty cache in 1468 s): the engine without
fused multiply-add contraction and with the step controller's proposal kept after a clipped
last step (bearing_model/kernels.py, integrate.py), so every chaotic realisation is new; the
diagnosis code is that of the run below. locate 18/22 (18/20 of the C4-detectable: both
cage_imbalance cases fail C4 here), top-1 15/22 (none named wrongly), parameter within 20 %
14/15 (outside: gas_drag_1006 +35 %), interval coverage 12/15 (race_defect_1018 and _1019,
raceway_waviness_1014), false discoveries 1/60 (control_5053, "unexplained"), out-of-catalogue
"unexplained" 2/2, held-out located NRMSE gain median 0.31 (>= 30 % in 8/15), no held-out
channel worse by > 5 % in 13/15. Moved against the run below, all by realisation (the same
method): pocket_wear_1003 named -> none (p 7.7e-4 -> 1.9e-3 against 9.1e-4),
misalignment_1016 named -> unexplained (3.98e-4 against 4e-4, held-out gain -5.3),
control_5006 unexplained -> none, control_5053 none -> unexplained, the two cage_imbalance
cases now expect "none".

Full run before (2026-12-18, ``--controls 60 --control-seed 5000 --workers 2``, on a new
machine): the previous code from an empty cache in 1484 s (its 84 verdict.json and its table
those of 2026-12-17 below), then with the named parameter of the cell route estimated on its
signature cells (bearing_model.diagnosis.catalogue.refit_on_signature) in 614 s, cached.
76 verdict.json identical; the 8 cell-route named cases whose signature is under half of the
cells moved their estimate and interval only (truth; before -> after): gas_drag_1006 8; 10.0
[4.7, 20.2] -> 10.2 [6.5, 15.6]; gas_drag_1007 20; 12.7 [4.3, 25.4] -> 19.7 [15.3, 25.1];
land_damping_1008 3; 3.4 -> 3.4; land_damping_1009 10; 11.4 [4.9, 17.9] -> 11.1 [7.4, 14.2];
race_defect_1018 2e-6; 1.77 -> 1.75e-6; race_defect_1019 5e-6; 4.42 -> 4.45e-6;
raceway_waviness_1014 3e-7; 3.35 [2.85, 3.94] -> 3.15 [2.94, 3.38]e-7; raceway_waviness_1015
8e-7; 7.6 [6.3, 9.1] -> 7.85 [7.36, 8.4]e-7. Parameter within 20 % 13/17 -> 14/17 (outside:
pocket_wear_1003 46 %, gas_drag_1006 27 %, gravity_1020 68 %), interval coverage 14/17 (the
same three miss), gas_drag_1007's held-out located NRMSE gain 0.64 -> 0.96; every other score
and the confusion matrix unchanged.

Full run before (2026-12-17, ``--controls 60 --control-seed 5000 --workers 2``, on the study
runner with two local workers, on a new machine: 84 cases in 1416 s with the engine runs of
33 cases cached, and in 1101 s with all of them cached, every verdict.json identical
between the two. The previous machine ran the cached benchmark in 693 s. The 33 cases, run
first on this machine at the previous code (all 22 effect cases and 11 controls, 37 min
from an empty cache, 24 of them beside CI), gave the previous machine's verdicts):

    locate 19/22, top-1 17/22 (none named wrongly), top-3 17/22, parameter within 20 %
    13/17 (outside: pocket_wear_1003 46 %, gas_drag_1006 25 %, gas_drag_1007 36 %,
    gravity_1020 68 %), interval coverage 14/17, false discoveries 1/60 controls
    (control_5006: "unexplained", its cage-imbalance signature at p 4.2e-4 against
    9.1e-4), out-of-catalogue answered "unexplained" 2/2; held-out NRMSE gain in the
    located cells median 0.48 (>= 30 % in 10/17), no held-out channel worse by > 5 % in
    16/17 (ball_diameter_variation_1012: torque -10 %).
    New that day (bearing_model.diagnosis.catalogue: fit_candidate, refine_candidate):
    - the leave-one-point-out score of a strong candidate comes from an engine run at the
      left-out estimate, not from the template interpolated between rungs;
    - a fit that sits on a rung is refined by rungs half-way to its neighbours.
      thermal_contraction_1005 is named (was land_damping): 6.92e-5 against 8e-5 (-13 %).
      At 8e-5 the nominal model's guide gap is 6 um of 457 um (the truth's, with its
      clearance 8.6 % larger, about 40 um), so the 8e-5 rung at 15000 r/min carries a
      2-8 kHz acceleration band at z = -315 that the recording does not show; the
      interpolation through it held the fit at the 4e-5 rung and made the leave-one-
      point-out gain -1.9e5. Estimates moved: gas_drag_1006 +20 % -> +25 % (9.6 -> 10.0,
      the 7.5 and 15 rungs), land_damping_1009 +8 % -> +14 %, thermal_contraction_1004
      0 % -> +1.9 %, race_defect_1018 -12.5 % -> -11.2 %, misalignment_1017 -5.5 % ->
      -4.5 %; the other verdicts, estimates and intervals unchanged.
    The day before (same day, at cd4dd73; 693 s with every engine run cached):
    - a whole signature below the route's threshold whose fit does not validate answers
      "unexplained" with its cells located (was "none"): traction_change_1010 and
      gravity_1021 located, control_5006 the false discovery (locate 16 -> 18/22);
    - 8 chaos re-runs per point instead of 2 in the route's covariance:
      pocket_wear_1003 named (top-1 15 -> 16/22, locate 18 -> 19/22);
    - the NRMSE "located" row counts the whole-signature route's cells.
    The sensor cut-off profiled with the named effect (bearing_model.diagnosis.bandwidth)
    moved race_defect_1018 and _1019 from 30 % low to 12.5 % and 11.5 % low (cut-offs of
    10.4 and 10.2 kHz fitted; the truth's is 8 kHz). The three intervals that miss:
    race_defect_1018 and _1019 (0.85-0.93 and 0.83-0.95 of the truth) and gravity_1020.
    Named through the whole-signature route (bearing_model.diagnosis.signature):
    pocket_wear_1003, traction_change_1011, ball_diameter_variation_1012 and _1013,
    misalignment_1016, gravity_1020. Answered "none": cage_imbalance 2/2, pocket_wear_1002.
    Answered "unexplained": traction_change_1010 (misalignment's signature at p 2.8e-9,
    its held-out and leave-one-point-out gains negative), gravity_1021 (p 1.2e-8, likewise).
    C2 (effect <= 0.5 x form error) fails in every effect case at these severities, so no
    case meets all of C1-C4. In the effect's strongest channel alone (cage_y or cage_z in
    every case, the largest change over the base noise) the ratio is 0.31-6.2, median 1.9;
    below 0.5 only for raceway_waviness (0.31, 0.49), whose accelerations carry 44-181x
    the form error. Removing the chaos-only change from the effect (as the C4 oracle does)
    changes these ratios by less than 5 %. C3 on the cage-synchronous part (2026-12-17, as
    C1): 15 of the 22 effect cases (the literal RMS: 4; it measures the whirl's phase drift,
    which no nuisance exceeds). Re-run at 42088c0 (C3 as above, the null's cache key with
    the candidates' bounds, so its nulls recomputed): 1118 s, the 84 verdict.json identical.
    30 fresh controls (seeds 5060-5089, at the new code, 1652 s with the 24 other cases):
    0 false discoveries; their 330 whole-signature p-values: 4 below 0.05, 2 below 0.01,
    none below the route's threshold (the 60 controls above: 17, 5 and 1 of 660).
    The table prints the controls' whole-signature p-value counts (``ctrl_sig_p_*``).

C4 is the feature-space oracle with the model-form allowance and a chaos-null run (see
bearing_model.diagnosis.benchmark); the noise-only oracle of earlier runs is recorded as
``C4_noise_only``.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from bearing_model.diagnosis.benchmark import CaseSpec, case_list, format_table, run_benchmark, score_cases


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="bench_diagnosis_out", help="work folder (recordings, verdicts, rows.jsonl)")
    ap.add_argument("--cache", default=None, help="engine-run cache folder (default: ~/.cache/bearing_model/diagnosis)")
    ap.add_argument("--controls", type=int, default=30, help="number of control cases (no effect)")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per effect and severity")
    ap.add_argument("--control-seed", type=int, default=None, help="first control seed (fresh controls)")
    ap.add_argument("--seed", type=int, default=1000, help="first seed of the effect cases")
    ap.add_argument("--quick", action="store_true", help="4 cases: 2 effects, 1 control, 1 outside the catalogue")
    ap.add_argument("--report", action="store_true", help="write the Markdown report of every case")
    ap.add_argument("--rescore", action="store_true", help="only re-score <out>/rows.jsonl and print the table")
    ap.add_argument("--workers", type=int, default=None,
                    help="run the cases as a study on a local pool of this many processes (resumable)")
    ap.add_argument("--scheduler", default=None, help="run the cases as a study on this Dask scheduler (tcp://...)")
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
        cases = case_list(n_controls=a.controls, seeds_per=a.seeds, control_seed0=a.control_seed, seed0=a.seed)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.workers is None and a.scheduler is None:
        (out / "rows.jsonl").write_text("")
    t0 = time.time()
    rows = run_benchmark(cases, out, cache_dir=a.cache, report=a.report, workers=a.workers, scheduler=a.scheduler)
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
