"""Running a study: local process pool by default, Dask distributed on request.

:func:`run_study` validates every point, opens (or resumes) the study folder, submits the
missing points to an executor and writes each point as it completes (:mod:`.store`).

Executors:

:class:`LocalPool`
    ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method, one worker per
    core by default. The thread variables (``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS``,
    ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` = 1) are in the environment the workers are
    spawned with and are set again by the initializer, which also warms the model's compiled
    kernels once per worker.
:class:`DaskRunner`
    ``dask.distributed.Client(address)`` (or a given ``Client``). A worker plugin limits the
    threads and warms the kernels once on every worker, including workers that join later.
    Results travel back to the driver, which alone writes the study folder: the workers need
    the package installed but no shared file system.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import math
import multiprocessing as mp
import os
import time
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

from . import _worker
from .definition import Study, load_study, params_hash
from .models import resolve_model
from .store import StudyStore, _now

__all__ = ["LocalPool", "DaskRunner", "run_study", "run_study_file", "StudyResult", "default_workers"]


def default_workers() -> int:
    """Cores this process may use (``sched_getaffinity``), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def _thread_env() -> Iterator[None]:
    """Temporarily put the one-thread variables in this process's environment (inherited by spawn)."""
    old = {k: os.environ.get(k) for k in _worker.THREAD_ENV}
    os.environ.update(_worker.THREAD_ENV)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class LocalPool:
    """Process pool on this machine.

    Args:
        workers: number of worker processes (default: one per core, :func:`default_workers`).
        model: point model warmed by the initializer (others warm lazily on first use).
        start_method: multiprocessing start method (``"spawn"``: a clean interpreter per
            worker, so the thread limits apply before numba and BLAS load).
    """

    kind = "local"

    def __init__(self, workers: int | None = None, model: str = "bearing", start_method: str = "spawn"):
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise ValueError(f"workers = {workers!r}; allowed: an integer >= 1 (or None = one per core)")
        self.workers = workers or default_workers()
        self.model = model
        self.start_method = start_method
        self._pool: cf.ProcessPoolExecutor | None = None
        self._env = None

    def __enter__(self) -> "LocalPool":
        self._env = _thread_env()
        self._env.__enter__()
        self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context(self.start_method),
                                            initializer=_worker.initialize, initargs=(self.model,))
        return self

    def __exit__(self, *exc) -> None:
        self.close(cancel=exc[0] is not None)

    def close(self, cancel: bool = False) -> None:
        """Shut the pool down (``cancel``: drop queued points)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=cancel)
            self._pool = None
        if self._env is not None:
            self._env.__exit__(None, None, None)
            self._env = None

    def restart(self) -> None:
        """Replace a pool whose worker died (BrokenProcessPool) by a fresh one."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context(self.start_method),
                                            initializer=_worker.initialize, initargs=(self.model,))

    def start(self) -> float:
        """Start every worker and wait until each has warmed; return the time taken [s]."""
        t0 = time.perf_counter()
        futs = [self._pool.submit(time.sleep, 0.05) for _ in range(self.workers)]
        cf.wait(futs)
        return time.perf_counter() - t0

    def submit(self, model: str, point_id: str, params: Mapping[str, Any]):
        """Submit one point; returns a future of :func:`._worker.run_task`'s dict."""
        return self._pool.submit(_worker.run_task, model, point_id, dict(params))

    @staticmethod
    def as_completed(futures) -> Iterator:
        """Futures in completion order."""
        return cf.as_completed(futures)

    def describe(self) -> dict[str, Any]:
        """Executor description for the manifest."""
        return {"kind": self.kind, "workers": self.workers, "start_method": self.start_method}


