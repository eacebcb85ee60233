"""Tests of bearing_model.studies: definition and validation, local pool and Dask execution,
manifest and resume, failing points, table, series, figures and the design question.

The point model is the closed-form ``surrogate`` (same parameter paths and validation as the
bearing, a numba warm-up, tunable CPU cost), so the machinery is tested in seconds; a real
bearing study is in test_studies_bearing.py.
"""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from bearing_model.studies import (Grid, LatinHypercube, Study, StudyResult, Zipped, analyse_design, build_case,
                                   design_question, design_study, run_study, run_study_file)
from bearing_model.studies.models import OUTPUT_UNITS, SurrogatePointModel

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "studies"


@pytest.fixture(scope="module")
def pool():
    """One 2-worker pool shared by the tests that are not about the pool itself (spawns cost ~1 s)."""
    from bearing_model.studies import LocalPool

    with LocalPool(2, model="surrogate") as p:
        yield p


def surrogate_study(name="s", variations=None, base=None, **kw):
    return Study(name=name, model="surrogate", base=base or {}, run={"duration": 0.1},
                 variations=variations if variations is not None else
                 (Grid({"operating.axial_load": [100.0, 400.0]}),
                  Zipped({"operating.radial_load": [0.0, 800.0], "cage.gap_ratio": [0.2, 0.6]})), **kw)


# ----------------------------------------------------------------------------- definition
def test_toml_grid_list_lhs_expand_to_the_cartesian_product_of_blocks(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent("""
        [study]
        name = "t"
        model = "surrogate"
        [run]
        duration = 0.05
        [base]
        operating.shaft_speed_rpm = 10000.0
        [[vary]]
        kind = "grid"
        "operating.axial_load" = [100.0, 200.0, 300.0]
        "geometry.radial_clearance" = {start = 0.03e-3, stop = 0.09e-3, num = 3}
        [[vary]]
        kind = "list"
        "operating.radial_load" = [0.0, 500.0]
        "cage.land_friction" = [0.1, 0.2]
        [[vary]]
        kind = "lhs"
        samples = 4
        seed = 7
        log = ["cage.land_damping"]
        [vary.ranges]
        "cage.imbalance" = [0.0, 1e-5]
        "cage.land_damping" = [0.1, 10.0]
        """))
    st = Study.from_toml(f)
    pts = st.validate()
    assert len(pts) == 3 * 3 * 2 * 4
    assert pts[0].params["operating.shaft_speed_rpm"] == 10000.0  # nested TOML keys flattened
    assert pts[0].params["run.duration"] == 0.05
    assert sorted({p.params["geometry.radial_clearance"] for p in pts}) == pytest.approx([0.03e-3, 0.06e-3, 0.09e-3])
    pairs = {(p.params["operating.radial_load"], p.params["cage.land_friction"]) for p in pts}
    assert pairs == {(0.0, 0.1), (500.0, 0.2)}  # zipped, not crossed
    assert pts[0].varied == ("operating.axial_load", "geometry.radial_clearance", "operating.radial_load",
                             "cage.land_friction", "cage.imbalance", "cage.land_damping")
    # the same study again gives the same points (seeded LHS) and the same hashes
    assert [p.hash for p in Study.from_toml(f).points()] == [p.hash for p in pts]
    # round trip through the dict form
    assert [p.hash for p in Study.from_dict(st.to_dict()).points()] == [p.hash for p in pts]


def test_latin_hypercube_is_seeded_stratified_and_in_bounds():
    lhs = LatinHypercube({"a": [2.0, 4.0], "b": [1e-3, 1e1]}, samples=10, seed=3, log=("b",))
    rows = lhs.rows()
    a = np.array([r["a"] for r in rows])
    b = np.array([r["b"] for r in rows])
    assert np.all((a >= 2.0) & (a <= 4.0)) and np.all((b >= 1e-3) & (b <= 1e1))
    # one sample in each of the 10 strata, per dimension (log-strata for b)
    assert sorted(np.floor((a - 2.0) / 0.2).astype(int)) == list(range(10))
    assert sorted(np.floor((np.log10(b) + 3.0) / 0.4).astype(int)) == list(range(10))
    assert rows == LatinHypercube({"a": [2.0, 4.0], "b": [1e-3, 1e1]}, samples=10, seed=3, log=("b",)).rows()
    assert rows != LatinHypercube({"a": [2.0, 4.0], "b": [1e-3, 1e1]}, samples=10, seed=4, log=("b",)).rows()


