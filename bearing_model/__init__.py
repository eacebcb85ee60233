"""bearing_model: dynamics and cage stability of a solid-lubricated angular contact ball bearing.

The paper implemented is "Study on Cage Stability of Solid-Lubricated Angular Contact Ball
Bearings in an Ultra-Low Temperature Environment" (MoS2-coated 7204AC, nylon 66 cage, inner
ring guided, nitrogen at about -175 C). Everything is SI (m, kg, s, N, Pa, K, rad); every
array is 0-based; ball j in user-facing names is 1-based (``ball[3]``).

=====================  ==================================================================
module                 responsibility
=====================  ==================================================================
``parameters``         frozen dataclasses: geometry, materials, cage, traction,
                       environment, model options, operating point; 7204AC defaults;
                       validation with errors naming parameter, value and range
``thermal``            dimensions and clearances at the operating temperature
``traction``           Gupta solid-lubricant traction law (Eq. 1-2) and its fits
``hertz``              Hertz point contact: ellipse, stiffness, pressure
``quasistatic``        Jones-Harris equilibrium: start state and low-speed reference
``state``              state-vector layout and the packed parameter array, in one place
``kernels``            numba right-hand side: race contacts with traction over the ellipse,
                       pocket (Eq. 3), land (Sec. 3.2.3), drag, Eq. 4-5 equations of motion
``integrate``          compiled Dormand-Prince integrator; scipy solve_ivp reference path
``simulate``           ``simulate()`` and the stepping ``Simulator`` (load- and
                       displacement-driven inner ring)
``results``            ``Result``: time series with units and parameters; save / load
``stability``          sigma_v (Eq. 6), orbit class, maxima, cage slip
``plots``              orbit, displacement and study figures (Agg)
``paper``              the five Section 5 studies and the trend table
``cli``                ``bearing-sim``: run, paper, traction
=====================  ==================================================================

Dependencies run one way: cli -> paper -> simulate -> integrate, kernels -> hertz,
traction, parameters. Nothing here imports the FMU adapter or the test harness.
"""
import hashlib as _hashlib
import os as _os
import pathlib as _pathlib
import tempfile as _tempfile


def _numba_cache_dir() -> str:
    """A numba cache folder keyed by the hash of this package's sources.

    numba's ``cache=True`` invalidates a cached function only when its *own* file changes,
    not when a function it calls (in another module) changes: after an edit of
    ``kernels.py`` the integrators in ``integrate.py`` would silently keep running the old
    right-hand side. Keying the folder on every module's source makes any change recompile.
    An existing ``NUMBA_CACHE_DIR`` is used as the parent folder.
    """
    here = _pathlib.Path(__file__).resolve().parent
    h = _hashlib.sha1()
    for path in sorted(here.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    parent = _os.environ.get("NUMBA_CACHE_DIR") or _os.path.join(_os.path.expanduser("~"), ".cache",
                                                                  "bearing-model")
    for base in (parent, _os.path.join(_tempfile.gettempdir(), "bearing-model-numba")):
        path = _os.path.join(base, "numba-" + h.hexdigest()[:16])
        try:
            _os.makedirs(path, exist_ok=True)
            if _os.access(path, _os.W_OK):
                return path
        except OSError:
            continue
    return ""


def _configure_numba_cache() -> None:
    import numba

    path = _numba_cache_dir()
    if path:
        numba.config.CACHE_DIR = path


_configure_numba_cache()

from .parameters import (BearingSpec, Cage, Environment, Geometry, Material, Materials, ModelOptions,
                         OperatingPoint, Traction, rad_s_to_rpm, rpm_to_rad_s)

__version__ = "0.1.0"

__all__ = ["BearingSpec", "Cage", "Environment", "Geometry", "Material", "Materials", "ModelOptions",
           "OperatingPoint", "Traction", "rpm_to_rad_s", "rad_s_to_rpm", "__version__"]
