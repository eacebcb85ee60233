"""Point models: what evaluates one study point.

A point model turns a dict of dotted overrides into ``(summary, Result | None)``. The runner
only needs the small :class:`PointModel` interface, so the same machinery (pool, Dask,
manifest, resume, table) runs the bearing and any other function.

``"bearing"`` (:class:`BearingPointModel`)
    :func:`build_case` applies the overrides to the 7204AC defaults and builds the
    :class:`BearingSpec` and :class:`OperatingPoint` (their validation runs);
    :func:`run_point` calls :func:`bearing_model.simulate.simulate` and
    :func:`bearing_model.stability.summarize`.
``"surrogate"`` (:class:`SurrogatePointModel`)
    Same parameter paths and validation, but a closed-form stand-in for the dynamics with a
    tunable CPU cost: for tests and benchmarks of the study machinery only. Its numbers are
    *not* bearing physics.

Parameter paths beyond :meth:`BearingSpec.replace`:

``operating.shaft_speed`` [rad/s], ``operating.shaft_speed_rpm`` [r/min],
``operating.axial_load`` [N], ``operating.radial_load`` [N], ``operating.moment_load`` [N m];
``run.duration`` [s] simulated time, ``run.output_interval`` [s] sampling of the stored series,
``run.mode`` ``"load"`` (default) or ``"displacement"``, ``run.save_series`` (bool, keep the
Result file), ``run.settings`` (table passed to ``simulate(settings=...)``);
``cage.gap_ratio`` [-] pocket gap / guide gap (both diametral, the paper's Section 5.5-5.6
ratio) with ``cage.gap_ratio_holds`` = ``"guide_clearance"`` (default: the guide gap is held
and the pocket gap set to ratio x guide, as in Section 5.6) or ``"pocket_clearance"`` (the
pocket gap is held and guide = pocket / ratio, Section 5.5).
"""
from __future__ import annotations

import dataclasses
import importlib
import math
import time
from dataclasses import dataclass, fields
from typing import Any, Mapping

from ..parameters import BearingSpec, OperatingPoint, rpm_to_rad_s

__all__ = ["PointModel", "BearingPointModel", "SurrogatePointModel", "FunctionPointModel", "Case", "build_case", "run_point",
           "resolve_model", "parameter_unit", "OUTPUT_UNITS", "DEFAULT_TABLE_OUTPUTS"]

#: Units of the bearing summary outputs: the scalar keys of
#: :data:`bearing_model.stability.SUMMARY_FIELDS` (``status`` renamed ``result_status``, the
#: nested ``orbit_features`` left out). A test keeps the two in step.
OUTPUT_UNITS: dict[str, str] = {
    "sigma_v": "-",
    "orbit_class": "",
    "max_pocket_force": "N",
    "max_land_force": "N",
    "mean_cage_slip": "-",
    "mean_friction_torque": "N m",
    "result_status": "",
    "settled": "",
    "t_start": "s",
    "t_end": "s",
    "n_samples": "",
    "mean_whirl_speed": "m/s",
    "orbit_stable": "",
    "mean_orbit_radius": "m",
    "max_orbit_radius": "m",
    "mean_orbit_radius_rel": "-",
    "max_orbit_radius_rel": "-",
    "whirl_ratio": "-",
    "mean_cage_speed": "rad/s",
    "mean_drive_torque": "N m",
}

#: Outputs kept in the summary table when a study does not list its own.
DEFAULT_TABLE_OUTPUTS: tuple[str, ...] = ("sigma_v", "orbit_class", "max_pocket_force", "max_land_force",
                                          "mean_cage_slip", "mean_friction_torque", "mean_orbit_radius_rel",
                                          "result_status")

_GROUP_UNITS: dict[str, dict[str, str]] = {
    "geometry": {"n_balls": "-", "f_inner": "-", "f_outer": "-", "*": "m"},
    "cage": {"mass": "kg", "inertia_axial": "kg m^2", "inertia_transverse": "kg m^2", "pocket_friction": "-",
             "land_friction": "-", "land_damping": "N s/m", "contact_damping_ratio": "-", "gap_ratio": "-",
             "gap_ratio_holds": "", "*": "m"},
    "traction": {"slip_regularization": "m/s", "strips": "-", "extrapolation": "", "*": "-"},
    "environment": {"temperature": "K", "pressure": "Pa", "gas_molar_mass": "kg/mol", "gas_viscosity": "Pa s",
                    "gravity": "m/s^2", "thermal_contraction": "", "*": "-"},
    "model": {"inner_ring_mass": "kg", "inner_ring_inertia": "kg m^2", "max_penetration": "m",
              "free_tilt": "", "*": "-"},
    "material": {"elastic_modulus": "Pa", "poisson_ratio": "-", "density": "kg/m^3",
                 "expansion_coefficient": "1/K", "conductivity": "W/(m K)", "name": ""},
    "operating": {"shaft_speed": "rad/s", "shaft_speed_rpm": "r/min", "axial_load": "N", "radial_load": "N",
                  "moment_load": "N m"},
    "run": {"duration": "s", "output_interval": "s", "mode": "", "save_series": "", "settings": ""},
}