class DaskRunner:
    """Points on a Dask distributed cluster.

    Args:
        scheduler: scheduler address (``"tcp://host:8786"``) or an existing
            ``dask.distributed.Client`` (not closed here).
        model: point model warmed on every worker by a worker plugin.
    """

    kind = "dask"

    def __init__(self, scheduler: Any, model: str = "bearing"):
        if not isinstance(scheduler, str) and not hasattr(scheduler, "submit"):
            raise ValueError(f"scheduler = {scheduler!r}; allowed: an address 'tcp://host:port' or a "
                             "dask.distributed.Client")
        self.scheduler = scheduler
        self.model = model
        self.client = None
        self._own = False

    def __enter__(self) -> "DaskRunner":
        try:
            from dask.distributed import Client
        except ImportError as e:  # pragma: no cover - dask is an optional dependency
            raise ValueError("a scheduler address needs dask and distributed: pip install 'bearing-model[dask]'") from e
        from ._dask import register_worker_setup

        if isinstance(self.scheduler, str):
            try:
                self.client = Client(self.scheduler, set_as_default=False)
            except (OSError, TimeoutError) as e:
                raise ValueError(f"scheduler = {self.scheduler!r}: cannot connect to a Dask scheduler there "
                                 f"({type(e).__name__}: {e})") from None
            self._own = True
        else:
            self.client = self.scheduler
        register_worker_setup(self.client, self.model)
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self, cancel: bool = False) -> None:
        """Close the client if this runner opened it."""
        if self.client is not None and self._own:
            self.client.close()
        self.client = None

    @property
    def workers(self) -> int:
        """Total worker threads on the cluster now."""
        info = self.client.scheduler_info()
        return sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())

    def restart(self) -> None:
        """Nothing to do: the Dask scheduler replaces lost workers itself."""

    def start(self) -> float:
        """Wait until the plugin has warmed every current worker; return the time taken [s]."""
        t0 = time.perf_counter()
        self.client.run(_worker.initialize, self.model)
        return time.perf_counter() - t0

    def submit(self, model: str, point_id: str, params: Mapping[str, Any]):
        """Submit one point (``pure=False``: a rerun is a new task)."""
        key = f"point-{point_id}-{params_hash(params)}-{time.time_ns()}"
        return self.client.submit(_worker.run_task, model, point_id, dict(params), key=key, pure=False)

    def as_completed(self, futures) -> Iterator:
        """Futures in completion order."""
        from dask.distributed import as_completed

        with self.client.as_current():  # the client was not made the process default
            yield from as_completed(futures)

    def describe(self) -> dict[str, Any]:
        """Executor description for the manifest."""
        addr = self.scheduler if isinstance(self.scheduler, str) else getattr(self.client.scheduler, "address", "")
        return {"kind": self.kind, "scheduler": addr, "workers": self.workers}


def _study_hash(model_name: str, points) -> str:
    return params_hash({"model": model_name, "points": [p.hash for p in points]})


class StudyResult:
    """The outcome of a study folder: table, units, per-point series and figures.

    Attributes:
        out_dir: the study folder.
        manifest: the parsed ``manifest.json``.
        ran: point ids evaluated by the call that produced this object (empty after
            :meth:`load`).
    """

    def __init__(self, out_dir: str | Path, ran: Sequence[str] = ()):
        self.out_dir = Path(out_dir)
        self.store = StudyStore(self.out_dir)
        if not self.store.exists():
            raise ValueError(f"{self.out_dir} holds no study (no manifest.json)")
        self.manifest = self.store.read_manifest()
        self.ran = list(ran)
        self._rows: list[dict[str, Any]] | None = None

    @classmethod
    def load(cls, out_dir: str | Path) -> "StudyResult":
        """Open a study folder written by :func:`run_study`."""
        return cls(out_dir)

    @property
    def study(self) -> Study:
        """The study definition stored in the manifest."""
        return Study.from_dict(self.manifest["study"])

    @property
    def statuses(self) -> dict[str, str]:
        """Point id -> status."""
        return {pid: e["status"] for pid, e in self.manifest["points"].items()}

    @property
    def failed(self) -> dict[str, str]:
        """Point id -> error text of the failed points."""
        return {pid: e["error"] for pid, e in self.manifest["points"].items() if e["status"] == "failed"}

    @property
    def varied(self) -> list[str]:
        """Varied parameter paths (table columns)."""
        out: list[str] = []
        for e in self.manifest["points"].values():
            out += [p for p in e["varied"] if p not in out]
        return out

    @property
    def outputs(self) -> list[str]:
        """Output names kept in the table."""
        return list(self.manifest["outputs"])

    @property
    def units(self) -> dict[str, str]:
        """Unit of every parameter and output column."""
        u = dict(self.manifest.get("parameter_units", {}))
        u.update(self.manifest["outputs"])
        return u

    @property
    def csv_path(self) -> Path:
        """``summary.csv``."""
        return self.out_dir / "summary.csv"

    def rows(self) -> list[dict[str, Any]]:
        """One dict per point: id, status, all params, the kept outputs (None if not done).

        Read once from the point folders (a snapshot; :meth:`load` again to see later points).
        """
        if self._rows is not None:
            return [dict(r) for r in self._rows]
        rows = []
        for pid, e in self.manifest["points"].items():
            row = {"id": pid, "status": e["status"], **e["params"]}
            rec = self.store.read_point(pid) if e["status"] == "done" else None
            s = (rec or {}).get("summary") or {}
            for o in self.outputs:
                row[o] = s.get(o)
            row["elapsed"] = e.get("elapsed")
            rows.append(row)
        self._rows = rows
        return [dict(r) for r in rows]

    def column(self, name: str, status: str | None = "done"):
        """Values of a parameter or output over the points (``status`` None: all points).

        Numbers come back as a float array (NaN where missing); text as a list.
        """
        import numpy as np

        rows = [r for r in self.rows() if status is None or r["status"] == status]
        vals = [r.get(name) for r in rows]
        if name not in self.outputs and all(name not in r for r in rows):
            raise ValueError(f"unknown column {name!r}; parameters {self.varied}, outputs {self.outputs}")
        if all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in vals):
            return np.array([math.nan if v is None else float(v) for v in vals])
        return vals

    def series(self, point_id: str):
        """The :class:`~bearing_model.results.Result` of one point (its time series, with units)."""
        from ..results import Result

        if point_id not in self.manifest["points"]:
            raise ValueError(f"unknown point {point_id!r}; points {list(self.manifest['points'])[:5]}...")
        rec = self.store.read_point(point_id)
        if rec is None or not rec.get("result_file"):
            raise ValueError(f"point {point_id} has no stored series (status "
                             f"{self.manifest['points'][point_id]['status']!r}, run.save_series may be false)")
        return Result.load(self.store.point_dir(point_id) / rec["result_file"])

    def plot(self, output: str, parameter: str, by: str | None = None, path: str | Path | None = None):
        """Figure of ``output`` against ``parameter`` (one line per value of ``by``); see :mod:`.figures`."""
        from .figures import plot_output

        return plot_output(self, output, parameter, by=by, path=path)

    def __repr__(self) -> str:
        st = self.statuses
        counts = {s: sum(v == s for v in st.values()) for s in ("done", "failed", "pending", "running")}
        return f"StudyResult({str(self.out_dir)!r}, {counts})"


