"""Markdown report with PNG figures beside ``verdict.json``.

Sections: recording set and points (training / held out), calibration, located mismatch
(heat map, strongest cells), verdict and why, candidates (ranked: Delta BIC,
leave-one-point-out gain, located chi^2 explained, fitted parameter and 90 % interval), the
discrepancy term when unexplained, NRMSE per channel before/after on training and held-out
points, and overlays (order spectra, orbit, time series) of the measurement, the nominal
model and the fitted model. All figures use Agg.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .catalogue import LOO_MEDIAN_P, effect
from .compare import run_bandwidth, through_sensors
from .features import ORBIT_ORDERS, channel_unit, synchronous_orbit
from .locate import plot_heatmap, plot_located_cells, plot_spectra
from .simcache import HOUSING_MASS, STARTUP, simulate_channels
from .signature import HELDOUT_ALPHA

__all__ = ["write_report"]


def _fmt(x, unit=""):
    if x is None:
        return "-"
    try:
        return f"{x:.4g}{(' ' + unit) if unit else ''}"
    except (TypeError, ValueError):
        return str(x)


def _p(x) -> str:
    """A p-value of the report's tables to two digits, '-' when it was not computed."""
    return "-" if x is None else format(x, ".2g")


def _overlays(out: Path, res: dict, points, cache_dir=None) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    held = [p for p in points if p.role == "heldout"] or points
    p = held[-1]
    fitted = None
    if res["effect"] is not None:
        e = effect(res["effect"])
        fitted = through_sensors(simulate_channels(e.spec_at(p.spec, res["parameter"]["value"]), p.op, p.window,
                                                   STARTUP, cache_dir=cache_dir), run_bandwidth(p))
    run = p.run
    t = run.t - run.t[0]
    sel = t <= p.window
    nom = through_sensors(p.sim_channels, run_bandwidth(p))  # as the recording's sensors see it, where stated
    # orbit
    fig, ax = plt.subplots(figsize=(5, 5))
    curves = []  #: the orbits drawn as lines, y + i z [um]
    samples = None
    if "cage_y" in run.channels and "cage_z" in run.channels:
        off_y = res["calibration"]["offsets_m"].get("cage_y", 0.0)
        off_z = res["calibration"]["offsets_m"].get("cage_z", 0.0)
        samples = (run.channels["cage_y"][sel] - off_y + 1j * (run.channels["cage_z"][sel] - off_z)) * 1e6
        ax.plot(samples.real, samples.imag, ",", color="0.4", label="measured (offsets removed)")
        # the measured orbit's cage-synchronous average: the probe noise averages out of it
        avg = synchronous_orbit(p.cells, p.meas) * 1e6 + np.mean(samples)
        if avg.size:
            curves.append(avg)
            ax.plot(avg.real, avg.imag, "-", color="k", lw=1.2,
                    label=f"measured, cage-synchronous average (orders +/-1..{max(abs(k) for k in ORBIT_ORDERS)})")
    for run_ch, colour, name in ((nom, "tab:red", "nominal"), (fitted, "tab:blue", "fitted")):
        if run_ch is not None:
            curves.append((run_ch["cage_y"] + 1j * run_ch["cage_z"]) * 1e6)
            ax.plot(curves[-1].real, curves[-1].imag, "-", color=colour, lw=0.6, label=name)
    ax.set_xlabel("cage_y [um]")
    ax.set_ylabel("cage_z [um]")
    title = f"cage orbit at {p.label} ({p.role})"
    # when the probe noise spreads the samples far beyond the orbits, frame the orbits (a square
    # frame, so the box takes the equal aspect; with "datalim" matplotlib would drop the x limits)
    adjustable = "datalim"
    if samples is not None:
        pts = np.concatenate(curves)
        centre = complex(np.median(pts.real), np.median(pts.imag))
        lim = 1.3 * float(np.max(np.abs(pts - centre)))
        if lim > 0 and np.percentile(np.abs(samples - centre), 90) > 2.0 * lim:
            ax.set_xlim(centre.real - lim, centre.real + lim)
            ax.set_ylim(centre.imag - lim, centre.imag + lim)
            title += "\nmost samples (probe noise) lie outside this frame"
            adjustable = "box"
    ax.set_aspect("equal", adjustable)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "orbit.png", dpi=110)
    plt.close(fig)
    figs.append(("orbit.png", f"Cage orbit at {p.label} ({p.role}): measured (samples, and their cage-synchronous "
                 "average, from which the probe noise averages out), nominal, fitted."))
    # time series
    chans = [c for c in ("cage_y", "cage_speed", "friction_torque", "outer_ring_accel_y") if c in run.channels]
    fig, axes = plt.subplots(len(chans), 1, figsize=(8, 1.8 * len(chans) + 0.5), sharex=True, squeeze=False)
    n_show = min(int(0.02 / np.median(np.diff(run.t))), int(sel.sum()))
    for ax, ch in zip(axes[:, 0], chans):
        ax.plot(t[:n_show] * 1e3, run.channels[ch][:n_show], color="0.4", lw=0.6, label="measured")
        ax.plot(nom["t"][:n_show] * 1e3, nom[ch][:n_show], color="tab:red", lw=0.8, label="nominal")
        if fitted is not None:
            ax.plot(fitted["t"][:n_show] * 1e3, fitted[ch][:n_show], color="tab:blue", lw=0.8, label="fitted")
        ax.set_ylabel(ch, fontsize=7)
    axes[0, 0].legend(fontsize=6, ncol=3)
    axes[-1, 0].set_xlabel("time in the analysed window [ms]")
    fig.suptitle(f"time series at {p.label} ({p.role}); phases are not reproducible, compare levels "
                 "and content", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "timeseries.png", dpi=110)
    plt.close(fig)
    figs.append(("timeseries.png", "Time series (first 20 ms of the window)."))
    return figs