_RUN_KEYS = {"duration", "output_interval", "mode", "save_series", "settings"}
_DERIVED_CAGE = {"gap_ratio", "gap_ratio_holds"}
_OPERATING = {f.name for f in fields(OperatingPoint)} | {"shaft_speed_rpm"}


def parameter_unit(path: str) -> str:
    """SI unit of a dotted parameter path (``""`` for text/bool settings, ``"-"`` dimensionless)."""
    parts = path.split(".")
    if parts[0] == "materials" and len(parts) == 3:
        return _GROUP_UNITS["material"].get(parts[2], "")
    table = _GROUP_UNITS.get(parts[0])
    if table is None or len(parts) != 2:
        return ""
    return table.get(parts[1], table.get("*", ""))


@dataclass(frozen=True)
class Case:
    """Everything one bearing run needs, built and validated from a point's overrides."""

    spec: BearingSpec
    operating: OperatingPoint
    duration: float  #: simulated time [s]
    mode: str = "load"
    output_interval: float | None = None  #: [s]; None = the engine's default
    save_series: bool = True
    settings: Mapping[str, Any] | None = None


def _check_bearing_path(path: str, where: str, extra_groups: frozenset[str] = frozenset()) -> None:
    group, _, name = path.partition(".")
    if group in extra_groups:
        return
    if group == "operating":
        if name not in _OPERATING:
            raise ValueError(f"{where}: unknown parameter {path!r}; operating.<name> with name in {sorted(_OPERATING)}")
        return
    if group == "run":
        if name not in _RUN_KEYS:
            raise ValueError(f"{where}: unknown run setting {path!r}; allowed run.<{'|'.join(sorted(_RUN_KEYS))}>")
        return
    if group == "cage" and name in _DERIVED_CAGE:
        return
    spec_groups = {f.name: f for f in fields(BearingSpec)}
    if group not in spec_groups or not name:
        raise ValueError(f"{where}: unknown parameter path {path!r}; expected '<group>.<name>' with group in "
                         f"{sorted(list(spec_groups) + ['operating', 'run'])}")
    obj = getattr(BearingSpec(), group)
    if group == "materials":
        part, _, attr = name.partition(".")
        if part not in ("rings", "balls", "cage") or attr not in {f.name for f in fields(getattr(obj, "rings"))}:
            raise ValueError(f"{where}: unknown parameter {path!r}; expected materials.<rings|balls|cage>.<field> "
                             f"with field in {sorted(f.name for f in fields(obj.rings))}")
        return
    known = {f.name for f in fields(obj)} | (_DERIVED_CAGE if group == "cage" else set())
    if name not in known:
        raise ValueError(f"{where}: unknown parameter {path!r}; known {group}.<name>: {sorted(known)}")


