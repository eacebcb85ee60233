"""Diagnosis: locate a simulation/recording mismatch, name the missing physics, model it, show the fit.

Everything is SI. Design and literature: ``/work/shared/design/diagnosis.md``; input format:
``/work/shared/recording-format.md``.

==================  ==========================================================================
module              responsibility
==================  ==========================================================================
``recording``       read/validate a recording set (precise errors), write runs (benchmark)
``features``        cells: (channel, frame, order/band) in stationary, shaft- and cage-locked
                    frames (measured cage speed), with their noise levels; an engine run's
                    envelope cells predicted with the recording's stated noise (Rician mean)
``simcache``        engine runs as recorded channels (accel proxy a = -F/m_h), on-disk cache
``compare``         nominal + form-ensemble runs per point; calibration of gains, offsets,
                    traction.scale and the radial clearance (through the mean cage speed)
                    on training points; runout nuisance; per-cell z
``locate``          p-value per cell, Benjamini-Hochberg FDR, heat map, before/after spectra
``catalogue``       the 11 candidate effects mapped onto the engine; screening, template-
                    ladder fit (traction re-profiled), BIC + leave-one-point-out selection;
                    verdict; the named parameter re-estimated on its signature cells
``signature``       whole-signature route when no cell is significant: every candidate's
                    template against the residuals with a correlated model-form covariance
                    (diagonal + coherent form, traction, gain, offset, roll-off directions),
                    p-values from a parametric-bootstrap null of the nominal model
``bandwidth``       the named effect's parameter refitted with the sensor cut-off profiled,
                    where the effect's cells identify it (the recordings state no bandwidth;
                    no new engine run)
``formerror``       the named parameter's interval widened by its dependence on the model's
                    form (refits with every form-ensemble member's template) and ended where
                    no member's bearing is valid cold, and the 'after' prediction kept to
                    the cell changes the members agree on, without the (channel, frame)
                    groups whose change the training points contradict
``discrepancy``     unexplained residual: group best-subset regression of the synchronously
                    averaged residual of the located cells on a physics-shaped library (speed
                    and load terms in proportion to the cell's nominal amplitude), one support
                    shared by the cells, chosen by leave-one-point-out cross-validation; a
                    cell it does not predict is left uncorrected, and no term is carried
                    beyond its training range (a fitted term, not a named effect)
``report``          ``report.md`` + PNG figures; ``verdict.json``
``pipeline``        :func:`diagnose` (``bearing-sim diagnose <folder> --out <dir>``)
``benchmark``       concealed-effect cases from seeds, C1-C4 checks, blind scores, table
==================  ==========================================================================

Verdict rules (:func:`.catalogue.select`): a candidate *passes* when Delta BIC >= 6 over the
calibrated nominal model (chi^2 differences divided by the overdispersion), its leave-one-
operating-point-out chi^2 gain is positive (or most folds improve their left-out point and,
with the held-out points' gain, the out-of-sample gain is positive) and it explains >= 20 %
of the located cells' chi^2. ``named``: one passing candidate leads the others by Delta BIC
>= 6; ``ambiguous``: several passing candidates within 6, or a candidate that does not pass
fits better than the best passing one by 6 or more (:func:`.catalogue.outfitting`: the
criterion prefers what the validation rejects; the report names the measurement that
separates the leading two); ``none``: no cell survives the false-discovery control
(candidates are then not fitted), or the discoveries sit at a single operating point only
(not systematic); ``unexplained``: cells are located but no candidate passes (the reason
gives the best candidate's figures and the rule it misses); a sparse-regression correction
of the located cells is then fitted and reported as a fitted term. A ``named`` verdict of
either route whose fitted effect leaves as much evidence located (the sum of -log10 p) as
the nominal model did or more, or as many cells or more (at least one) with a new one among
them, is turned ``unexplained`` (:func:`.pipeline.check_explains`): it adds as much mismatch
as it removes. The same cells, each less significant, pass.
The check is of the effect's fit, not of the report's 'after' prediction (the fitted change
shrunk to what the form members agree on, less the groups the training points contradict).

Signature route (:func:`.signature.signature_route`), when the rules above give ``none``: a
candidate passes when its bootstrap-calibrated p-value is below 0.01 / 11 (Bonferroni over
the catalogue), its fitted value improves the held-out points more than it improves the null
replicates' held-out points and its leave-one-point-out fits improve the left-out points
more than the same folds improve the replicates' (each bootstrap p < 0.05: better than all
24 replicates; or, for the folds, the out-of-sample gain, folds + held-out points, is better
than all 24 replicates' and the folds' better than their median). ``named``: the passing
candidate of largest Delta chi^2 leads the next passing one by >= 6 (one parameter each: the
cell route's Delta BIC rule) and no candidate detected below the threshold that does not
validate fits better than it by 6 or more; ``ambiguous`` otherwise. When none passes but
some candidate's p-value is below the threshold, the one of largest Delta chi^2 is tested
again with each cell's change multiplied by the form members' agreement on it (the 'after'
prediction's factor, :func:`.signature.form_agreed_retest`): passing there it is named, and
the reason gives both validations; else ``unexplained`` (a mismatch is located along its
template, and the fit along it does not carry to the points it was not fitted on). ``none``
otherwise.
The located cells are then the ones that carry the largest shares of the candidates'
statistics (marked ``via``).

Quick use::

    from bearing_model.diagnosis import diagnose
    v = diagnose("recordings/", "out/")      # writes out/verdict.json and out/report.md
    v["verdict"], v["effect"], v["parameter"]

Cost: per operating point one nominal run and eight form-ensemble runs of 0.1 s (start-up
0.02 s + window 0.08 s), plus three runs per screened candidate (its template ladder), for
every strong candidate one run per training point (at its leave-one-point-out estimate) and
one or two per refinement; when the signature route runs, three runs per point for every
candidate, 24 null replicates and 8 chaos re-runs of the nominal model per point, and for a
retest on the agreed change one run per point for the nominal form and each of its six
members. All are
cached on disk (:mod:`.simcache`), so a second recording set at the same points costs
little; ``workers`` computes them on several processes (the CLI uses one per core).
"""
from .pipeline import diagnose

__all__ = ["diagnose"]