def _make_runner(scheduler, workers, model_name):
    if scheduler is not None:
        if workers is not None:
            raise ValueError("workers is for the local pool; a Dask cluster has its own workers (give one of "
                             "scheduler or workers)")
        return DaskRunner(scheduler, model=model_name)
    return LocalPool(workers, model=model_name)


def run_study(study: "Study | str | Path | Mapping", out_dir: str | Path, scheduler: Any = None,
              workers: int | None = None, resume: bool = True, retry_failed: bool = False,
              progress: bool = True, runner: "LocalPool | DaskRunner | None" = None) -> StudyResult:
    """Run (or resume) a study; return its :class:`StudyResult`.

    Args:
        study: a :class:`Study`, a study-file path or its nested dict.
        out_dir: study folder (created; see :mod:`.store` for the layout).
        scheduler: Dask scheduler address or Client; None runs a local process pool.
        workers: local pool size (default one per core).
        resume: continue a study already in ``out_dir`` (only missing points run). With
            False an existing study there is an error (nothing is overwritten).
        retry_failed: on resume, run the points that failed before again too.
        progress: tqdm progress bar with the time left.
        runner: an open :class:`LocalPool`/:class:`DaskRunner` to use (not closed here).

    Raises ``ValueError`` before anything runs if the study is invalid, or if ``out_dir``
    holds a different study.
    """
    study = load_study(study)
    model = resolve_model(study.model)
    points = study.validate(model)
    model_name = study.model
    outputs = list(study.outputs if study.outputs is not None
                   else (getattr(model, "default_outputs", None) or model.outputs))
    out_units = {o: model.outputs.get(o, "") for o in outputs}
    par_units = {p: model.unit(p) for p in points[0].params} if points else {}
    for pt in points:
        for p in pt.params:
            par_units.setdefault(p, model.unit(p))
    store = StudyStore(out_dir)
    shash = _study_hash(model_name, points)
    if store.exists():
        if not resume:
            raise ValueError(f"{store.root} already holds a study; resume it (resume=True) or choose another out_dir")
        man = store.read_manifest()
        if man.get("study_hash") != shash:
            old = set(e["hash"] for e in man["points"].values())
            new = set(p.hash for p in points)
            raise ValueError(f"{store.root} holds a different study ({len(old - new)} point(s) not in this study, "
                             f"{len(new - old)} new); use another out_dir")
        man["outputs"] = out_units
        man["study"] = study.to_dict()
        for pt in points:
            e = man["points"][pt.id]
            if store.point_is_done(pt.id, pt.hash):
                if e["status"] != "done":  # finished before the manifest caught up
                    rec = store.read_point(pt.id)
                    e.update(status="done", elapsed=rec.get("elapsed"), worker=rec.get("worker"),
                             finished=rec.get("finished"), error=None, traceback=None)
            elif e["status"] == "done" or e["status"] == "running" or (e["status"] == "failed" and retry_failed):
                e["status"] = "pending"
    else:
        store.create(study.to_dict(), shash, points, out_units, par_units)
    man = store.manifest
    todo = [pt for pt in points if man["points"][pt.id]["status"] == "pending"]
    n_total = len(points)
    ran: list[str] = []
    run_log: dict[str, Any] = {"started": _now(), "points_to_run": len(todo)}
    man.setdefault("runs", []).append(run_log)
    store.write_manifest(force=True)
    if todo:
        own = runner is None
        runner = runner or _make_runner(scheduler, workers, model_name)
        if own:
            runner.__enter__()
        run_log["executor"] = runner.describe()
        bar = None
        futures: dict[Any, str] = {}
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=n_total, initial=n_total - len(todo), desc=study.name, unit="pt",
                       disable=not progress, dynamic_ncols=True)
            for pt in todo:
                fut = runner.submit(model_name, pt.id, pt.params)
                futures[fut] = pt.id
                store.set_status(pt.id, "running", started=_now(),
                                 attempts=man["points"][pt.id].get("attempts", 0) + 1)
            store.write_manifest(force=True)
            n_failed = 0

            def record(pid: str, rec: dict) -> None:
                nonlocal n_failed
                entry = man["points"][pid]
                if rec["status"] == "done":
                    summary = rec["summary"]
                    try:
                        store.write_done(pid, entry, summary, rec["result"], rec["elapsed"], rec["worker"])
                    except Exception as e:  # noqa: BLE001 - e.g. a Result that cannot be saved
                        import traceback as _tb

                        rec = {**rec, "status": "failed", "error": f"writing the point failed: {type(e).__name__}: {e}",
                               "traceback": _tb.format_exc()}
                if rec["status"] == "done":
                    store.set_status(pid, "done", elapsed=rec["elapsed"], worker=rec["worker"], finished=_now(),
                                     error=None, traceback=None)
                else:
                    n_failed += 1
                    store.write_failed(pid, rec["error"], rec.get("traceback"))
                    store.set_status(pid, "failed", elapsed=rec.get("elapsed"), worker=rec.get("worker"),
                                     finished=_now(), error=rec["error"], traceback=rec.get("traceback"))
                ran.append(pid)
                store.write_manifest()
                bar.update(1)
                if n_failed:
                    bar.set_postfix(failed=n_failed, refresh=False)

            def lost(e: BaseException) -> dict:
                return {"status": "failed", "error": f"{type(e).__name__}: {e} (the worker running this point "
                        "was lost)", "traceback": None, "elapsed": None, "worker": None}

            crashed: list[str] = []
            for fut in runner.as_completed(list(futures)):
                pid = futures.pop(fut)
                try:
                    rec = fut.result()
                except cf.BrokenExecutor:
                    # A worker process died (not a Python exception: a crash, os._exit, the OOM
                    # killer). Every point still queued on the pool fails with it, so none is
                    # blamed here: they are run again below, one at a time, on a fresh pool.
                    crashed.append(pid)
                    continue
                except Exception as e:  # noqa: BLE001 - a lost worker, a cancelled task
                    rec = lost(e)
                record(pid, rec)
            if crashed:
                run_log["worker_crashes_isolated"] = len(crashed)
                for pid in crashed:
                    runner.restart()
                    fut = runner.submit(model_name, pid, next(pt.params for pt in todo if pt.id == pid))
                    futures[fut] = pid
                    try:
                        rec = fut.result()
                    except cf.BrokenExecutor as e:
                        rec = {"status": "failed", "error": f"the worker process died while running this point "
                               f"alone ({type(e).__name__}: {e})", "traceback": None, "elapsed": None, "worker": None}
                    except Exception as e:  # noqa: BLE001
                        rec = lost(e)
                    futures.pop(fut, None)
                    record(pid, rec)
        except BaseException:
            # Stopped (Ctrl-C, a driver error): what is unfinished stays pending for a resume.
            for fut, pid in futures.items():
                with contextlib.suppress(Exception):
                    fut.cancel()
                if man["points"][pid]["status"] == "running":
                    store.set_status(pid, "pending")
            run_log["finished"] = _now()
            run_log["interrupted"] = True
            store.write_manifest(force=True)
            if own:
                runner.close(cancel=True)
            raise
        finally:
            if bar is not None:
                bar.close()
        if own:
            runner.close()
    run_log["finished"] = _now()
    run_log["points_run"] = len(ran)
    store.write_manifest(force=True)
    store.write_table(outputs, {**par_units, **out_units})
    return StudyResult(store.root, ran=ran)


def run_study_file(path: str | Path, out_dir: str | Path, scheduler: Any = None, workers: int | None = None,
                   resume: bool = True, retry_failed: bool = False, progress: bool = True) -> StudyResult:
    """Run the study in a TOML file (the CLI's ``bearing-sim study``); see :func:`run_study`."""
    return run_study(Study.from_toml(path), out_dir, scheduler=scheduler, workers=workers, resume=resume,
                     retry_failed=retry_failed, progress=progress)