def build_case(params: Mapping[str, Any], base_spec: BearingSpec | None = None,
               extra_groups: frozenset[str] = frozenset()) -> Case:
    """Apply dotted overrides to the defaults (or ``base_spec``) and validate them.

    Returns a :class:`Case`. Raises ``ValueError`` naming the parameter, its value and the
    allowed range (from :mod:`bearing_model.parameters`). Paths of ``extra_groups`` are
    ignored (a model's own settings).
    """
    spec_changes: dict[str, Any] = {}
    op_changes: dict[str, Any] = {}
    run: dict[str, Any] = {}
    gap_ratio = None
    holds = "guide_clearance"
    for path, value in params.items():
        _check_bearing_path(path, where=path, extra_groups=extra_groups)
        group, _, name = path.partition(".")
        if group in extra_groups:
            continue
        if isinstance(value, list):
            value = tuple(value)
        if group == "operating":
            op_changes[name] = value
        elif group == "run":
            run[name] = value
        elif path == "cage.gap_ratio":
            gap_ratio = value
        elif path == "cage.gap_ratio_holds":
            holds = value
        else:
            spec_changes[path] = value
    if "shaft_speed_rpm" in op_changes:
        if "shaft_speed" in op_changes:
            raise ValueError("operating.shaft_speed and operating.shaft_speed_rpm are both set; give one")
        from ..parameters import check_range

        rpm = op_changes.pop("shaft_speed_rpm")
        check_range("operating.shaft_speed_rpm", rpm, 0.0, 60000.0, unit="r/min")
        op_changes["shaft_speed"] = rpm_to_rad_s(float(rpm))
    spec = base_spec or BearingSpec()
    if gap_ratio is not None:
        from ..parameters import check_range

        check_range("cage.gap_ratio", gap_ratio, 0.0, None, lo_open=True, unit="(pocket gap / guide gap)")
        if holds not in ("guide_clearance", "pocket_clearance"):
            raise ValueError(f"cage.gap_ratio_holds = {holds!r}; allowed 'guide_clearance' or 'pocket_clearance'")
        if holds == "guide_clearance":
            if "cage.pocket_clearance" in spec_changes:
                raise ValueError("cage.gap_ratio with gap_ratio_holds='guide_clearance' sets cage.pocket_clearance; "
                                 "do not give both")
            guide = spec_changes.get("cage.guide_clearance", spec.cage.guide_clearance)
            spec_changes["cage.pocket_clearance"] = float(gap_ratio) * float(guide)
        else:
            if "cage.guide_clearance" in spec_changes:
                raise ValueError("cage.gap_ratio with gap_ratio_holds='pocket_clearance' sets cage.guide_clearance; "
                                 "do not give both")
            pocket = spec_changes.get("cage.pocket_clearance", spec.cage.pocket_clearance)
            spec_changes["cage.guide_clearance"] = float(pocket) / float(gap_ratio)
    elif "cage.gap_ratio_holds" in params:
        raise ValueError("cage.gap_ratio_holds is set but cage.gap_ratio is not")
    try:
        spec = spec.replace(**spec_changes) if spec_changes else spec
    except TypeError as e:  # e.g. a table given for a scalar field
        raise ValueError(f"bad parameter value: {e}") from None
    try:
        op = dataclasses.replace(OperatingPoint(), **op_changes)
    except TypeError as e:
        raise ValueError(f"bad operating value: {e}") from None
    from ..parameters import check_range

    duration = run.get("duration", 0.2)
    check_range("run.duration", duration, 0.0, 100.0, lo_open=True, unit="s")
    interval = run.get("output_interval")
    if interval is not None:
        check_range("run.output_interval", interval, 0.0, float(duration), lo_open=True,
                    unit="s (at most run.duration)")
    mode = run.get("mode", "load")
    if mode not in ("load", "displacement"):
        raise ValueError(f"run.mode = {mode!r}; allowed 'load' or 'displacement'")
    save = run.get("save_series", True)
    if not isinstance(save, bool):
        raise ValueError(f"run.save_series = {save!r}; allowed true or false")
    settings = run.get("settings")
    if settings is not None and not isinstance(settings, Mapping):
        raise ValueError(f"run.settings = {settings!r}; allowed: a table of engine settings")
    return Case(spec=spec, operating=op, duration=float(duration), mode=mode,
                output_interval=None if interval is None else float(interval), save_series=save,
                settings=dict(settings) if settings is not None else None)


def _engine_settings(case: Case):
    """The ``settings`` argument of simulate() for a case (output interval folded in)."""
    settings = dict(case.settings or {})
    if case.output_interval is not None:
        settings.setdefault("output_interval", case.output_interval)
    if not settings:
        return None
    try:  # the engine's own settings class, when it has one
        from .. import simulate as sim_mod

        cls = getattr(sim_mod, "Settings", None) or getattr(sim_mod, "SimulationSettings", None)
    except ImportError:
        cls = None
    if cls is not None and dataclasses.is_dataclass(cls):
        known = {f.name for f in fields(cls)}
        unknown = set(settings) - known
        if unknown:
            raise ValueError(f"run.settings: unknown engine setting(s) {sorted(unknown)}; known {sorted(known)}")
        return cls(**settings)
    return settings


