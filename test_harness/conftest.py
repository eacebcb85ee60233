"""pytest options of the compliance suite: ``pytest test_harness --fmu path/to/x.fmu``.

Without ``--fmu`` the suite builds the project's bearing FMU with ``build_fmu.py`` into a
temporary directory (so it always tests the current sources). ``--fmu-runs N`` sets the
number of host-exit runs (default 50).
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def pytest_addoption(parser):
    g = parser.getgroup("fmu compliance")
    g.addoption("--fmu", default=None, help="FMU to check (default: build the project's bearing FMU)")
    g.addoption("--fmu-runs", type=int, default=50, help="host processes started for the exit-code check")


@pytest.fixture(scope="session")
def fmu_path(request, tmp_path_factory) -> str:
    given = request.config.getoption("--fmu")
    if given:
        p = Path(given).resolve()
        if not p.is_file():
            pytest.exit(f"--fmu {given}: no such file", returncode=4)
        return str(p)
    sys.path.insert(0, str(REPO))
    import build_fmu

    return str(build_fmu.build("bearing", tmp_path_factory.mktemp("fmu")))


@pytest.fixture(scope="session")
def model(fmu_path):
    from test_harness.fmi_host import Model

    m = Model.load(fmu_path)
    yield m
    m.cleanup()


@pytest.fixture(scope="session")
def fmu_runs(request) -> int:
    return request.config.getoption("--fmu-runs")