@pytest.mark.parametrize("study, message", [
    (Study("e", variations=(Grid({"cage.pocket_clearence": [1e-4]}),)), "vary[0].cage.pocket_clearence: unknown parameter"),
    (Study("e", base={"operating.speed": 1.0}), "base.operating.speed: unknown parameter"),
    (Study("e", run={"durration": 1.0}), "run.durration: unknown run setting"),
    (Study("e", variations=(Grid({"operating.axial_load": []}),)), "vary[0].operating.axial_load is an empty list"),
    (Study("e", variations=(Grid({}),)), "vary[0] has no parameters"),
    (Study("e", variations=(Zipped({"operating.axial_load": [1.0, 2.0], "operating.radial_load": [0.0]}),)),
     "vary[0]: list variations need equal lengths; got operating.axial_load has 2, operating.radial_load has 1"),
    (Study("e", variations=(Grid({"operating.axial_load": [100.0, -5.0]}),)),
     "point p00001 (operating.axial_load=-5.0): operating.axial_load = -5 N"),
    (Study("e", variations=(Grid({"cage.pocket_clearance": [2.4e-4, 5e-3]}),)),
     "point p00001 (cage.pocket_clearance=0.005): cage.pocket_clearance = 0.005 m"),
    (Study("e", base={"cage.gap_ratio_holds": "pocket_clearance"}, variations=(Grid({"cage.gap_ratio": [0.2]}),)),
     "point p00000 (cage.gap_ratio=0.2): cage.guide_clearance = 0.0012 m"),
    (Study("e", run={"duration": 0.0}), "point p00000 (base case): run.duration = 0 s is out of range"),
    (Study("e", base={"traction.extrapolation": "linear"}), "traction.extrapolation = 'linear'"),
    (Study("e", outputs=("sigma_v", "sigma_w")), "study.outputs: unknown output 'sigma_w'"),
    (Study("e f"), "study.name = 'e f'"),
    (Study("e", variations=(Grid({"operating.axial_load": [1.0]}), Grid({"operating.axial_load": [2.0]}))),
     "vary[1].operating.axial_load: parameter already varied"),
    (Study("e", variations=(LatinHypercube({"cage.imbalance": [1e-5, 0.0]}, samples=3),)),
     "vary[0].ranges.cage.imbalance = [1e-05, 0.0]; allowed: lo < hi"),
    (Study("e", model="nosuchmodel"), "study.model = 'nosuchmodel'"),
])
def test_invalid_studies_are_rejected_naming_the_entry(study, message):
    with pytest.raises(ValueError) as e:
        study.validate()
    assert message in str(e.value)


@pytest.mark.parametrize("text, message", [
    ('[study]\nname="x"\n[[vary]]\nkind="cube"\n"operating.axial_load"=[1.0]', "vary[0].kind = 'cube'"),
    ('[study]\nname="x"\n[bass]\n"operating.axial_load"=1.0', "unknown top-level table(s) ['bass']"),
    ('[study]\nname="x"\n[[vary]]\nkind="lhs"\nsamples=3\n"cage.imbalance"=[0.0,1e-5]', "vary[0]: unknown key(s) ['cage.imbalance'] in an lhs block"),
    ('[study]\n[[vary]]\nkind="grid"', "[study] needs a 'name'"),
    ('[study]\nname="x"\n[[vary]]\nkind="grid"\n"operating.axial_load"={start=1.0, stop=2.0}', "missing ['num']"),
    ('[study\nname="x"', "not valid TOML"),
])
def test_invalid_study_files_are_rejected_naming_the_entry(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ValueError) as e:
        Study.from_toml(f).validate()
    assert message in str(e.value)


def test_an_invalid_study_runs_nothing_and_writes_nothing(tmp_path):
    st = surrogate_study(variations=(Grid({"operating.axial_load": [100.0, 30000.0]}),))
    with pytest.raises(ValueError, match=r"point p00001 \(operating.axial_load=30000.0\)"):
        run_study(st, tmp_path / "out", workers=1, progress=False)
    assert not (tmp_path / "out").exists()