def run_point(params: Mapping[str, Any]):
    """Run one bearing point: ``(summary dict, Result)``.

    Applies the dotted overrides (incl. ``operating.*`` and ``run.duration``), calls
    ``simulate(spec, op, duration, mode, settings)`` and ``stability.summarize(result)``.
    """
    from ..simulate import simulate
    from ..stability import summarize

    case = build_case(params)
    result = simulate(case.spec, case.operating, case.duration, mode=case.mode, settings=_engine_settings(case))
    summary = {k: v for k, v in summarize(result).items() if k in OUTPUT_UNITS or k == "status"}
    summary["result_status"] = summary.pop("status", result.status)
    return summary, (result if case.save_series else None)


class PointModel:
    """Interface of a point model (subclass or duck-type).

    Attributes:
        name: registry name.
        outputs: output name -> unit, in table order.
    """

    name = "point"
    outputs: Mapping[str, str] = {}
    default_outputs: tuple[str, ...] | None = None  #: table columns by default (None: all outputs)

    def check_path(self, path: str, where: str) -> None:
        """Raise ``ValueError`` (naming ``where``) if ``path`` is not a parameter of this model."""

    def check(self, params: Mapping[str, Any]) -> None:
        """Raise ``ValueError`` if a point's parameters are invalid (run before anything runs)."""

    def run(self, params: Mapping[str, Any]):
        """Evaluate one point: ``(summary dict, Result or None)``."""
        raise NotImplementedError

    def warm(self) -> None:
        """Compile / load kernels once per worker process (called by the worker initializer)."""

    def unit(self, path: str) -> str:
        """Unit of a parameter path."""
        return parameter_unit(path)


class BearingPointModel(PointModel):
    """The bearing: :func:`build_case` + ``simulate`` + ``summarize``."""

    name = "bearing"
    outputs = OUTPUT_UNITS
    default_outputs = DEFAULT_TABLE_OUTPUTS

    def check_path(self, path: str, where: str) -> None:
        _check_bearing_path(path, where)

    def check(self, params: Mapping[str, Any]) -> None:
        build_case(params)

    def run(self, params: Mapping[str, Any]):
        return run_point(params)

    def warm(self) -> None:
        """A short run and its summary: compiles (or loads from numba's cache) every kernel and
        imports everything a point uses, so the first point of a worker costs what the others do."""
        from .. import simulate as sim

        warm = getattr(sim, "warm_up", None)
        if callable(warm):
            warm()
            return
        from ..stability import summarize

        summarize(sim.simulate(BearingSpec(), OperatingPoint(), 2.0e-3))


