"""Build the project's FMUs: ``python build_fmu.py [--model bearing|rotor|toy] [--dest dist]``.

One command builds ``dist/<ModelIdentifier>.fmu`` with pythonfmu 0.7.0 and then

1. rewrites modelDescription.xml from the variable table (``fmu_src/variables.py``):
   UnitDefinitions with SI base-unit exponents and display units (rpm, mm, deg, degC),
   a unit, description and min/max on every Real, legal causality/variability/initial,
   ModelStructure with Outputs and InitialUnknowns, a DefaultExperiment;
2. gates the result, and fails (exit code 1, problems printed) unless all pass:
   ``fmpy.validation.validate_fmu`` reports no problem; FMU Manipulation Toolbox's checker
   (``fmutool -input X.fmu -check``) reports no error; the value references pythonfmu
   assigned match the table; the export library exports ``finalizePythonInterpreter``
   (the exit guard in ``fmu_src/plumbing.py`` calls it).

Packaging: the slave module and a support package are staged under names unlikely to clash
with another FMU's modules in the same process (pythonfmu imports them into the host's
interpreter): ``bearing7204ac_slave`` / ``bearing7204ac_toy_slave`` and
``bearing7204ac_fmu_support`` (plumbing, variables, and the rotor model of
test_harness/rotor.py for the rotor FMU). The bearing FMU does **not** embed the
physics: it imports ``bearing_model`` (and numpy, numba, scipy) from the host's Python
environment, so the host must run in an environment where this project is installed
(``pip install .``); numba then caches its kernels once, beside the installed package.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "fmu_src"
SUPPORT_PACKAGE = "bearing7204ac_fmu_support"
SUPPORT_FILES = (SRC / "plumbing.py", SRC / "variables.py", ROOT / "test_harness" / "rotor.py")

sys.path.insert(0, str(ROOT))
from fmu_src import variables as vt  # noqa: E402


@dataclass(frozen=True)
class ModelSpec:
    """What to build: source file, staged module name, variable table, default experiment."""

    source: str
    module: str
    table: str
    start: float
    stop: float
    step: float
    description: str


MODELS: dict[str, ModelSpec] = {
    "bearing": ModelSpec("bearing_fmu.py", "bearing7204ac_slave", "BEARING_VARIABLES", 0.0, 0.02, 1.0e-4,
                         "MoS2-coated 7204AC angular contact ball bearing: ball, cage and ring dynamics "
                         "with Gupta traction (bearing_model); reactions, stiffness and cage stability"),
    "rotor": ModelSpec("rotor_fmu.py", "bearing7204ac_rotor_slave", "ROTOR_VARIABLES", 0.0, 0.005, 1.0e-5,
                       "Rigid rotor on a back-to-back bearing pair (translations); couples to two Bearing7204AC "
                       "FMUs in coupling mode 0"),
    "toy": ModelSpec("toy_fmu.py", "bearing7204ac_toy_slave", "TOY_VARIABLES", 0.0, 1.0, 1.0e-3,
                     "Damped oscillator used to test the FMI plumbing"),
}


def _fmt(x: float) -> str:
    return repr(float(x))


def _clean(el: ET.Element) -> ET.Element:
    """Drop pythonfmu's pretty-print whitespace from a copied element."""
    for e in el.iter():
        e.text, e.tail = None, None
    return el


def stage(spec: ModelSpec, where: Path) -> Path:
    """Copy the slave and the support package under their unique names; return the script."""
    pkg = where / SUPPORT_PACKAGE
    pkg.mkdir(parents=True)
    # Import every submodule with the package: pythonfmu imports it into the host's interpreter
    # once, from the first FMU's resources, and hosts delete extraction folders (fmpy's
    # simulate_fmu does after each run), so a submodule imported later could be gone.
    (pkg / "__init__.py").write_text('"""FMI plumbing and variable tables of the bearing7204ac FMUs."""\n'
                                     + "".join(f"from . import {f.stem}  # noqa: F401\n" for f in SUPPORT_FILES))
    for f in SUPPORT_FILES:
        shutil.copy2(f, pkg / f.name)
    script = where / f"{spec.module}.py"
    shutil.copy2(SRC / spec.source, script)
    return script


