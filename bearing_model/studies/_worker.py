"""Worker-side code: thread limits, one warm-up per process, the point task.

Kept free of heavy imports at module level: a spawned worker imports this module to find
its initializer, and the thread-count environment variables must be set before numba or a
BLAS library is loaded in that process.
"""
from __future__ import annotations

import os
import socket
import time
import traceback
from typing import Any, Mapping

#: One thread per worker for every threaded library: the pool already uses all cores.
THREAD_ENV = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}

_WARMED: set[str] = set()
_WARM_CALLS = 0


def limit_threads() -> None:
    """Set the thread variables and, if numba is already loaded, its thread count (per thread)."""
    os.environ.update(THREAD_ENV)
    import sys

    nb = sys.modules.get("numba")
    if nb is not None:
        try:
            nb.set_num_threads(1)
        except Exception:  # noqa: BLE001 - a numba without a threading layer has nothing to limit
            pass


def numba_threads() -> int:
    """numba's thread count in this thread (0 when numba is not loaded)."""
    import sys

    nb = sys.modules.get("numba")
    if nb is None:
        return int(os.environ.get("NUMBA_NUM_THREADS", "0"))
    try:
        return int(nb.get_num_threads())
    except Exception:  # noqa: BLE001
        return int(os.environ.get("NUMBA_NUM_THREADS", "0"))


def warm_calls() -> int:
    """How many times this process warmed a model (1 when warmed once, as intended)."""
    return _WARM_CALLS


def initialize(model_name: str) -> None:
    """Process-pool / Dask-worker initializer: limit threads, warm the model once."""
    global _WARM_CALLS
    limit_threads()
    if model_name in _WARMED:
        return
    from .models import resolve_model

    model = resolve_model(model_name)
    model.warm()
    _WARMED.add(model_name)
    _WARM_CALLS += 1


def run_task(model_name: str, point_id: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """Evaluate one point; never raises for a point error (it is returned as ``failed``).

    Returns a dict: ``id``, ``status`` (``done``/``failed``), ``summary``, ``result``
    (a Result or None), ``error``, ``traceback``, ``elapsed`` [s], ``worker`` (host, pid, numba threads, warm-ups, thread variables).
    """
    limit_threads()
    if model_name not in _WARMED:  # a worker that joined without the initializer
        try:
            initialize(model_name)
        except Exception:  # noqa: BLE001 - reported with the point below
            pass
    t0 = time.perf_counter()
    c0 = time.thread_time()
    out: dict[str, Any] = {"id": point_id, "worker": {
        "host": socket.gethostname(), "pid": os.getpid(), "numba_threads": numba_threads(),
        "warm_calls": _WARM_CALLS, "env": {k: os.environ.get(k) for k in THREAD_ENV}}}
    try:
        from .models import resolve_model

        summary, result = resolve_model(model_name).run(dict(params))
        out.update(status="done", summary=dict(summary), result=result, error=None, traceback=None)
    except Exception as e:  # noqa: BLE001 - the study goes on; the error is recorded
        out.update(status="failed", summary=None, result=None, error=f"{type(e).__name__}: {e}",
                   traceback=traceback.format_exc())
    out["elapsed"] = time.perf_counter() - t0
    out["worker"]["cpu_time"] = time.thread_time() - c0  # CPU seconds of this point's thread
    return out