class SurrogatePointModel(PointModel):
    """Closed-form stand-in for the dynamics: exercises studies without the engine.

    Accepts every bearing path (validated by :func:`build_case`) plus ``surrogate.cost``
    (CPU seconds of busy work per point, default 0), ``surrogate.fail`` (bool: raise a
    ``RuntimeError``) and ``surrogate.series`` (bool, default true: return a small Result).
    The outputs are smooth functions shaped like the paper's trends (sigma_v falls with
    axial load, rises with radial load, is lowest at clearance 0.06 mm and gap ratio 0.2);
    they are not bearing physics.
    """

    name = "surrogate"
    outputs = {**{k: OUTPUT_UNITS[k] for k in DEFAULT_TABLE_OUTPUTS}, "worker_pid": "-",
               "worker_numba_threads": "-", "worker_warm_calls": "-"}
    _EXTRA = frozenset({"surrogate"})

    def check_path(self, path: str, where: str) -> None:
        if path.partition(".")[0] == "surrogate":
            if path not in ("surrogate.cost", "surrogate.fail", "surrogate.series", "surrogate.sleep"):
                raise ValueError(f"{where}: unknown surrogate setting {path!r}; allowed surrogate.<cost|fail|series|sleep>")
            return
        _check_bearing_path(path, where)

    def check(self, params: Mapping[str, Any]) -> None:
        for p in params:
            self.check_path(p, p)
        build_case(params, extra_groups=self._EXTRA)
        from ..parameters import check_range

        check_range("surrogate.cost", params.get("surrogate.cost", 0.0), 0.0, 600.0, unit="s")
        check_range("surrogate.sleep", params.get("surrogate.sleep", 0.0), 0.0, 600.0, unit="s")

    def run(self, params: Mapping[str, Any]):
        import os

        import numpy as np

        from ..results import Result
        from . import _worker

        if params.get("surrogate.fail", False):
            raise RuntimeError(f"surrogate point asked to fail (params {dict(params)!r})")
        case = build_case(params, extra_groups=self._EXTRA)
        cost = float(params.get("surrogate.cost", 0.0))
        x = 0.0
        t_end = time.process_time() + cost
        while time.process_time() < t_end:  # pure-Python CPU work: scales only with processes
            for k in range(2000):
                x = math.sin(x + k)
        if params.get("surrogate.sleep", 0.0):
            time.sleep(float(params["surrogate.sleep"]))
        fa, fr = case.operating.axial_load, case.operating.radial_load
        pd_mm = case.spec.geometry.radial_clearance * 1e3
        ratio = case.spec.cage.pocket_clearance / case.spec.cage.guide_clearance
        speed = case.operating.shaft_speed
        sigma_v = (0.02 + 0.3 * fr / (fr + fa) + 40.0 * (pd_mm - 0.06) ** 2 + 0.05 * (ratio - 0.2) ** 2
                   + 0.01 * speed / 2094.4)
        summary = {
            "sigma_v": sigma_v,
            "orbit_class": "circle" if sigma_v < 0.1 else ("periodic" if sigma_v < 0.3 else "chaotic"),
            "max_pocket_force": 5.0 + 0.01 * fr / max(ratio, 1e-3),
            "max_land_force": 2.0 + 0.02 * fr * ratio,
            "mean_cage_slip": 0.01 + 0.05 * fr / (fr + fa),
            "mean_friction_torque": 1e-5 * (fa + fr),
            "mean_orbit_radius_rel": min(1.0, 0.3 + sigma_v),
            "result_status": "ok",
            "worker_pid": os.getpid(),
            "worker_numba_threads": _worker.numba_threads(),
            "worker_warm_calls": _worker.warm_calls(),
        }
        result = None
        if params.get("surrogate.series", True) and case.save_series:
            n = 200
            t = np.linspace(0.0, case.duration, n)
            w = 0.4 * speed
            r = 0.05e-3 * (1.0 + sigma_v * np.sin(7.0 * w * t))
            result = Result(t=t, series={"cage_y": r * np.cos(w * t), "cage_z": r * np.sin(w * t)},
                            params={k: v for k, v in params.items() if not isinstance(v, Mapping)},
                            meta={"model": "surrogate"})
        return summary, result

    def warm(self) -> None:
        """Compile a small numba kernel, as the bearing model compiles its own."""
        import numba
        import numpy as np

        @numba.njit(cache=False)
        def _kernel(x):
            s = 0.0
            for v in x:
                s += v * v
            return s

        _kernel(np.ones(4))


class FunctionPointModel(PointModel):
    """Any function ``fn(params) -> (summary dict, Result or None)`` as a point model.

    Parameters are not checked (the function owns them) and outputs have no units; the study
    must list its ``outputs``. Give it as ``model = "package.module:function"``; the function
    must be importable by that name in every worker.
    """

    accepts_any_output = True

    def __init__(self, fn, name: str):
        self.fn = fn
        self.name = name
        self.outputs = {}

    def check_path(self, path: str, where: str) -> None:
        if not isinstance(path, str) or not path:
            raise ValueError(f"{where}: parameter names must be non-empty strings")

    def run(self, params: Mapping[str, Any]):
        out = self.fn(dict(params))
        if not (isinstance(out, tuple) and len(out) == 2 and isinstance(out[0], Mapping)):
            raise ValueError(f"point function {self.name} returned {type(out).__name__}; "
                             "expected (summary dict, Result or None)")
        return dict(out[0]), out[1]


_REGISTRY: dict[str, PointModel] = {"bearing": BearingPointModel(), "surrogate": SurrogatePointModel()}


def resolve_model(name: "str | PointModel") -> PointModel:
    """Point model from a registry name, ``"package.module:attr"`` or an instance."""
    if isinstance(name, PointModel):
        return name
    if not isinstance(name, str):
        raise ValueError(f"study.model = {name!r}; allowed a name in {sorted(_REGISTRY)} or 'package.module:attr'")
    if name in _REGISTRY:
        return _REGISTRY[name]
    mod, sep, attr = name.partition(":")
    if not sep or not mod or not attr:
        raise ValueError(f"study.model = {name!r}; allowed {sorted(_REGISTRY)} or 'package.module:attr'")
    try:
        obj = getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"study.model = {name!r} cannot be imported: {e}") from None
    if isinstance(obj, type):
        obj = obj()
    if not callable(getattr(obj, "run", None)):
        if callable(obj):
            return FunctionPointModel(obj, name)
        raise ValueError(f"study.model = {name!r} is neither a point model (with run(params)) nor a function")
    return obj
