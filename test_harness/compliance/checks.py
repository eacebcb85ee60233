"""Reusable compliance checks on any FMI 2.0 co-simulation FMU (used by the pytest suite).

Everything here talks to the FMU through fmpy only; nothing assumes this project's FMU
except where a check needs a value to set (it picks one from the model description).
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HOST = [sys.executable, "-m", "test_harness.compliance.host"]
REPO = Path(__file__).resolve().parents[2]


def fmpy_problems(path: str) -> list[str]:
    from fmpy.validation import validate_fmu

    return list(validate_fmu(path))


def toolbox_problems(path: str) -> list[str]:
    """Errors of FMU Manipulation Toolbox's ``fmutool -input X -check`` (empty: clean)."""
    r = subprocess.run([sys.executable, "-c", "from fmu_manipulation_toolbox.cli.fmutool import fmutool; fmutool()",
                        "-input", path, "-check"], capture_output=True, text=True, timeout=300)
    out = r.stdout + r.stderr
    bad = [line for line in out.splitlines() if line.split("|")[0].strip() in ("ERROR", "FATAL", "CRITICAL")]
    if r.returncode != 0 and not bad:
        bad = [f"exit code {r.returncode}: {out[-400:]}"]
    return bad


def real_outputs(model) -> list[str]:
    return [v.name for v in model.md.modelVariables if v.causality == "output" and v.type == "Real"]


def perturbed_value(var) -> float:
    """A legal value of a Real variable that differs from its start."""
    start = float(var.start) if var.start is not None else 0.0
    lo = float(var.min) if var.min is not None else -math.inf
    hi = float(var.max) if var.max is not None else math.inf
    span = (hi - lo) if math.isfinite(hi - lo) else max(1.0, abs(start))
    for cand in (start + 0.05 * span, start - 0.05 * span, 0.5 * (lo + hi) if math.isfinite(lo + hi) else start + 1):
        if lo <= cand <= hi and cand != start:
            return cand
    return start


def host_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    return env


def exit_codes(path: str, runs: int = 50, workers: int = 2, timeout: float = 300.0) -> list[int]:
    """Run the host ``runs`` times (half FMU2Slave, half simulate_fmu); return the exit codes."""
    def one(i: int) -> int:
        driver = "fmu2slave" if i % 2 == 0 else "simulate"
        r = subprocess.run(HOST + [path, "--driver", driver, "--steps", "3"], capture_output=True,
                           timeout=timeout, env=host_env(), cwd=str(REPO))
        return r.returncode

    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(one, range(runs)))


_BLOCK = re.compile(r"^==\d+== (Invalid (?:read|write|free)[^\n]*)\n((?:==\d+== {3,}[^\n]*\n)+)", re.M)


def valgrind_invalid_accesses(path: str, model_identifier: str, timeout: float = 900.0) -> tuple[int, list[str], str]:
    """Run the host once under valgrind; return (exit code, FMU-related invalid-access reports, log).

    The host instantiates and frees two instances (``--steps 0``): the exit path of the
    export library is the same as after a full run, without minutes of JIT under valgrind.

    A report counts when its stack names the FMU's library, ``finalizePythonInterpreter`` or
    pythonfmu; the dynamic loader's own false positives (``dl-load.c`` string reads) do not.
    """
    vg = shutil.which("valgrind")
    env = host_env()
    env["PYTHONMALLOC"] = "malloc"
    r = subprocess.run([vg, "--error-limit=no", "--num-callers=30"] + HOST + [path, "--steps", "0"],
                       capture_output=True, text=True, timeout=timeout, env=env, cwd=str(REPO))
    log = r.stderr
    hits = []
    for m in _BLOCK.finditer(log):
        stack = m.group(2)
        if model_identifier in stack or "finalizePythonInterpreter" in stack or "pythonfmu" in stack.lower():
            hits.append(m.group(1) + "\n" + stack)
    return r.returncode, hits, log
