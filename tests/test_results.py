"""Result container (save/load, window, CSV) and the figures drawn from it."""
import json

import numpy as np
import pytest

from bearing_model import plots
from bearing_model.results import SERIES, Result

Z = 10


def make_result(n=400, status="ok"):
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.5e-5, 1.5e-5, n))  # non-uniform on purpose
    w = 2 * np.pi * 150
    series = {
        "cage_y": 1e-4 * np.cos(w * t) + 1e-9 * rng.standard_normal(n),
        "cage_z": 1e-4 * np.sin(w * t),
        "cage_speed": np.full(n, w),
        "Qi": rng.uniform(0, 500, (n, Z)),
        "pocket_force": rng.uniform(0, 5, (n, Z)),
        "land_force": rng.uniform(0, 3, n),
        "my_custom": np.arange(n, dtype=np.int64),
    }
    params = {"geometry": {"ball_diameter": 7.938e-3, "n_balls": Z},
              "load": {"Fa": 2000.0, "Fr": 800.0}, "tags": ["a", "b"], "flag": True, "none": None,
              "np_scalar": np.float64(0.25)}
    meta = {"epicyclic_cage_speed": 0.4 * 2094.0, "pocket_clearance": 2.4e-4,
            "guide_clearance": 4.0e-4, "n_balls": Z, "shaft_speed": 2094.0, "wall_time": 1.5}
    return Result(t=t, series=series, units={"my_custom": "count"},
                  descriptions={"my_custom": "sample counter"}, params=params, status=status, meta=meta)


# --------------------------------------------------------------------------- construction
def test_units_and_descriptions_filled_from_table():
    r = make_result()
    assert r.units["Qi"] == "N" and r.units["cage_y"] == "m" and r.units["my_custom"] == "count"
    assert r.descriptions["cage_speed"] == SERIES["cage_speed"].description
    assert r["t"] is r.t and r["Qi"].shape == (r.t.size, Z)
    assert "cage_y" in r and "nope" not in r
    assert r.unit("t") == "s" and r.ok
    with pytest.raises(KeyError, match="available"):
        r["nope"]


def test_series_table_is_complete_and_consistent():
    required = """cage_x cage_y cage_z cage_vy cage_vz cage_speed cage_slip cage_tilt_y cage_tilt_z
        ball_orbital_speed ball_spin_speed Qi Qo alpha_i alpha_o pocket_force pocket_friction
        land_force land_friction friction_torque drive_torque ring_Fx ring_Fy ring_Fz ring_My
        ring_Mz ring_x ring_y ring_z ring_ty ring_tz shaft_speed work_in work_dissipated
        kinetic_energy potential_energy""".split()
    assert set(required) <= set(SERIES)
    per_ball = {k for k, s in SERIES.items() if s.kind == "per_ball"}
    assert per_ball == {"ball_orbital_speed", "ball_spin_speed", "Qi", "Qo", "alpha_i", "alpha_o",
                        "pocket_force", "pocket_friction"}
    assert all(s.unit for s in SERIES.values())


