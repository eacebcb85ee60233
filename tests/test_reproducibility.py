"""An engine run gives the same numbers whether its numba kernels were compiled in the running
process or loaded from numba's on-disk cache.

Two interpreters share an empty cache directory (NUMBA_CACHE_DIR): the first compiles the
kernels (and writes the cache), the second loads them. Both run the same 0.1 s simulation at
an operating point where the cage whirl is chaotic, so any difference in rounding grows into
a different trajectory; the channels must be bit-identical.

The kernels have no fast-math flags (bearing_model/kernels.py): with fused multiply-add
contraction ("contract") the two differed by up to 85 um in cage_y over this run on one
machine, and with reassociation ("reassoc") on an AVX-512 machine (LLVM transformed the code
differently when compiling for the running process and for the cache), so a diagnosis from an
empty engine-run cache could differ from a cached one.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

_RUN = """
import sys, numpy as np
from bearing_model.parameters import BearingSpec, OperatingPoint
from bearing_model.simulate import SimulationSettings, simulate
spec = BearingSpec().replace(**{"environment.drag_scale": 13.133333333333333,
                                "environment.temperature": 98.15})
r = simulate(spec, OperatingPoint.from_rpm(15000, 1000, 800), 0.1, mode="load",
             settings=SimulationSettings(output_interval=2e-5))
np.savez(sys.argv[1], t=r.t, cage_y=r.series["cage_y"], cage_z=r.series["cage_z"],
         cage_speed=r.series["cage_speed"], status=np.array(r.status))
"""


def _run(tmp_path, name):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    out = tmp_path / f"{name}.npz"
    subprocess.run([sys.executable, "-c", _RUN, str(out)], check=True, env=env, timeout=600)
    return np.load(out)


def test_compiled_and_cached_kernels_give_identical_runs(tmp_path):
    fresh = _run(tmp_path, "fresh")      # compiles every kernel, writes the cache
    assert any((tmp_path / "numba").rglob("*.nbi"))
    cached = _run(tmp_path, "cached")    # loads them
    assert str(fresh["status"]) == "ok"
    for ch in ("t", "cage_y", "cage_z", "cage_speed"):
        assert np.array_equal(fresh[ch], cached[ch]), ch
    # the run is one where rounding would show: the cage moves (not a resting state)
    assert np.ptp(fresh["cage_y"]) > 1e-6
