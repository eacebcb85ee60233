"""``bearing-sim``: command-line interface (subcommands ``run``, ``paper``, ``traction``).

Every subcommand writes a ``summary.json`` beside its outputs (``traction`` only with
``--out``). Exit codes: 0 success; 1 the simulation ran but diverged (``run``; results up to
that point are written); 2 bad input (a parameter out of range, an unknown parameter path,
an unreadable file) - the message names the parameter, its value and the allowed range.

``bearing-sim run``
    One case, by default the paper's reference case (20,000 r/min, Fa 2000 N, Fr 800 N).
    Parameters come from ``--params FILE`` (TOML or JSON: nested tables of the
    :class:`~bearing_model.parameters.BearingSpec` groups, e.g. ``[cage] pocket_clearance =
    3e-4``, plus optional ``[operating]`` with ``shaft_speed_rpm``/``shaft_speed``,
    ``axial_load``, ``radial_load``, ``moment_load`` and ``[run]`` with ``duration``,
    ``output_interval``, ``mode``), then the flags, then ``--set group.name=value`` (last wins).
    All values SI (m, N, s, rad/s) except ``--speed-rpm`` [r/min]. Writes ``result.npz``,
    ``series.csv`` (the main scalar series), ``orbit.png``, ``displacement.png`` and
    ``summary.json`` (stability summary, parameters, wall time, status).
``bearing-sim paper``
    The five studies of Section 5 (:mod:`bearing_model.paper`): per study the orbit grid and
    the sigma_v / force figure, ``table.csv``; ``trends.md`` and ``trends.json``.
``bearing-sim traction``
    The fitted Eq. (2) constants of the Gupta traction law and the per-load errors
    (``--json``: exactly :func:`bearing_model.traction.fit_report` as JSON).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Sequence

__all__ = ["main", "build_parser", "parse_set", "load_params_file", "RUN_CSV_SERIES"]

#: Scalar series written to ``series.csv`` by ``bearing-sim run``.
RUN_CSV_SERIES = ("cage_x", "cage_y", "cage_z", "cage_vy", "cage_vz", "cage_speed", "cage_slip",
                  "cage_tilt_y", "cage_tilt_z", "land_force", "land_friction", "friction_torque",
                  "drive_torque", "ring_x", "ring_y", "ring_z", "ring_ty", "ring_tz", "ring_Fx", "ring_Fy",
                  "ring_Fz", "ring_My", "ring_Mz", "shaft_speed")


class CliError(Exception):
    """Bad input: printed without a traceback, exit code 2."""


# ------------------------------------------------------------------------------------------
# parameter input
# ------------------------------------------------------------------------------------------
def _parse_value(text: str) -> Any:
    """``--set`` value: a JSON literal (number, true/false, list) or else the plain string."""
    t = text.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    try:
        return json.loads(t)
    except json.JSONDecodeError:
        return t


def parse_set(items: Sequence[str] | None) -> dict[str, Any]:
    """``["cage.pocket_clearance=3e-4", ...]`` -> ``{"cage.pocket_clearance": 3e-4, ...}``."""
    out: dict[str, Any] = {}
    for item in items or ():
        path, sep, value = item.partition("=")
        path = path.strip()
        if not sep or not path or "." not in path or not value.strip():
            raise CliError(f"--set {item!r}: expected group.name=value, e.g. --set cage.pocket_clearance=3e-4")
        out[path] = _parse_value(value)
    return out


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, path + "."))
        else:
            out[path] = v
    return out


def load_params_file(path: str | Path) -> dict[str, Any]:
    """Dotted overrides from a TOML or JSON parameter file (nested tables flattened)."""
    p = Path(path)
    if not p.is_file():
        raise CliError(f"--params {str(p)!r}: file not found")
    try:
        if p.suffix.lower() == ".json":
            data = json.loads(p.read_text())
        elif p.suffix.lower() == ".toml":
            with open(p, "rb") as f:
                data = tomllib.load(f)
        else:
            raise CliError(f"--params {str(p)!r}: allowed file types .toml or .json")
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        raise CliError(f"--params {str(p)!r}: cannot parse: {e}") from None
    if not isinstance(data, dict):
        raise CliError(f"--params {str(p)!r}: expected a table of parameter groups at the top level")
    return _flatten(data)


_SPEED_KEYS = ("operating.shaft_speed_rpm", "operating.shaft_speed")


def _put(params: dict[str, Any], key: str, value: Any) -> None:
    """Set an override; a speed given in one form replaces the other form."""
    if key in _SPEED_KEYS:
        for other in _SPEED_KEYS:
            params.pop(other, None)
    params[key] = value


def _run_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Dotted overrides of ``run``: the file, then the flags, then ``--set`` (last wins)."""
    params: dict[str, Any] = {}
    if args.params:
        params.update(load_params_file(args.params))
    flags = {"operating.shaft_speed_rpm": args.speed_rpm, "operating.axial_load": args.axial,
             "operating.radial_load": args.radial, "run.duration": args.duration, "run.mode": args.mode,
             "run.output_interval": args.output_interval}
    for k, v in flags.items():
        if v is not None:
            _put(params, k, v)
    for k, v in parse_set(args.set).items():
        _put(params, k, v)
    params.setdefault("run.duration", 0.2)
    return params