def test_build_case_applies_derived_paths():
    c = build_case({"operating.shaft_speed_rpm": 6000.0, "cage.gap_ratio": 0.5, "cage.guide_clearance": 0.5e-3,
                    "run.duration": 0.05, "run.output_interval": 1e-4, "materials.cage.density": 1100.0})
    assert c.operating.shaft_speed == pytest.approx(6000.0 * 2 * np.pi / 60)
    assert c.spec.cage.pocket_clearance == pytest.approx(0.25e-3)  # ratio x held guide gap
    assert c.spec.cage.guide_clearance == 0.5e-3
    assert c.spec.materials.cage.density == 1100.0
    assert (c.duration, c.output_interval) == (0.05, 1e-4)
    c = build_case({"cage.gap_ratio": 0.5, "cage.gap_ratio_holds": "pocket_clearance"})
    assert c.spec.cage.guide_clearance == pytest.approx(0.24e-3 / 0.5)
    with pytest.raises(ValueError, match="do not give both"):
        build_case({"cage.gap_ratio": 0.5, "cage.pocket_clearance": 0.2e-3})


def test_output_units_follow_stability_summary_fields():
    from bearing_model.stability import SUMMARY_FIELDS

    expected = {("result_status" if k == "status" else k): u for k, (u, _) in SUMMARY_FIELDS.items()
                if k != "orbit_features"}
    assert OUTPUT_UNITS == expected


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_example_study_files_validate(path):
    pts = Study.from_toml(path).validate()
    assert len(pts) >= 6


