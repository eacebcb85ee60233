"""build_fmu.py: the modelDescription it writes and the gates that fail the build."""
from __future__ import annotations

import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

pytest.importorskip("pythonfmu")
pytest.importorskip("fmpy")
pytest.importorskip("fmu_manipulation_toolbox")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import build_fmu  # noqa: E402
from fmu_src import variables as vt  # noqa: E402
from test_harness.built import built  # noqa: E402


@pytest.fixture(scope="module")
def bearing_md() -> ET.Element:
    with zipfile.ZipFile(built("bearing")) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_bearing_fmu_passes_both_checkers():
    assert build_fmu.check_fmu(Path(built("bearing"))) == []


def test_every_variable_from_the_table_with_unit_and_description(bearing_md):
    svs = bearing_md.find("ModelVariables").findall("ScalarVariable")
    assert [sv.get("name") for sv in svs] == [v.name for v in vt.BEARING_VARIABLES]
    for sv, v in zip(svs, vt.BEARING_VARIABLES):
        assert sv.get("description"), v.name
        assert int(sv.get("valueReference")) == vt.BEARING_VARIABLES.index(v)
        if v.type == "Real":
            assert sv.find("Real").get("unit") == v.unit, v.name
    assert len({sv.get("name") for sv in svs}) == len(svs)


def test_units_display_units_and_structure(bearing_md):
    units = {u.get("name"): u for u in bearing_md.find("UnitDefinitions")}
    rpm = units["rad/s"].find("DisplayUnit")
    assert rpm.get("name") == "rpm" and float(rpm.get("factor")) == pytest.approx(9.549296585513721)
    assert units["N"].find("BaseUnit").attrib == {"kg": "1", "m": "1", "s": "-2"}
    degc = [d for d in units["K"].findall("DisplayUnit") if d.get("name") == "degC"][0]
    assert float(degc.get("offset")) == -273.15
    ms = bearing_md.find("ModelStructure")
    outs = [i + 1 for i, v in enumerate(vt.BEARING_VARIABLES) if v.causality == "output"]
    assert [int(u.get("index")) for u in ms.find("Outputs")] == outs
    assert [int(u.get("index")) for u in ms.find("InitialUnknowns")] == outs
    de = bearing_md.find("DefaultExperiment")
    assert float(de.get("stepSize")) > 0
    cs = bearing_md.find("CoSimulation").attrib
    assert cs["canGetAndSetFMUstate"] == cs["canSerializeFMUstate"] == "true"


def test_gate_fails_on_pythonfmu_style_description(tmp_path):
    """Without InitialUnknowns and units (what pythonfmu writes) the build gate reports problems."""
    src = Path(built("toy"))
    with zipfile.ZipFile(src) as z:
        md = ET.fromstring(z.read("modelDescription.xml"))
    md.find("ModelStructure").remove(md.find("ModelStructure").find("InitialUnknowns"))
    md.remove(md.find("UnitDefinitions"))
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.infolist():
            data = ET.tostring(md, "utf-8") if item.filename == "modelDescription.xml" else zin.read(item.filename)
            zout.writestr(item.filename, data)
    problems = build_fmu.check_fmu(broken)
    assert any("fmpy validate" in p for p in problems), problems


def test_table_rejects_illegal_rows():
    with pytest.raises(ValueError, match="cannot be continuous"):
        vt.Var("n", "Integer", "output", "continuous", "d")
    with pytest.raises(ValueError, match="needs a start"):
        vt.Var("p", "Real", "parameter", "fixed", "d", "m")
    with pytest.raises(ValueError, match="display unit"):
        vt.Var("p", "Real", "parameter", "fixed", "d", "m", "rpm", 1.0)


def test_staged_names_are_project_specific():
    assert all(m.module.startswith("bearing7204ac_") for m in build_fmu.MODELS.values())
    with zipfile.ZipFile(built("bearing")) as z:
        names = z.namelist()
        assert z.read("resources/slavemodule.txt").decode().strip() == "bearing7204ac_slave"
    assert "resources/bearing7204ac_fmu_support/plumbing.py" in names
    assert not any(n.startswith("resources/bearing_model") for n in names)  # physics from the host