def _settings(case):
    """``SimulationSettings`` of a case (``run.settings`` table and ``run.output_interval``), or None."""
    from .simulate import SimulationSettings

    kw = dict(case.settings or {})
    if case.output_interval is not None:
        kw.setdefault("output_interval", case.output_interval)
    if not kw:
        return None
    try:
        return SimulationSettings(**kw)
    except TypeError as e:
        raise CliError(f"run.settings: {e}") from None


# ------------------------------------------------------------------------------------------
# run
# ------------------------------------------------------------------------------------------
def _orbit_figure(result, window):
    import numpy as np

    from . import plots

    fig = plots.plot_orbit(window, title="Cage-centre orbit (analysis window)")
    ax = fig.axes[0]
    gc = result.meta.get("guide_clearance")
    if gc and "ring_y" in window and window.t.size:
        yc, zc = float(np.mean(window["ring_y"])) * 1e3, float(np.mean(window["ring_z"])) * 1e3
        th = np.linspace(0.0, 2 * np.pi, 361)
        r = 0.5 * float(gc) * 1e3
        ax.plot(yc + r * np.cos(th), zc + r * np.sin(th), ls="-.", lw=0.8, color="C1",
                label="guide clearance/2 about the inner ring")
        ax.legend(fontsize=7, loc="upper right")
    return fig


def _cmd_run(args: argparse.Namespace) -> int:
    from . import plots
    from .stability import summarize
    from .studies import build_case

    params = _run_overrides(args)
    try:
        case = build_case(params)
        settings = _settings(case)
    except ValueError as e:
        raise CliError(str(e)) from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from .simulate import simulate

    t0 = time.perf_counter()
    result = simulate(case.spec, case.operating, case.duration, mode=case.mode, settings=settings,
                      progress=not args.no_progress)
    wall = time.perf_counter() - t0
    files = {"result": str(result.save(out / "result.npz"))}
    names = [n for n in RUN_CSV_SERIES if n in result]
    files["series_csv"] = str(result.to_csv(out / "series.csv", names=names))
    stability, stability_error, window = None, None, result
    try:
        stability = summarize(result)
        window = result.window(stability["t_start"], stability["t_end"])
    except ValueError as e:
        stability_error = str(e)
    if result.t.size >= 2:
        files["orbit"] = str(plots.save(_orbit_figure(result, window), out / "orbit.png"))
        files["displacement"] = str(plots.save(plots.plot_displacement(result), out / "displacement.png"))
    summary = {
        "command": "run",
        "status": result.status,
        "stability": stability,
        "stability_error": stability_error,
        "parameters": result.params,
        "overrides": params,
        "duration_s": case.duration,
        "simulated_s": float(result.t[-1]) if result.t.size else 0.0,
        "wall_time_s": wall,
        "wall_s_per_simulated_s": wall / case.duration,
        "meta": result.meta,
        "files": files,
    }
    _write_summary(out, summary)
    _print_run(summary, out)
    if result.status != "ok":
        print(f"bearing-sim run: the simulation stopped early: {result.status}", file=sys.stderr)
        return 1
    return 0