def signature_cells_table(located: list) -> list:
    """Markdown lines of the whole-signature route's located cells (those with a ``via``),
    under the candidate each was located by: a cell can stand under several candidates."""
    L = ["", "Cells carrying the largest shares of the named (or tied) candidate's Delta, or, for an "
         "unexplained verdict, of the detection statistic of every candidate below the threshold, "
         "candidate by candidate (a cell can stand under several). A share is the cell's part of that "
         "candidate's total; other cells can contribute negatively, so a candidate's listed shares "
         "can add up to more than 100 %:", "",
         "| candidate | channel | frame | order/band | point | share |", "|---|---|---|---|---|---|"]
    for d in located:
        if d.get("via"):
            L.append(f"| {d['via'].removeprefix('signature of ')} | {d['channel']} | {d['frame']} | "
                     f"{d['order']} | {d['operating_point']} | {100 * d['share_of_delta']:.0f} % |")
    return L


def write_report(out_dir, res: dict, points, cal, loc, after, extra, cache_dir=None) -> Path:
    """Write ``report.md`` and its figures into ``out_dir``; returns the report path."""
    out = Path(out_dir)
    plot_heatmap(loc, out / "located_heatmap.png")
    figs = [("located_heatmap.png", "Located mismatch: -log10 p per cell and operating point (nominal model, "
             "calibrated); outlined cells are BH discoveries.")]
    if after is not None:
        plot_heatmap(after, out / "located_after.png", title="after the fit")
        figs.append(("located_after.png", "The same after the fitted term."))
    top = res["located_summary"][0] if res["located_summary"] else None
    # a signature verdict: the order cell carrying the largest share of its statistic
    via = [d for d in res["located"] if d.get("via") and d["frame"] in ("cage", "shaft")]
    if via:
        top = via[0]
    ch, fr = (top["channel"], top["frame"]) if top and top["frame"] in ("cage", "shaft") else ("cage_orbit", "cage")
    plot_spectra(points, cal, out / "spectra.png", ch, fr, extra)
    figs.append(("spectra.png", f"{ch}: {fr}-frame order amplitudes, measured vs nominal (before) and fitted (after)."))
    if plot_located_cells(points, cal, res["located"], out / "located_cells.png", extra):
        figs.append(("located_cells.png", "The located cells (DC and band cells included): residual in noise levels "
                     "with the nominal model (before) and with the fitted term (after)."))
    try:
        figs += _overlays(out, res, points, cache_dir)
    except Exception as e:  # a figure must not lose the verdict
        figs.append(("", f"(overlay figures failed: {e})"))
    L = ["# Diagnosis report", ""]
    L += [f"**Verdict: {res['verdict']}**" + (f" - `{res['effect']}`" if res["effect"] else ""), "",
          res["reason"], ""]
    if res.get("separating_measurement"):
        L += [f"Separating measurement: {res['separating_measurement']}", ""]
    if res["parameter"]:
        pr = res["parameter"]
        L += [f"Fitted parameter: {pr['name']} = {_fmt(pr['value'], pr['unit'])}, 90 % interval "
              f"[{_fmt(pr['interval'][0])}, {_fmt(pr['interval'][1])}] {pr['unit']}", ""]
        L += [f"Note: {n}." for n in pr.get("interval_notes") or []] + ([""] if pr.get("interval_notes") else [])
        named = next((f for f in res["candidates"] if f["id"] == res["effect"]), {})
        fa, ro = named.get("form_allowance"), named.get("sensor_roll_off")
        if named.get("estimated_on_signature_cells"):
            L += [f"The value and its interval are estimated on the effect's signature cells only "
                  f"({named['estimated_on_signature_cells']} cells of the training points; outside them a template "
                  "holds only another realisation of the cage whirl, bearing_model.diagnosis.catalogue."
                  "refit_on_signature); the candidates were selected on every cell.", ""]
        if fa:
            L += ["The interval includes the model-form allowance of the parameter (refitted with each "
                  f"form-ensemble member's template): sd of ln|value| {fa['log_sd']:.3f}; relative shifts "
                  + ", ".join(f"{k} {100 * x:+.1f} %" for k, x in fa["member_relative_shifts"].items()) + ".", ""]
        ap = res.get("after_prediction")
        if ap:
            L += [f"The 'after' columns, heat map and spectra use the effect's cell changes shrunk by the form members' "
                  f"spread (empirical Bayes, bearing_model.diagnosis.formerror): of {ap['cells']} changed cells, "
                  f"{ap['kept']} kept (median factor {ap['median_factor_kept'] or 0.0:.2f}), {ap['zeroed']} predicted "
                  "unchanged (the members disagree on them by as much as the change). The orbit and time-series "
                  "overlays are the engine run at the fitted value.", ""]
            dg = ap.get("dropped_groups") or []
            if dg:
                L += ["The 'after' prediction also leaves these groups of cells at the nominal model, because on the "
                      "training points their error is larger with the effect's change than without it: the recordings "
                      "do not support the model's change there (bearing_model.diagnosis.formerror."
                      "drop_contradicted): " + "; ".join(
                          f"{d['channel']}|{d['frame']} (squared error {d['train_sse_nominal']:.3g} without, "
                          f"{d['train_sse_with_change']:.3g} with, ({channel_unit(d['channel'])})^2)" for d in dg)
                      + ".", ""]
        ck = res.get("explains_check")
        if ck and ck.get("kept") and ck["located_before"] == 0:
            L += ["No cell is located with the nominal model, nor with the effect at its fitted value "
                  "(bearing_model.diagnosis.pipeline.check_explains): the whole signature named it.", ""]
        elif ck and ck.get("kept"):
            L += [f"The name reduces the located mismatch (bearing_model.diagnosis.pipeline.check_explains, judged on "
                  f"the fit): with the effect at its fitted value {ck['located_after']} of the {ck['located_before']} "
                  f"located cells stay located (evidence, the sum of -log10 p, {ck['evidence_after']:.1f} against "
                  f"{ck['evidence_before']:.1f})"
                  + (f"; with the 'after' prediction {res['located_after_fit']} do." if res.get("located_after_fit")
                     is not None else "."), ""]
        if ro and ro.get("stated"):
            lo, hi = ro.get("stated_range_Hz") or (ro["cutoff_Hz"], ro["cutoff_Hz"])
            L += [f"Sensor roll-off: the recordings' stated bandwidth, a first-order cut-off at {lo:.0f}"
                  + (f"-{hi:.0f}" if hi > lo else "") + " Hz, is applied to every model run compared with them "
                  "(not profiled); the comparison, the value above and the 'after' columns include it.", ""]
        elif ro:
            L += ["Sensor roll-off, profiled with the parameter (the recordings state no bandwidth): "
                  + (f"a first-order cut-off at {ro['cutoff_Hz']:.0f} Hz fits best; the value above and the "
                     "'after' columns include it." if ro["cutoff_Hz"] else "no roll-off fits best."), ""]
    L += ["## Operating points", "", "| run | point | role | window [s] |", "|---|---|---|---|"]
    for p in res["points"]:
        L.append(f"| {p['run']} | {p['label']} | {p['role']} | {p['window_s']:.3f} |")
    c = res["calibration"]
    L += ["", "## Calibration (training points only)", "",
          f"- traction.scale = {c['traction.scale']:.3f} (bounds {c['bounds']['traction.scale']})",
          f"- radial clearance change = {100 * c.get('radial_clearance_change', 0.0):+.1f} % (bounds "
          f"{[f'{100 * x:+.0f} %' for x in c['bounds'].get('radial_clearance_change', (0, 0))]}, fitted to the mean "
          f"cage speed)",
          f"- gains: {', '.join(f'{k} {v:.3f}' for k, v in c['gains'].items()) or 'none'} (bounds {c['bounds']['gain']})",
          f"- offsets [m]: {', '.join(f'{k} {v:.3g}' for k, v in c['offsets_m'].items()) or 'none'}",
          f"- delay: {c['delay']}; probe runout: {c['probe_runout']}",
          f"- housing acceleration proxy: a = -(F - mean F) / m_h with m_h = {HOUSING_MASS} kg (a choice)", ""]
    n_bh = sum(1 for d in res["located"] if not d.get("via"))
    L += ["## Located mismatch", "", f"{n_bh} cells discovered (BH q = {loc.q:g})."
          + (" The located cells of this verdict are the signature cells below (whole-signature route)."
             if n_bh == 0 and res["located"] else ""), ""]
    if res["located_summary"]:
        L += ["| channel | frame | order/band | points | sum -log10 p |", "|---|---|---|---|---|"]
    for d in res["located_summary"]:
        L.append(f"| {d['channel']} | {d['frame']} | {d['order']} | {d['n_points']} | {d['sum_log10p']:.1f} |")
    sr = res.get("signature_route")
    if sr:
        L += ["", "## Whole-signature route", "",
              "No cell was significant on its own, so every candidate's whole template was tested against "
              "the residuals with a correlated model-form covariance; each p-value is calibrated on "
              f"{sr['replicates']} bootstrap recordings of the nominal model within its form tolerances "
              f"(threshold p < {sr['threshold_p']:.2g}, Bonferroni over the catalogue). The p-values are the tail "
              "of a scaled chi^2 fitted to the replicates by moments: below about 1e-4 they are an "
              "extrapolation, good for ranking, not as probabilities.", "",
              "The held-out gain of a candidate below the threshold is compared with the same gain on the "
              f"null replicates' held-out points (its bootstrap p must be below {HELDOUT_ALPHA:g}), and its "
              "leave-one-point-out (LOO) gain with the replicates' at the same fold estimates (the same "
              "level; or else the out-of-sample gain, held-out + LOO, every point scored by a fit that did not "
              f"see it, must beat the replicates' at that level and the LOO gain their median, p < {LOO_MEDIAN_P:g}): "
              "a fit changes the chi^2 of points it was not fitted on even without an effect.", ""]
        shape = sr.get("shape") or {}
        if sr.get("statistic") == "shape":
            L += ["A candidate is detected by its shape statistic S: the squared projection of the residuals "
                  "on the direction of its template at the best theta, with the amplitude free (the amplitude "
                  "column: 1 is the nominal model's at that theta). The amplitude of a real bearing's "
                  "signature depends on the model's form; theta is estimated, and validated, by the fit "
                  "with the nominal amplitude (GLS Delta).", ""]
        L += ["| id | GLS Delta | S | amplitude | null mean | null sd | p | held-out gain | its null p | LOO gain "
              "| its null p | out-of-sample null p | passes |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for f in res["candidates"]:
            if f.get("route") != "signature":
                continue
            nl = sr["null"][f["id"]]
            sh = shape.get(f["id"])
            L.append(f"| {f['id']} | {f['delta_bic']:.1f} | {'-' if sh is None else format(sh['statistic'], '.1f')} | "
                     f"{'-' if sh is None else format(sh['amplitude'], '.2f')} | {nl['mean']:.1f} | {nl['sd']:.1f} | "
                     f"{f['signature_p']:.2g} | {f['heldout_chi2_gain']:.1f} | "
                     f"{_p(f.get('heldout_null_p'))} | {f['loo_chi2_gain']:.1f} | {_p(f.get('loo_null_p'))} | "
                     f"{_p(f.get('out_of_sample_null_p'))} | "
                     f"{f['passes']} |")
        for f in res["candidates"]:
            nv = f.get("nominal_change_validation")
            if f.get("route") == "signature" and nv:
                L += ["", f"{f['id']}'s held-out and LOO figures are those of its second validation, with each "
                      "cell's change multiplied by the form members' agreement on it (the 'after' prediction's "
                      "factor; bearing_model.diagnosis.signature.form_agreed_retest), run because no fit "
                      f"validated with the nominal model's whole change. With that change: held-out gain "
                      f"{nv['heldout_gain']:.1f} (null p {_p(nv['heldout_null_p'])}), LOO gain "
                      f"{nv['loo_gain']:.1f} (null p {_p(nv['loo_null_p'])}), out-of-sample null p "
                      f"{_p(nv['out_of_sample_null_p'])}."]
        if any(d.get("via") for d in res["located"]):
            L += signature_cells_table(res["located"])
    L += ["", "## Candidates (ranked)", "",
          "Delta BIC is the cell route's; for candidates of the whole-signature route the column holds "
          "their GLS Delta (section above).", "",
          "| id | Delta BIC | LOO chi2 gain | located chi2 explained | value | 90 % interval | unit | passes |",
          "|---|---|---|---|---|---|---|---|"]
    for f in res["candidates"]:
        fp = f["fitted_parameters"]
        L.append(f"| {f['id']} | {f['delta_bic']:.1f} | {f['loo_chi2_gain']:.1f} | "
                 f"{100 * f['located_chi2_fraction_explained']:.0f} % | {_fmt(fp['value'])} | "
                 f"[{_fmt(fp['interval'][0])}, {_fmt(fp['interval'][1])}] | {fp['unit']} | {f['passes']} |")
    if not res["candidates"]:
        L.append("| (no candidate screened in) | | | | | | | |")
    if res.get("discrepancy"):
        d = res["discrepancy"]
        L += ["", "## Fitted correction term (not a named physical effect)", "",
              f"Solver: {d['solver']}; library: {', '.join(d['library'])}.", ""]
        sup = ", ".join(d.get("support") or []) or "none (no term predicts a left-out training point better than no correction)"
        L += [f"One scaling law shared by the located cells, each cell with its own coefficient: {sup}. It is "
              "chosen by leave-one-training-point-out cross-validation summed over the cells, and a cell whose "
              "left-out points it predicts no better than no correction is left uncorrected (noise-weighted "
              f"squared error of the cells as corrected {d.get('loo_weighted_sse', float('nan')):.3g}; "
              "without any correction "
              f"{d.get('loo_weighted_sse_uncorrected', float('nan')):.3g}); per cell below, the same figures. "
              "|c_nom| is the cell's calibrated nominal amplitude at the point. The held-out rows of the NRMSE "
              "table below show whether it carries to the points it was not fitted on.", ""]
        for tt in d["terms"]:
            left = (" -- left uncorrected: the shared law does not predict this cell's left-out points better "
                    "than no correction" if d.get("support") and not tt.get("corrected", True) else "")
            held = tt.get("held_at_training_range")
            if held:
                left += f" -- held at its training points' range at {', '.join(held)}"
            L.append(f"- {tt['expression']} (cross-validation {tt['loo_weighted_sse']:.3g}; uncorrected "
                     f"{tt['loo_weighted_sse_uncorrected']:.3g}){left}")
    L += ["", "## NRMSE per channel (order, band and DC cells, the probes' calibrated DC left out; before = nominal, after = fitted)", "",
          "| role | channel | before | after | gain |", "|---|---|---|---|---|"]
    for role, chans in res["nrmse"]["per_role"].items():
        for chn, v in chans.items():
            name = chn if chn != "located" else f"located cells (RMS of {v.get('channels', '?')} channels' NRMSE)"
            L.append(f"| {role} | {name} | {v['before']:.3f} | {v['after']:.3f} | {100 * v['gain']:.1f} % |")
            if chn == "located" and len(v.get("by_channel", {})) > 1:
                for ch, w in v["by_channel"].items():
                    L.append(f"| {role} | located cells of {ch} | {w['before']:.3f} | {w['after']:.3f} | "
                             f"{100 * w['gain']:.1f} % |")
    L += ["", "## Figures", ""]
    for fn, cap in figs:
        if fn:
            L += [f"![{cap}]({fn})", "", cap, ""]
        else:
            L += [cap, ""]
    if res["warnings"]:
        L += ["## Warnings", ""] + [f"- {w}" for w in res["warnings"]]
    path = out / "report.md"
    path.write_text("\n".join(L) + "\n", encoding="utf-8")
    return path