@pytest.mark.parametrize("kwargs, match", [
    (dict(t=[0.0, 1.0, 1.0]), "strictly increasing"),
    (dict(t=[0.0, np.nan]), "finite"),
    (dict(t=[0.0, 1.0], series={"cage_y": [1.0, 2.0, 3.0]}), "shape"),
    (dict(t=[0.0, 1.0], series={"Qi": [1.0, 2.0]}), "per_ball"),
    (dict(t=[0.0, 1.0], series={"mystery": [1.0, 2.0]}), "unit"),
])
def test_bad_construction(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Result(**kwargs)


# --------------------------------------------------------------------------- save / load
def test_save_load_round_trip_bit_exact(tmp_path):
    r = make_result(status="diverged at t=3.1e-3 s: pocket penetration > limit")
    p = r.save(tmp_path / "sub" / "run1")
    assert p.name == "run1.npz" and p.exists()
    back = Result.load(tmp_path / "sub" / "run1")
    assert Result.load(p).status == r.status
    assert back.t.dtype == r.t.dtype and np.array_equal(back.t, r.t)
    assert list(back.series) == list(r.series)
    for k, v in r.series.items():
        assert back[k].dtype == v.dtype and back[k].shape == v.shape
        assert np.array_equal(back[k], v), k  # bit-exact, including noise digits
    assert back.units == r.units and back.descriptions == r.descriptions
    expected_params = json.loads(json.dumps({**r.params, "np_scalar": 0.25}))
    assert back.params == expected_params
    assert back.meta == r.meta and back.status == r.status


def test_save_rejects_non_json_params(tmp_path):
    r = make_result()
    r.params["bad"] = {"obj": object()}
    with pytest.raises(ValueError, match=r"params\['bad'\]\['obj'\]"):
        r.save(tmp_path / "x")


def test_load_rejects_foreign_npz(tmp_path):
    np.savez(tmp_path / "other.npz", a=np.arange(3))
    with pytest.raises(ValueError, match="not a"):
        Result.load(tmp_path / "other.npz")
    with pytest.raises(FileNotFoundError):
        Result.load(tmp_path / "missing")


# --------------------------------------------------------------------------- window
def test_window():
    r = make_result()
    t0, t1 = r.t[100] - 1e-12, r.t[199] + 1e-12
    w = r.window(t0, t1)
    assert w.t.size == 100 and w.t[0] == r.t[100] and w.t[-1] == r.t[199]
    assert np.array_equal(w["Qi"], r["Qi"][100:200])
    assert w.meta["window_start"] == t0 and w.meta["guide_clearance"] == r.meta["guide_clearance"]
    assert "window_start" not in r.meta  # original untouched
    w["Qi"][0, 0] = -1.0
    assert r["Qi"][100, 0] != -1.0  # copies, not views
    assert w.params == r.params and w.units == r.units
    with pytest.raises(ValueError, match="t0 < t1"):
        r.window(1.0, 0.5)
    with pytest.raises(ValueError, match="no sample"):
        r.window(10.0, 11.0)


# --------------------------------------------------------------------------- CSV
def test_to_csv(tmp_path):
    r = make_result(n=50)
    p = r.to_csv(tmp_path / "out.csv", names=["cage_y", "Qi"])
    header = p.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t [s]", "cage_y [m]", "Qi[1] [N]"] and header[-1] == f"Qi[{Z}] [N]"
    data = np.loadtxt(p, delimiter=",", skiprows=1)
    assert data.shape == (50, 2 + Z)
    assert np.array_equal(data[:, 0], r.t)  # 17 significant digits read back exactly
    assert np.array_equal(data[:, 1], r["cage_y"])
    assert np.array_equal(data[:, 2:], r["Qi"])
    with pytest.raises(KeyError):
        r.to_csv(tmp_path / "bad.csv", names=["nope"])


# --------------------------------------------------------------------------- plots
def _png_ok(path):
    assert path.exists() and path.stat().st_size > 1000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plots_write_png(tmp_path):
    import matplotlib
    from matplotlib.figure import Figure
    assert matplotlib.get_backend().lower() == "agg"
    r = make_result()
    figs = {
        "orbit": plots.plot_orbit(r),
        "orbit_yz": plots.plot_orbit((r["cage_y"], r["cage_z"]), pocket_clearance=2.4e-4, guide_clearance=4e-4),
        "disp": plots.plot_displacement(r),
        "grid": plots.plot_orbit_grid([(f"Fa = {fa} N", r) for fa in (50, 75, 100, 200)], ncols=3,
                                      title="orbits"),
        "trend": plots.plot_trend([50, 75, 100, 200], {"sigma_v": [0.3, 0.2, None, 0.1],
                                                       "max_land_force": [5.0, 4.0, 3.5, 3.0]},
                                  "axial load Fa [N]"),
    }
    for name, fig in figs.items():
        assert isinstance(fig, Figure)
        _png_ok(plots.save(fig, tmp_path / name))
    ax = figs["disp"].axes[0]
    assert "[ms]" in ax.get_xlabel() and "[mm]" in ax.get_ylabel()
    assert len(figs["trend"].axes) == 2 and "[N]" in figs["trend"].axes[1].get_ylabel()


def test_plot_errors():
    with pytest.raises(ValueError, match="guide_clearance"):
        plots.plot_orbit(([0.0, 1.0], [0.0, 1.0]), guide_clearance=-1.0)
    with pytest.raises(ValueError, match="empty"):
        plots.plot_orbit_grid([])
    with pytest.raises(ValueError, match="values"):
        plots.plot_trend([1, 2, 3], {"sigma_v": [1, 2]}, "x")