def _print_run(summary: dict, out: Path) -> None:
    s = summary["stability"] or {}
    print(f"status: {summary['status']}; simulated {summary['simulated_s']:.4g} s in "
          f"{summary['wall_time_s']:.1f} s wall")
    if s:
        def f(v, unit=""):
            return "-" if v is None else f"{v:.4g}{unit}"
        print(f"sigma_v = {f(s.get('sigma_v'))}, orbit: {s.get('orbit_class')}, max land force "
              f"{f(s.get('max_land_force'), ' N')}, max pocket force {f(s.get('max_pocket_force'), ' N')}, "
              f"cage slip {f(s.get('mean_cage_slip'))}")
    elif summary.get("stability_error"):
        print(f"no stability summary: {summary['stability_error']}")
    print(f"outputs in {out}/ (summary.json)")


# ------------------------------------------------------------------------------------------
# paper
# ------------------------------------------------------------------------------------------
def _cmd_paper(args: argparse.Namespace) -> int:
    from . import paper

    out = Path(args.out)
    try:
        summary = paper.run_paper(out, duration=args.duration, workers=args.workers, quick=args.quick,
                                  output_interval=args.output_interval, studies=args.study,
                                  progress=not args.no_progress)
    except ValueError as e:
        raise CliError(str(e)) from None
    _write_summary(out, summary)
    width = max(len(t["statement"]) for t in summary["trends"])
    for t in summary["trends"]:
        print(f"{t['statement']:<{width}}  {t['verdict']:<15} {t['evidence']}")
    print(f"{summary['points']} points ({summary['points_not_usable']} not usable) in "
          f"{summary['wall_time_s']:.0f} s; outputs in {out}/ (trends.md, trends.json, summary.json)")
    return 0


# ------------------------------------------------------------------------------------------
# traction
# ------------------------------------------------------------------------------------------
def _cmd_traction(args: argparse.Namespace) -> int:
    from . import traction

    try:
        if args.csv:
            if not Path(args.csv).is_file():
                raise CliError(f"--csv {args.csv!r}: file not found")
            report = traction.fit_report(curves=traction.read_ball_disc_csv(args.csv))
        else:
            report = traction.fit_report()
    except ValueError as e:
        raise CliError(str(e)) from None
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(f"Gupta traction law, Eq. (2) constants (X = X0 * Wbar^X1), source: {report['source']}")
        for name, value in report["eq2_constants"].items():
            print(f"  {name} = {value:+.6g}")
        print(f"wbar_scale_N = E* R^2 = {report['wbar_scale_N']:.6g} N  (Wbar = W / wbar_scale_N)")
        print("per-load error of the fitted law:")
        print(f"  {'load [N]':>9} {'Wbar':>11} {'max rel':>8} {'rms rel':>8} {'peak-norm':>9}")
        for r in report["per_load"]:
            print(f"  {r['load_N']:9.4g} {r['wbar']:11.4e} {100 * r['max_rel_error']:7.2f}% "
                  f"{100 * r['rms_rel_error']:7.2f}% {100 * r['peak_normalised_max_error']:8.2f}%")
        print(f"worst max relative error: {100 * report['worst_max_rel_error']:.2f} %")
        ex = report["extrapolation"]
        print(f"calibrated loads {ex['calibrated_load_N'][0]:g}-{ex['calibrated_load_N'][1]:g} N; outside: "
              f"{ex['rule']}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        _write_summary(out, {"command": "traction", "status": "ok", "csv": args.csv, "report": report})
    return 0


# ------------------------------------------------------------------------------------------
# plumbing
# ------------------------------------------------------------------------------------------
def _clean(o: Any) -> Any:
    import numpy as np

    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return _clean(o.tolist())
    if isinstance(o, Path):
        return str(o)
    return o


def _write_summary(out: Path, summary: dict) -> Path:
    from . import __version__

    p = out / "summary.json"
    data = {"bearing_model_version": __version__, **summary}
    tmp = p.with_name("summary.json.tmp")
    tmp.write_text(json.dumps(_clean(data), indent=1))
    os.replace(tmp, p)
    return p


def _float_arg(name: str, strict: bool):
    """argparse type: a finite number > 0 (``strict``) or >= 0, errors naming the flag."""
    bound = "> 0" if strict else ">= 0"

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r} is not a number") from None
        if not math.isfinite(v) or v < 0 or (strict and v == 0):
            raise argparse.ArgumentTypeError(f"{name} = {text!r}; allowed: a finite number {bound}")
        return v
    return conv