# ----------------------------------------------------------------------------- local pool
def test_local_pool_runs_every_point_once_with_one_thread_and_one_warmup_per_worker(tmp_path):
    st = surrogate_study(base={"surrogate.cost": 0.15})
    env_before = {k: os.environ.get(k) for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS")}
    res = run_study(st, tmp_path / "out", workers=2, progress=False)
    assert {k: os.environ.get(k) for k in env_before} == env_before  # the driver's environment is restored
    assert set(res.statuses.values()) == {"done"} and len(res.ran) == 4
    pids = res.column("worker_pid")
    assert len(set(pids)) <= 2 and os.getpid() not in set(pids)
    assert np.all(res.column("worker_numba_threads") == 1)  # numba.get_num_threads() in the worker
    assert np.all(res.column("worker_warm_calls") == 1)     # kernels warmed once per process
    rec = res.store.read_point("p00000")
    assert rec["worker"]["env"]["OMP_NUM_THREADS"] == "1" and rec["worker"]["env"]["OPENBLAS_NUM_THREADS"] == "1"
    # each row holds its own point's answer (no mix-up between parameters and outputs)
    model = SurrogatePointModel()
    for pt in st.points():
        want, _ = model.run(pt.params)
        got = res.store.read_point(pt.id)["summary"]
        assert got["sigma_v"] == pytest.approx(want["sigma_v"], rel=1e-12)
    # table: one row per point with the varied parameters, units in the sidecar
    with open(res.csv_path) as f:
        rows = list(csv.DictReader(f))
    assert [r["id"] for r in rows] == ["p00000", "p00001", "p00002", "p00003"]
    assert float(rows[3]["operating.axial_load"]) == 400.0 and float(rows[3]["cage.gap_ratio"]) == 0.6
    units = json.loads((tmp_path / "out" / "summary.units.json").read_text())
    assert units["operating.axial_load"] == "N" and units["max_land_force"] == "N"
    assert units["mean_friction_torque"] == "N m" and units["sigma_v"] == "-"
    # per-point time series with units
    r = res.series("p00001")
    assert r.unit("cage_y") == "m" and r.t.size == 200
    # manifest: parameters, versions, status
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert man["versions"]["numpy"] == np.__version__ and "python" in man["versions"]
    assert man["points"]["p00002"]["params"]["operating.axial_load"] == 400.0
    assert {e["status"] for e in man["points"].values()} == {"done"}


def test_a_failing_point_is_recorded_and_the_others_run(tmp_path, capsys, pool):
    st = surrogate_study(variations=(Zipped({"operating.axial_load": [100.0, 200.0, 300.0],
                                             "surrogate.fail": [False, True, False]}),))
    res = run_study(st, tmp_path / "out", runner=pool, progress=True)
    bar = capsys.readouterr().err
    assert "3/3 [" in bar and "failed=1" in bar and "pt/s]" in bar  # tqdm: count, elapsed<left, rate
    assert res.statuses == {"p00000": "done", "p00001": "failed", "p00002": "done"}
    man = res.manifest["points"]["p00001"]
    assert man["error"].startswith("RuntimeError: surrogate point asked to fail")
    assert "Traceback" in man["traceback"] and "raise RuntimeError" in man["traceback"]
    assert "RuntimeError" in (tmp_path / "out" / "points" / "p00001" / "error.txt").read_text()
    with open(res.csv_path) as f:
        rows = {r["id"]: r for r in csv.DictReader(f)}
    assert rows["p00001"]["status"] == "failed" and rows["p00001"]["sigma_v"] == ""
    assert rows["p00001"]["error"].startswith("RuntimeError")
    assert rows["p00002"]["sigma_v"] != ""
    # resume does not rerun a recorded failure unless asked
    again = run_study(st, tmp_path / "out", runner=pool, progress=False)
    assert again.ran == []
    retry = run_study(st, tmp_path / "out", runner=pool, progress=False, retry_failed=True)
    assert retry.ran == ["p00001"] and retry.statuses["p00001"] == "failed"
    assert retry.manifest["points"]["p00001"]["attempts"] == 2


def test_a_killed_study_resumes_and_runs_only_the_missing_points(tmp_path):
    out = tmp_path / "out"
    study_file = tmp_path / "s.toml"
    study_file.write_text(textwrap.dedent("""
        [study]
        name = "killme"
        model = "surrogate"
        [run]
        duration = 0.1
        [base]
        "surrogate.sleep" = 0.4
        [[vary]]
        kind = "grid"
        "operating.axial_load" = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0, 900.0, 1000.0]
        """))
    code = ("import sys; from bearing_model.studies import run_study_file\n"
            "if __name__ == '__main__':\n"
            f"    run_study_file({str(study_file)!r}, {str(out)!r}, workers=2, progress=False)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    points = out / "points"
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end and len(list(points.glob("*/summary.json"))) < 3:
        time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read().decode()
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, as a power cut would
    proc.wait()
    done_before = {p.parent.name: p.stat().st_mtime_ns for p in points.glob("*/summary.json")}
    assert 3 <= len(done_before) < 10
    man = json.loads((out / "manifest.json").read_text())
    assert {"running"} <= {e["status"] for e in man["points"].values()}  # caught mid-study
    res = run_study_file(study_file, out, workers=2, progress=False)
    all_ids = {f"p{i:05d}" for i in range(10)}
    assert set(res.ran) == all_ids - set(done_before)  # exactly the missing ones ran
    assert set(res.statuses.values()) == {"done"}
    for pid, mtime in done_before.items():  # finished points untouched
        assert (points / pid / "summary.json").stat().st_mtime_ns == mtime
    assert len(res.manifest["runs"]) == 2 and res.manifest["runs"][1]["points_to_run"] == 10 - len(done_before)


def test_a_different_study_or_resume_false_never_overwrites(tmp_path, pool):
    run_study(surrogate_study(), tmp_path / "o", runner=pool, progress=False)
    other = surrogate_study(variations=(Grid({"operating.axial_load": [150.0]}),))
    with pytest.raises(ValueError, match="holds a different study"):
        run_study(other, tmp_path / "o", runner=pool, progress=False)
    with pytest.raises(ValueError, match="already holds a study"):
        run_study(surrogate_study(), tmp_path / "o", runner=pool, progress=False, resume=False)
    assert StudyResult.load(tmp_path / "o").statuses == {f"p{i:05d}": "done" for i in range(4)}


def rosenbrock_point(params):
    """A plain point function (importable by workers as test_studies:rosenbrock_point)."""
    x, y = params["x"], params["y"]
    return {"f": (1 - x) ** 2 + 100 * (y - x * x) ** 2, "pid": os.getpid()}, None


def test_any_function_is_a_point_model(tmp_path):
    st = Study("fn", model=f"{__name__}:rosenbrock_point", outputs=("f",),
               variations=(Grid({"x": [0.0, 1.0], "y": [1.0]}),))
    res = run_study(st, tmp_path / "o", workers=2, progress=False)
    np.testing.assert_allclose(res.column("f"), [101.0, 0.0])
    assert os.getpid() not in {res.store.read_point(p)["summary"]["pid"] for p in res.statuses}
    with pytest.raises(ValueError, match="plain function; list the outputs"):
        st.with_changes(outputs=None).validate()


# ----------------------------------------------------------------------------- Dask
def test_dask_local_cluster_runs_the_study_like_the_local_pool(tmp_path, pool):
    import distributed  # the [dask] extra: CI must install it (no silent skip)
    st = surrogate_study(base={"surrogate.cost": 0.1})
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster:
        worker_pids = set()
        with distributed.Client(cluster) as client:
            worker_pids = set(client.run(os.getpid).values())
        res = run_study(st, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    assert set(res.statuses.values()) == {"done"}
    assert set(res.column("worker_pid")) <= worker_pids and len(worker_pids) == 2
    assert np.all(res.column("worker_numba_threads") == 1)
    assert np.all(res.column("worker_warm_calls") == 1)
    assert res.manifest["runs"][0]["executor"]["kind"] == "dask"
    local = run_study(st, tmp_path / "local", runner=pool, progress=False)
    np.testing.assert_allclose(res.column("sigma_v"), local.column("sigma_v"), rtol=1e-12)
    assert res.series("p00003").t.size == 200


def test_scheduler_and_workers_are_exclusive_and_a_dead_scheduler_is_named(tmp_path):
    import dask

    with pytest.raises(ValueError, match="give one of scheduler or workers"):
        run_study(surrogate_study(), tmp_path / "o", scheduler="tcp://127.0.0.1:1", workers=2, progress=False)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(ValueError, match="scheduler = 'tcp://127.0.0.1:1': cannot connect"):
            run_study(surrogate_study(), tmp_path / "o", scheduler="tcp://127.0.0.1:1", progress=False)
    man = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert {e["status"] for e in man["points"].values()} == {"pending"}  # resumable elsewhere


# ----------------------------------------------------------------------------- figures, design
def test_figures_of_any_output_against_any_parameter(tmp_path, pool):
    st = surrogate_study(variations=(Grid({"operating.axial_load": [100.0, 400.0, 1600.0],
                                           "operating.radial_load": [0.0, 1600.0]}),))
    res = run_study(st, tmp_path / "o", runner=pool, progress=False)
    fig = res.plot("sigma_v", "operating.axial_load", by="operating.radial_load", path=tmp_path / "a.png")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "operating.axial_load [N]" and len(ax.lines) == 2
    np.testing.assert_allclose(ax.lines[1].get_ydata(),
                               [r["sigma_v"] for r in res.rows() if r["operating.radial_load"] == 1600.0])
    fig = res.plot("orbit_class", "operating.radial_load", path=tmp_path / "b.png")  # text output
    assert {t.get_text() for t in fig.axes[0].get_yticklabels()} <= {"circle", "periodic", "chaotic"}
    assert (tmp_path / "a.png").stat().st_size > 5000 and (tmp_path / "b.png").stat().st_size > 5000
    with pytest.raises(ValueError, match="unknown output 'sigma'"):
        res.plot("sigma", "operating.axial_load")
    with pytest.raises(ValueError, match="unknown parameter 'operating.speed'"):
        res.plot("sigma_v", "operating.speed")


def test_design_question_finds_the_most_stable_cell_over_the_envelope(tmp_path, pool):
    # surrogate sigma_v is lowest at clearance 0.06 mm and ratio 0.2 for every load
    ans = design_question(tmp_path / "d", radial_clearances=[0.03e-3, 0.06e-3, 0.09e-3], gap_ratios=[0.2, 0.6, 1.2],
                          axial_loads=[1000.0, 3000.0], radial_loads=[0.0, 1600.0], model="surrogate",
                          duration=0.05, runner=pool, progress=False)
    assert ans.best == pytest.approx((0.06e-3, 0.2))
    assert ans.value.shape == (3, 3) and int(ans.n_envelope.min()) == 4
    res = StudyResult.load(tmp_path / "d")
    cell = [r["sigma_v"] for r in res.rows()
            if r["geometry.radial_clearance"] == 0.06e-3 and r["cage.gap_ratio"] == 0.2]
    assert len(cell) == 4 and ans.best_value == pytest.approx(max(cell))  # worst case over the envelope
    assert (tmp_path / "d" / "design_plane.png").stat().st_size > 5000
    js = json.loads((tmp_path / "d" / "design_answer.json").read_text())
    assert js["best"] == pytest.approx([0.06e-3, 0.2]) and js["criterion"] == "worst"
    mean = analyse_design(res, criterion="mean")
    assert mean.best_value == pytest.approx(np.mean(cell)) and mean.best_value < ans.best_value


def test_design_cells_with_a_failed_point_are_not_ranked(tmp_path, pool):
    # the otherwise best cell (0.06 mm, 0.2) fails: the answer moves to the next best, (0.06 mm, 0.6)
    st = Study("df", model="surrogate", run={"duration": 0.05}, variations=(
        Zipped({"geometry.radial_clearance": [0.06e-3, 0.06e-3, 0.09e-3, 0.09e-3],
                "cage.gap_ratio": [0.2, 0.6, 0.2, 0.6], "surrogate.fail": [True, False, False, False]}),
        Grid({"operating.axial_load": [1000.0, 2000.0], "operating.radial_load": [0.0, 800.0]}),
    ))
    res = run_study(st, tmp_path / "o", runner=pool, progress=False)
    assert len(res.failed) == 4
    ans = analyse_design(res, figure=tmp_path / "plane.png")
    assert ans.best == pytest.approx((0.06e-3, 0.6))
    i, j = list(ans.y).index(0.2), list(ans.x).index(0.06e-3)
    assert np.isnan(ans.value[i, j]) and ans.failed[i, j] == 4
    assert (tmp_path / "plane.png").exists()
    with pytest.raises(ValueError, match="design axis 'cage.guide_clearance' is not varied"):
        analyse_design(res, design=("geometry.radial_clearance", "cage.guide_clearance"))


def test_design_study_matches_the_example_file():
    file_pts = Study.from_toml(EXAMPLES / "design_envelope.toml").points()
    api_pts = design_study(run={"duration": 0.3, "output_interval": 1e-4, "save_series": True}).points()
    assert len(file_pts) == len(api_pts) == 216
    assert [p.params for p in file_pts] == [p.params for p in api_pts]


def test_study_command_exit_codes_and_figures(tmp_path, capsys):
    from bearing_model.studies.command import main

    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent("""
        [study]
        name = "cli"
        model = "surrogate"
        [run]
        duration = 0.05
        [[vary]]
        kind = "list"
        "operating.axial_load" = [100.0, 200.0, 400.0]
        "surrogate.fail" = [false, false, true]
        """))
    code = main([str(f), str(tmp_path / "o"), "--workers", "1", "--no-progress",
                 "--plot", "sigma_v:operating.axial_load"])
    out = capsys.readouterr().out
    assert code == 1 and "2/3 points done (3 run now)" in out and "p00002 failed: RuntimeError" in out
    assert (tmp_path / "o" / "sigma_v_vs_operating.axial_load.png").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\nname = "b"\n[[vary]]\nkind = "grid"\n"operating.axial_load" = [-1.0]\n')
    assert main([str(bad), str(tmp_path / "b"), "--no-progress"]) == 2
    assert "point p00000 (operating.axial_load=-1.0)" in capsys.readouterr().err


def test_a_worker_crash_fails_only_the_crashing_point(tmp_path, monkeypatch):
    """A point that kills its worker process (os._exit, as a segfault would) breaks the whole
    process pool; the runner must not blame the other queued points: it reruns them one at a
    time on a fresh pool, records only the crasher as failed, and finishes the rest."""
    from bearing_model.studies import Grid, Study, run_study

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.syspath_prepend(str(repo))
    monkeypatch.setenv("PYTHONPATH", str(repo) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    st = Study("crashy", model="tests.support.crashy:point", outputs=("y",),
               variations=(Grid({"x": [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]}),))
    res = run_study(st, tmp_path / "s", workers=2, progress=False)
    rows = {float(r["x"]): r for r in res.rows()}
    assert rows[2.0]["status"] == "failed"
    for x in (0.0, 1.0, 3.0, 4.0, 5.0):
        assert rows[x]["status"] == "done", rows[x]
        assert float(rows[x]["y"]) == pytest.approx(10.0 * x)
    man = json.loads((tmp_path / "s" / "manifest.json").read_text())
    failed = [p for p in man["points"].values() if p["status"] == "failed"]
    assert len(failed) == 1 and "died" in failed[0]["error"]
