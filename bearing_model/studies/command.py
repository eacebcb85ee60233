"""The ``bearing-sim study`` subcommand: arguments and entry point, for :mod:`bearing_model.cli`.

Wiring (in the CLI's parser setup)::

    from bearing_model.studies.command import add_arguments, cli_study
    p = subparsers.add_parser("study", help="run or resume a parametric study")
    add_arguments(p)
    p.set_defaults(func=cli_study)

Usage::

    bearing-sim study examples/studies/paper_5_2_axial_load.toml out/5_2
    bearing-sim study study.toml out --scheduler tcp://host:8786
    bearing-sim study examples/studies/design_envelope.toml out/design --design
    bearing-sim study study.toml out --plot sigma_v:operating.axial_load[:operating.radial_load]

Exit status: 0 when every point is done, 1 when some failed (their errors are in the
manifest and ``points/<id>/error.txt``), 2 for an invalid study or arguments, 130 when
interrupted (Ctrl-C; the same command resumes).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_arguments", "cli_study"]


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the study subcommand's arguments to ``p``."""
    p.add_argument("study_file", help="study definition (TOML)")
    p.add_argument("out_dir", help="study folder (created; an existing one is resumed)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:port); default: local pool")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    p.add_argument("--no-resume", action="store_true", help="refuse to continue a study already in out_dir")
    p.add_argument("--retry-failed", action="store_true", help="on resume, run failed points again")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--design", action="store_true",
                   help="answer the design question: rank radial clearance x gap ratio over the load envelope")
    p.add_argument("--criterion", choices=("worst", "mean"), default="worst",
                   help="design ranking over the envelope: worst-case (default) or mean sigma_v")
    p.add_argument("--plot", action="append", default=[], metavar="OUTPUT:PARAM[:BY]",
                   help="write <out_dir>/<OUTPUT>_vs_<PARAM>.png (repeatable)")
    return p


def cli_study(ns: argparse.Namespace) -> int:
    """Run the subcommand from parsed arguments; return the exit status."""
    from .design import design_question
    from .runner import run_study_file

    try:
        if ns.design:
            ans = design_question(ns.out_dir, ns.study_file, criterion=ns.criterion, scheduler=ns.scheduler,
                                  workers=ns.workers, resume=not ns.no_resume, progress=not ns.no_progress)
            res = ans.result
            print(ans)
            print(f"design plane: {ans.figure}  table: {ans.table}")
        else:
            res = run_study_file(ns.study_file, ns.out_dir, scheduler=ns.scheduler, workers=ns.workers,
                                 resume=not ns.no_resume, retry_failed=ns.retry_failed,
                                 progress=not ns.no_progress)
        for spec in ns.plot:
            parts = spec.split(":")
            if len(parts) not in (2, 3):
                raise ValueError(f"--plot {spec!r}; allowed OUTPUT:PARAM or OUTPUT:PARAM:BY")
            path = Path(ns.out_dir) / f"{parts[0]}_vs_{parts[1]}.png"
            res.plot(parts[0], parts[1], by=parts[2] if len(parts) == 3 else None, path=path)
            print(f"figure: {path}")
    except ValueError as e:
        print(f"bearing-sim study: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"bearing-sim study: interrupted; finished points are kept in {ns.out_dir}; "
              "run the same command again to resume", file=sys.stderr)
        return 130
    st = res.statuses
    n_done = sum(v == "done" for v in st.values())
    print(f"{n_done}/{len(st)} points done ({len(res.ran)} run now); table: {res.csv_path}")
    for pid, err in res.failed.items():
        print(f"  {pid} failed: {(err or '').splitlines()[0]}")
    return 0 if n_done == len(st) else 1


def main(argv=None) -> int:
    """Stand-alone entry (``python -m bearing_model.studies.command ...``)."""
    p = add_arguments(argparse.ArgumentParser(prog="bearing-sim study", description="run or resume a study"))
    return cli_study(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
