"""Parametric studies at scale: local process pool by default, Dask when one machine is not enough.

A study is a base case plus grid, list or Latin-hypercube variations of any dotted parameter
(TOML file or Python API); each point runs the bearing engine (``simulate`` + ``summarize``)
or any other point model. Everything is SI.

==================  ==========================================================================
module              responsibility
==================  ==========================================================================
``definition``      :class:`Study`, :class:`Grid`, :class:`Zipped`, :class:`LatinHypercube`;
                    TOML loading; expansion into points; validation before anything runs
``models``          point models: ``"bearing"`` (:func:`build_case`, :func:`run_point`),
                    ``"surrogate"`` (closed-form stand-in for tests and benchmarks), or
                    any ``"package.module:function"`` returning (summary, Result|None);
                    derived paths ``operating.shaft_speed_rpm``, ``cage.gap_ratio``; units
``runner``          :func:`run_study`, :func:`run_study_file`, :class:`LocalPool`,
                    :class:`DaskRunner`, :class:`StudyResult`; progress bar; resume
``store``           study folder: manifest (params, versions, status, errors), per-point
                    ``summary.json`` + ``result.npz``, ``summary.csv`` + ``summary.units.json``
``figures``         any output against any parameter; the design-plane map (Agg)
``design``          :func:`design_question`: radial clearance x gap ratio over a load envelope
``command``         the ``bearing-sim study`` subcommand (:func:`~.command.add_arguments`,
                    :func:`~.command.cli_study`)
``_worker``         worker side: one-thread limits, warm-up once per process, the point task
``_dask``           Dask worker plugin (imported only with a scheduler)
==================  ==========================================================================

Quick use::

    from bearing_model.studies import Study, Grid, run_study
    st = Study("axial", base={"operating.radial_load": 0.0}, run={"duration": 0.2},
               variations=(Grid({"operating.axial_load": [50, 100, 200, 400]}),))
    res = run_study(st, "out/axial")               # all cores; scheduler="tcp://..." for Dask
    res.plot("sigma_v", "operating.axial_load", path="out/axial/sigma_v.png")

Outputs per point (bearing; :data:`OUTPUT_UNITS`, from ``stability.summarize``): ``sigma_v`` [-]
(Eq. 6), ``orbit_class``, ``max_pocket_force`` [N], ``max_land_force`` [N], ``mean_cage_slip`` [-],
``mean_friction_torque`` [N m], ``result_status`` (``ok`` or why the run stopped) and more.

Running at scale (many nodes): start a scheduler and workers on the nodes (``dask scheduler``;
``dask worker tcp://host:8786 --nworkers <cores> --nthreads 1``, or dask-jobqueue / dask-kubernetes),
with this package installed in the same version on every node, then
``run_study(study, out, scheduler="tcp://host:8786")``. Each point is one task; results come back
to the driver, which alone writes the study folder, so the workers need no shared file system.
What limits it: (1) the number of points (one point is not split across workers: a study of N
points cannot use more than N cores, and the last wave leaves cores idle when N is not a
multiple of the core count); (2) the driver's bandwidth and disk for Result files (a 0.2 s run
at 1e-4 s output interval is ~0.1-1 MB; thousands of points per minute would saturate one
driver: set ``run.save_series = false`` for tolerance studies); (3) the scheduler's per-task
overhead (~1 ms), negligible for points of seconds to minutes; (4) worker start-up and the
one-off numba compilation per worker (seconds), amortised over the points a worker runs.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "Study": "definition", "Grid": "definition", "Zipped": "definition", "LatinHypercube": "definition",
    "Point": "definition", "load_study": "definition",
    "PointModel": "models", "BearingPointModel": "models", "SurrogatePointModel": "models", "FunctionPointModel": "models", "Case": "models",
    "build_case": "models", "run_point": "models", "resolve_model": "models", "parameter_unit": "models",
    "OUTPUT_UNITS": "models", "DEFAULT_TABLE_OUTPUTS": "models",
    "run_study": "runner", "run_study_file": "runner", "LocalPool": "runner", "DaskRunner": "runner",
    "StudyResult": "runner", "default_workers": "runner",
    "plot_output": "figures", "plot_design_plane": "figures",
    "design_question": "design", "design_study": "design", "analyse_design": "design",
    "DesignAnswer": "design",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    # Lazy: a spawned worker imports this package to find its initializer; nothing heavy
    # (numpy, numba) may load before the worker has set its thread limits.
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'bearing_model.studies' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{mod}", __name__), name)


def __dir__():
    return __all__
