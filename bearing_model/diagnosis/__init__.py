"""Diagnosis: locate a simulation/recording mismatch, name the missing physics, model it, show the fit.

Everything is SI. Design and literature: ``/work/shared/design/diagnosis.md``; input format:
``/work/shared/recording-format.md``.

==================  ==========================================================================
module              responsibility
==================  ==========================================================================
``recording``       read/validate a recording set (precise errors), write runs (benchmark)
``features``        cells: (channel, frame, order/band) in stationary, shaft- and cage-locked
                    frames (measured cage speed), with their noise levels
``simcache``        engine runs as recorded channels (accel proxy a = -F/m_h), on-disk cache
``compare``         nominal + form-ensemble runs per point; calibration of gains, offsets,
                    traction.scale and the radial clearance (through the mean cage speed)
                    on training points; runout nuisance; per-cell z
``locate``          p-value per cell, Benjamini-Hochberg FDR, heat map, before/after spectra
``catalogue``       the 11 candidate effects mapped onto the engine; screening, template-
                    ladder fit (traction re-profiled), BIC + leave-one-point-out selection;
                    verdict
``discrepancy``     unexplained residual: sequentially thresholded least squares on a physics-
                    shaped library of the synchronously averaged residual (a fitted term,
                    not a named effect)
``report``          ``report.md`` + PNG figures; ``verdict.json``
``pipeline``        :func:`diagnose` (``bearing-sim diagnose <folder> --out <dir>``)
``benchmark``       concealed-effect cases from seeds, C1-C4 checks, blind scores, table
==================  ==========================================================================

Verdict rules (:func:`.catalogue.select`): a candidate *passes* when Delta BIC >= 6 over the
calibrated nominal model (chi^2 differences divided by the overdispersion), its leave-one-
operating-point-out chi^2 gain is positive and it explains >= 20 % of the located cells'
chi^2. ``named``: one passing candidate leads the others by Delta BIC >= 6; ``ambiguous``:
several passing candidates within 6 (the report names the measurement that separates the
leading two); ``none``: no cell survives the false-discovery control (candidates are then
not fitted), or the discoveries sit at a single operating point only (not systematic); ``unexplained``: cells are located but no candidate passes; a sparse-regression
correction of the located cells is then fitted and reported as a fitted term.

Quick use::

    from bearing_model.diagnosis import diagnose
    v = diagnose("recordings/", "out/")      # writes out/verdict.json and out/report.md
    v["verdict"], v["effect"], v["parameter"]

Cost: per operating point one nominal run and six form-ensemble runs of 0.1 s (start-up
0.02 s + window 0.08 s), plus three runs per screened candidate (its template ladder) and
one per refinement; all cached on disk (:mod:`.simcache`), so a second recording set at the
same points costs little (a 6-point set: 50-75 s with a cold cache for the candidates,
5-20 s warm).
"""
from .pipeline import diagnose

__all__ = ["diagnose"]
