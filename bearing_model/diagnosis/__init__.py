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
                    traction.scale on training points; runout nuisance; per-cell z
``locate``          p-value per cell, Benjamini-Hochberg FDR, heat map, before/after spectra
``catalogue``       the 11 candidate effects mapped onto the engine; screening, template fit,
                    BIC + leave-one-point-out selection; verdict
``discrepancy``     unexplained residual: sequentially thresholded least squares on a physics-
                    shaped library of the synchronously averaged residual (a fitted term,
                    not a named effect)
``report``          ``report.md`` + PNG figures; ``verdict.json``
``pipeline``        :func:`diagnose` (``bearing-sim diagnose <folder> --out <dir>``)
``benchmark``       concealed-effect cases from seeds, C1-C4 checks, blind scores, table
==================  ==========================================================================
"""
from .pipeline import diagnose

__all__ = ["diagnose"]