def _positive_float(name: str):
    return _float_arg(name, strict=True)


def _nonneg_float(name: str):
    return _float_arg(name, strict=False)


def _workers(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--workers = {text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"--workers = {v}; allowed: an integer >= 1")
    return v


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``bearing-sim``."""
    p = argparse.ArgumentParser(prog="bearing-sim", description="Dynamics and cage stability of the "
                                "MoS2-lubricated 7204AC angular contact ball bearing (SI units).")
    sub = p.add_subparsers(dest="command", required=True, metavar="{run,paper,traction,study,diagnose}")

    r = sub.add_parser("run", help="run one case (default: the paper's reference case)",
                       description="Run one case and write result.npz, series.csv, orbit.png, "
                       "displacement.png and summary.json. Defaults: 20,000 r/min, Fa 2000 N, Fr 800 N, 0.2 s.")
    r.add_argument("--out", default="out/run", help="output folder (default out/run)")
    r.add_argument("--params", metavar="FILE", help="parameter file (.toml or .json; nested tables of the "
                   "BearingSpec groups, optional [operating] and [run])")
    r.add_argument("--speed-rpm", type=_nonneg_float("--speed-rpm"), metavar="N",
                   help="shaft speed [r/min] (default 20000)")
    r.add_argument("--axial", type=_positive_float("--axial"), metavar="N", help="axial load Fa [N] (default 2000)")
    r.add_argument("--radial", type=_nonneg_float("--radial"), metavar="N", help="radial load Fr [N] (default 800)")
    r.add_argument("--duration", type=_positive_float("--duration"), metavar="S",
                   help="simulated time [s] (default 0.2)")
    r.add_argument("--mode", choices=("load", "displacement"), help="inner-ring coupling (default load)")
    r.add_argument("--set", action="append", metavar="group.name=value",
                   help="override any parameter (SI), e.g. --set cage.pocket_clearance=3e-4; repeatable")
    r.add_argument("--output-interval", type=_positive_float("--output-interval"), metavar="S",
                   help="spacing of the recorded outputs [s] (default 2e-5)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_run)

    pp = sub.add_parser("paper", help="reproduce the five Section 5 studies and the trend table",
                        description="Run the five Section 5 studies (20,000 r/min), write per study the orbit "
                        "grid (Figs. 12, 14, 16, 18, 20), the sigma_v / force figure (Figs. 13, 15, 17, 19, 21) "
                        "and table.csv, and trends.md / trends.json / summary.json.")
    pp.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    pp.add_argument("--duration", type=_positive_float("--duration"), metavar="S",
                    help="simulated time per point [s] (default 3; --quick: 0.01); the first 30 %% is "
                    "discarded as transient")
    pp.add_argument("--workers", type=_workers, default=2, metavar="N", help="worker processes (default 2)")
    pp.add_argument("--quick", action="store_true", help="smoke test: 3 values per study, very short runs")
    pp.add_argument("--output-interval", type=_positive_float("--output-interval"), metavar="S",
                    help="sampling of the stored series [s] (default 1e-4)")
    pp.add_argument("--study", action="append", metavar="KEY",
                    help="run only this study (repeatable): axial_load, radial_load, radial_clearance, "
                    "gap_ratio_pocket, gap_ratio_guide")
    pp.add_argument("--no-progress", action="store_true", help="no progress bars")
    pp.set_defaults(func=_cmd_paper)

    t = sub.add_parser("traction", help="fitted traction-law constants and per-load errors",
                       description="Print the Eq. (2) constants of the Gupta traction law fitted to Table 1 "
                       "(or to --csv FILE) and the per-load errors.")
    t.add_argument("--json", action="store_true", help="print traction.fit_report() as JSON")
    t.add_argument("--csv", metavar="FILE", help="fit a ball-disc CSV (columns load_N, sliding_speed_m_s, "
                   "traction_coefficient) instead of Table 1")
    t.add_argument("--out", metavar="DIR", help="also write DIR/summary.json")
    t.set_defaults(func=_cmd_traction)

    from .studies.command import add_arguments as _study_args, cli_study

    st = sub.add_parser("study", help="run or resume a parametric study (local pool or Dask)",
                        description="Run a study file (TOML): base case plus grid, list or Latin-hypercube "
                        "variations; every finished point is written as it completes; an interrupted study "
                        "resumes. --design answers the clearance x gap-ratio design question.")
    _study_args(st)
    st.set_defaults(func=cli_study)

    dg = sub.add_parser("diagnose", help="locate a simulation/recording mismatch and name the missing physics",
                        description="Read a recording folder (see the recording format), compare it with the "
                        "nominal model, locate the mismatch, and write report.md and verdict.json.")
    dg.add_argument("folder", help="recording folder (<run>.csv + <run>.json pairs)")
    dg.add_argument("--out", default="out/diagnosis", help="output folder (default out/diagnosis)")
    dg.add_argument("--no-progress", action="store_true", help="no progress output")
    dg.add_argument("--workers", type=int, default=None,
                    help="processes for the engine runs (default: one per core; the verdict does not depend on it)")
    dg.add_argument("--cache", default=None, metavar="DIR",
                    help="engine-run cache folder, shared by recording sets at the same operating points "
                         "(default: $BEARING_DIAGNOSIS_CACHE or ~/.cache/bearing_model/diagnosis)")
    dg.set_defaults(func=_cmd_diagnose)
    return p


def _cmd_diagnose(args: argparse.Namespace) -> int:
    try:
        from .diagnosis import diagnose
    except ImportError as e:  # pragma: no cover - the diagnosis package is optional at this stage
        raise CliError(f"the diagnosis package is not available: {e}") from None
    from .studies.runner import default_workers

    workers = default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise CliError(f"--workers: {workers} is not allowed; expected an integer >= 1")
    if args.cache is not None and Path(args.cache).exists() and not Path(args.cache).is_dir():
        raise CliError(f"--cache: {args.cache} is a file; expected a folder (created if missing)")
    verdict = diagnose(args.folder, args.out, progress=not args.no_progress, workers=workers, cache_dir=args.cache)
    print(json.dumps({k: verdict.get(k) for k in ("verdict", "effect")}, indent=1))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``bearing-sim``; returns the exit code (0 ok, 1 diverged, 2 bad input)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: --help (0) or a bad flag (2, message already printed)
        return int(e.code or 0) if not isinstance(e.code, str) else 2
    try:
        return int(args.func(args))
    except CliError as e:
        print(f"bearing-sim {args.command}: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:  # a parameter rejected deeper down: still the user's input
        print(f"bearing-sim {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"bearing-sim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