def model_description(original: bytes, spec: ModelSpec, table: tuple[vt.Var, ...]) -> bytes:
    """The complete modelDescription.xml: pythonfmu's header and CoSimulation, the rest from the table."""
    src = ET.fromstring(original)
    vrs = {sv.get("name"): int(sv.get("valueReference")) for sv in src.iter("ScalarVariable")}
    names = [v.name for v in table]
    if list(vrs) != names or sorted(vrs.values()) != list(range(len(names))) \
            or [vrs[n] for n in names] != list(range(len(names))):
        raise SystemExit(f"build_fmu: pythonfmu's variables {list(vrs)[:5]}... do not match the table {names[:5]}...")

    attrib = dict(src.attrib)
    attrib["description"] = spec.description
    attrib["generationTool"] = f"{attrib.get('generationTool', 'PythonFMU')} + build_fmu.py"
    attrib.setdefault("version", "0.1.0")
    attrib["variableNamingConvention"] = "structured"
    root = ET.Element("fmiModelDescription", attrib)

    cs = src.find("CoSimulation")
    cs.attrib.update(canHandleVariableCommunicationStepSize="true", canGetAndSetFMUstate="true",
                     canSerializeFMUstate="true", canNotUseMemoryManagementFunctions="true")
    root.append(_clean(cs))

    used = {v.unit for v in table if v.type == "Real"}
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted(used):
        exps, displays = vt.UNITS[name]
        u = ET.SubElement(units, "Unit", name=name)
        ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in exps.items()})
        for dname, (factor, offset) in displays.items():
            d = {"name": dname, "factor": _fmt(factor)}
            if offset:
                d["offset"] = _fmt(offset)
            ET.SubElement(u, "DisplayUnit", d)

    cats = src.find("LogCategories")
    if cats is not None:
        root.append(_clean(cats))
    ET.SubElement(root, "DefaultExperiment", startTime=_fmt(spec.start), stopTime=_fmt(spec.stop),
                  stepSize=_fmt(spec.step))

    mv = ET.SubElement(root, "ModelVariables")
    for i, v in enumerate(table):
        a = {"name": v.name, "valueReference": str(i), "description": v.description,
             "causality": v.causality, "variability": v.variability}
        if v.initial is not None:
            a["initial"] = v.initial
        sv = ET.SubElement(mv, "ScalarVariable", a)
        t = {}
        if v.type == "Real":
            t["unit"] = v.unit
            if v.display_unit:
                t["displayUnit"] = v.display_unit
        for key, bound in (("min", v.min), ("max", v.max)):
            if bound is not None and v.type != "Boolean":
                t[key] = _fmt(bound) if v.type == "Real" else str(int(bound))
        if v.start is not None:
            t["start"] = {"Real": lambda x: _fmt(x), "Integer": lambda x: str(int(x)),
                          "Boolean": lambda x: "true" if x else "false"}[v.type](v.start)
        ET.SubElement(sv, v.type, t)

    ms = ET.SubElement(root, "ModelStructure")
    outs = [i + 1 for i, v in enumerate(table) if v.causality == "output"]
    if outs:
        o = ET.SubElement(ms, "Outputs")
        for k in outs:
            ET.SubElement(o, "Unknown", index=str(k))
    init = [i + 1 for i, v in enumerate(table) if v.initial == "calculated" or
            (v.causality == "parameter" and v.variability == "calculated")]
    if init:
        o = ET.SubElement(ms, "InitialUnknowns")
        for k in init:
            ET.SubElement(o, "Unknown", index=str(k))
    return parseString(ET.tostring(root, "utf-8")).toprettyxml(indent="  ", encoding="UTF-8")


