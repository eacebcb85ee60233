"""Build each project FMU once per process (tests and masters share the result)."""
from __future__ import annotations

import atexit
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_DIR: Path | None = None
_BUILT: dict[str, str] = {}


def built(model: str = "bearing") -> str:
    """Path of a freshly built ``model`` FMU ("bearing", "toy") in a temporary directory."""
    global _DIR
    if model not in _BUILT:
        if _DIR is None:
            _DIR = Path(tempfile.mkdtemp(prefix="b7204_fmus_"))
            atexit.register(shutil.rmtree, _DIR, True)
        if str(REPO) not in sys.path:
            sys.path.insert(0, str(REPO))
        import build_fmu

        _BUILT[model] = str(build_fmu.build(model, _DIR))
    return _BUILT[model]
