"""A real bearing study through the local pool: the engine's point function, its outputs and
units, the stored Result, and agreement with the same point run in this process."""
from __future__ import annotations

import math

import numpy as np
import pytest

from bearing_model.studies import Grid, Study, run_study, run_point


def test_bearing_study_points_match_direct_runs(tmp_path):
    st = Study("bearing_smoke", base={"operating.shaft_speed_rpm": 20000.0, "operating.radial_load": 800.0},
               run={"duration": 0.01, "output_interval": 5e-5},
               variations=(Grid({"operating.axial_load": [500.0, 2000.0]}),))
    res = run_study(st, tmp_path / "b", workers=2, progress=False)
    assert res.statuses == {"p00000": "done", "p00001": "done"}, res.failed
    assert res.manifest["outputs"]["max_land_force"] == "N"
    assert res.manifest["outputs"]["mean_friction_torque"] == "N m"
    sig = res.column("sigma_v")
    assert np.all(np.isfinite(sig)) and np.all(sig > 0)
    assert res.column("result_status") == ["ok", "ok"]
    r = res.series("p00001")
    assert r.unit("cage_y") == "m" and r.t[-1] == pytest.approx(0.01, abs=1e-4)
    assert np.diff(r.t).mean() == pytest.approx(5e-5, rel=1e-3)  # run.output_interval reached the engine
    # the worker's answer is the one the engine gives for those parameters here
    direct, direct_result = run_point(st.points()[1].params)
    rec = res.store.read_point("p00001")
    assert rec["worker"]["numba_threads"] == 1 and rec["worker"]["warm_calls"] == 1  # no oversubscription, one warm-up
    got = rec["summary"]
    for k in ("sigma_v", "max_pocket_force", "max_land_force", "mean_cage_slip", "mean_friction_torque"):
        assert got[k] == pytest.approx(direct[k], rel=1e-9, abs=1e-12), k
    assert got["orbit_class"] == direct["orbit_class"]
    assert direct_result.series["cage_y"].shape == r.series["cage_y"].shape
    # every override reached the engine (the Result records what it ran)
    for pid, fa in (("p00000", 500.0), ("p00001", 2000.0)):
        p = res.series(pid).params
        assert p["operating"]["axial_load"] == fa and p["operating"]["radial_load"] == 800.0
        assert p["operating"]["shaft_speed"] == pytest.approx(20000.0 * 2.0 * math.pi / 60.0)
        assert p["settings"]["output_interval"] == 5e-5
