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
from .parameters import (BearingSpec, Cage, Environment, Geometry, Material, Materials, ModelOptions,
                         OperatingPoint, Traction, rad_s_to_rpm, rpm_to_rad_s)

__version__ = "0.1.0"

__all__ = ["BearingSpec", "Cage", "Environment", "Geometry", "Material", "Materials", "ModelOptions",
           "OperatingPoint", "Traction", "rpm_to_rad_s", "rad_s_to_rpm", "__version__"]