def rewrite(fmu: Path, new_md: bytes) -> None:
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = new_md if item.filename == "modelDescription.xml" else zin.read(item.filename)
            zout.writestr(item.filename, data)
    tmp.replace(fmu)


def check_fmu(fmu: Path) -> list[str]:
    """All build gates; returns the problems (empty: the FMU passes)."""
    from fmpy.validation import validate_fmu

    problems = [f"fmpy validate: {p}" for p in validate_fmu(str(fmu))]
    r = subprocess.run([sys.executable, "-c", "from fmu_manipulation_toolbox.cli.fmutool import fmutool; fmutool()",
                        "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=300)
    out = r.stdout + r.stderr
    bad = [line for line in out.splitlines() if line.split("|")[0].strip() in ("ERROR", "FATAL", "CRITICAL")]
    if r.returncode != 0 or bad:
        problems += [f"fmutool -check (exit {r.returncode}): {line}" for line in bad] \
            or [f"fmutool -check exit {r.returncode}: {out[-500:]}"]
    with zipfile.ZipFile(fmu) as z:
        libs = [n for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
        if not libs:
            problems.append("no binaries/linux64/*.so in the FMU")
        for n in libs:
            if b"finalizePythonInterpreter" not in z.read(n):
                problems.append(f"{n} does not export finalizePythonInterpreter (exit guard cannot work)")
    return problems


def build(model: str = "bearing", dest: Path | str = ROOT / "dist", exit_guard: bool = True) -> Path:
    """Build, rewrite and gate one FMU; returns its path. Raises SystemExit(1) on a failed gate.

    ``exit_guard=False`` builds a copy without the exit guard (for measuring the crash it
    prevents); such an FMU is named ``<id>_noguard.fmu`` and is never the product.
    """
    from pythonfmu.builder import FmuBuilder

    spec = MODELS[model]
    table = getattr(vt, spec.table)
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="b7204_stage_") as td:
        stage_dir = Path(td) / "stage"
        script = stage(spec, stage_dir)
        if not exit_guard:
            p = stage_dir / SUPPORT_PACKAGE / "plumbing.py"
            p.write_text(p.read_text().replace("        install_exit_guard(self.resources)\n", ""))
        out_dir = Path(td) / "out"
        before = set(sys.modules)
        fmu = Path(FmuBuilder.build_FMU(script, dest=out_dir, project_files=[stage_dir / SUPPORT_PACKAGE],
                                        canGetAndSetFMUstate=True, canSerializeFMUstate=True))
        # forget what the build imported from the staging directory (deleted below), but keep
        # a support package that a loaded FMU had imported before the build
        for k in [k for k in sys.modules if k not in before and (k == spec.module or k.startswith(SUPPORT_PACKAGE))]:
            del sys.modules[k]
        sys.path[:] = [p for p in sys.path if not p.startswith(td)]
        with zipfile.ZipFile(fmu) as z:
            md = model_description(z.read("modelDescription.xml"), spec, table)
        rewrite(fmu, md)
        final = dest / (fmu.name if exit_guard else fmu.stem + "_noguard.fmu")
        shutil.copy2(fmu, final)
    problems = check_fmu(final)
    if problems:
        print(f"build_fmu: {final} FAILED {len(problems)} gate(s):", file=sys.stderr)
        for p in problems:
            print("  " + p, file=sys.stderr)
        raise SystemExit(1)
    return final


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", choices=sorted(MODELS), default="bearing")
    ap.add_argument("--dest", default=str(ROOT / "dist"))
    ap.add_argument("--no-exit-guard", action="store_true",
                    help="build <id>_noguard.fmu without the exit guard (crash-rate measurement only)")
    a = ap.parse_args(argv)
    path = build(a.model, a.dest, exit_guard=not a.no_exit_guard)
    print(f"built {path}: fmpy validate clean, fmutool -check clean")
    return 0


if __name__ == "__main__":
    sys.exit(main())
