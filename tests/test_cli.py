"""bearing-sim: run, its input errors, traction --json."""
from __future__ import annotations

import json

import numpy as np
import pytest

from bearing_model.cli import main, parse_set
from bearing_model.results import Result


def test_run_short_writes_everything(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "--duration", "0.003", "--out", str(out), "--no-progress", "--radial", "400",
                 "--set", "cage.pocket_clearance=3e-4"])
    assert code == 0
    for name in ("result.npz", "series.csv", "orbit.png", "displacement.png", "summary.json"):
        assert (out / name).is_file(), name
    assert (out / "orbit.png").stat().st_size > 5000 and (out / "displacement.png").stat().st_size > 5000
    s = json.loads((out / "summary.json").read_text())
    for key in ("command", "status", "stability", "parameters", "wall_time_s", "duration_s", "files", "meta"):
        assert key in s, key
    assert s["command"] == "run" and s["status"] == "ok" and s["wall_time_s"] > 0
    for key in ("sigma_v", "orbit_class", "max_land_force", "max_pocket_force", "mean_cage_slip"):
        assert key in s["stability"], key
    # the flags and --set reached the engine
    op = s["parameters"]["operating"]
    assert op["radial_load"] == 400.0 and op["axial_load"] == 2000.0
    assert op["shaft_speed"] == pytest.approx(20000 * 2 * np.pi / 60)
    assert s["parameters"]["spec"]["cage"]["pocket_clearance"] == 3e-4
    res = Result.load(out / "result.npz")
    assert res.t[-1] == pytest.approx(0.003) and res.ok
    header = (out / "series.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],cage_x [m],cage_y [m]") and "land_force [N]" in header
    assert "sigma_v" in capsys.readouterr().out


def test_bad_set_value_exits_2_naming_the_parameter(tmp_path, capsys):
    code = main(["run", "--duration", "0.003", "--out", str(tmp_path / "r"), "--no-progress",
                 "--set", "cage.pocket_clearance=-1"])
    assert code == 2
    err = capsys.readouterr().err
    assert "cage.pocket_clearance" in err and "-1" in err and "allowed range" in err
    assert "Traceback" not in err
    assert not (tmp_path / "r" / "result.npz").exists()


@pytest.mark.parametrize("args, words", [
    (["--set", "cage.no_such_field=1"], ["cage.no_such_field", "unknown"]),
    (["--set", "pocket_clearance"], ["--set", "group.name=value"]),
    (["--set", "traction.extrapolation=cubic"], ["traction.extrapolation", "'clamp' or 'power'"]),
    (["--axial", "-5"], ["--axial", "> 0"]),
    (["--params", "/no/such/file.toml"], ["--params", "not found"]),
])
def test_bad_inputs_exit_2(tmp_path, capsys, args, words):
    assert main(["run", "--out", str(tmp_path / "r"), "--no-progress", *args]) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err, (w, err)


def test_params_file_and_set_parsing(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text('[cage]\npocket_clearance = -2e-4\n[operating]\naxial_load = 1000.0\n')
    assert main(["run", "--params", str(f), "--out", str(tmp_path / "r"), "--no-progress"]) == 2
    assert "cage.pocket_clearance = -0.0002" in capsys.readouterr().err
    assert parse_set(["traction.extrapolation=clamp", "environment.thermal_contraction=false",
                      "operating.axial_load=1.5e3"]) == {
        "traction.extrapolation": "clamp", "environment.thermal_contraction": False,
        "operating.axial_load": 1500.0}


def test_traction_json(capsys):
    assert main(["traction", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert set(rep["eq2_constants"]) == {"A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1"}
    assert rep["wbar_scale_N"] > 0
    assert [r["load_N"] for r in rep["per_load"]] == [70.0, 140.0, 230.0, 390.0]
    for r in rep["per_load"]:
        assert 0 <= r["max_rel_error"] < 0.05
    from bearing_model import traction

    assert rep == json.loads(json.dumps(traction.fit_report()))


def test_traction_table_csv_and_out(tmp_path, capsys):
    csv = tmp_path / "disc.csv"
    rows = ["load_N,sliding_speed_m_s,traction_coefficient"]
    for load, a, b, c, d in ((70, -0.0299, 0.0982, 5.1642, 0.0299), (390, -0.0158, 0.0536, 3.3129, 0.0160)):
        for u in (0.16, 0.32, 0.48, 0.64, 0.8, 1.6, 4.0):
            rows.append(f"{load},{u},{(a + b * u) * np.exp(-c * u) + d:.6f}")
    csv.write_text("\n".join(rows) + "\n")
    assert main(["traction", "--csv", str(csv), "--out", str(tmp_path / "t")]) == 0
    text = capsys.readouterr().out
    assert "A0 =" in text and "wbar_scale_N" in text and "390" in text
    s = json.loads((tmp_path / "t" / "summary.json").read_text())
    assert s["command"] == "traction" and set(s["report"]["eq2_constants"]) >= {"A0", "D1"}
    bad = tmp_path / "bad.csv"
    bad.write_text("load_N,sliding_speed_m_s,traction_coefficient\n-5,0.1,0.02\n")
    assert main(["traction", "--csv", str(bad)]) == 2
    assert "load_N" in capsys.readouterr().err


def test_diagnose_passes_its_cache_folder_and_refuses_a_file(tmp_path, capsys, monkeypatch):
    """``bearing-sim diagnose --cache DIR`` hands DIR to the diagnosis as its engine-run cache
    (without it, None: the diagnosis's own default); a file given as the cache is exit 2."""
    import bearing_model.diagnosis as D

    seen = []

    def fake(folder, out, progress=True, workers=None, cache_dir=None, **kw):
        seen.append(cache_dir)
        return {"verdict": "none", "effect": None}

    monkeypatch.setattr(D, "diagnose", fake)
    assert main(["diagnose", str(tmp_path), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--cache", str(tmp_path / "c")]) == 0
    assert main(["diagnose", str(tmp_path), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    assert seen == [str(tmp_path / "c"), None]
    assert json.loads(capsys.readouterr().out.split("\n}")[0] + "}") == {"verdict": "none", "effect": None}
    (tmp_path / "f").write_text("x")
    assert main(["diagnose", str(tmp_path), "--cache", str(tmp_path / "f"), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "--cache" in err and "is a file" in err and len(seen) == 2
