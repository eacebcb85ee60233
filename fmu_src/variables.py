"""The variable tables of the project's FMUs: one row per FMI variable.

One table drives both the pythonfmu registrations (:mod:`plumbing`) and the
modelDescription.xml that ``build_fmu.py`` writes (units, display units, min/max,
descriptions, ModelStructure). Nothing else lists variables.

Conventions: SI units inside; ``unit`` names one entry of :data:`UNITS` (SI base-unit
exponents), ``display_unit`` one of its display units (rpm, mm, deg, degC). Names are
structured (``inner_ring.x``, ``reaction.Fy``), no units in names. Value references follow
the row order of a table (pythonfmu numbers variables in registration order).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Var", "UNITS", "BEARING_VARIABLES", "TOY_VARIABLES", "ROTOR_VARIABLES", "legal_initial"]

_RPM = 60.0 / (2.0 * math.pi)
_DEG = 180.0 / math.pi

# unit name -> (SI base-unit exponents, {display unit: (factor, offset)})
# exponents: kg, m, s, A, K, mol, cd, rad; display = factor * value + offset (FMI 2.0 2.2.2)
UNITS: dict[str, tuple[dict[str, int], dict[str, tuple[float, float]]]] = {
    "1": ({}, {}),
    "s": ({"s": 1}, {"ms": (1e3, 0.0)}),
    "m": ({"m": 1}, {"mm": (1e3, 0.0), "um": (1e6, 0.0)}),
    "m/s": ({"m": 1, "s": -1}, {"mm/s": (1e3, 0.0)}),
    "rad": ({"rad": 1}, {"deg": (_DEG, 0.0)}),
    "rad/s": ({"rad": 1, "s": -1}, {"rpm": (_RPM, 0.0)}),
    "N": ({"kg": 1, "m": 1, "s": -2}, {"kN": (1e-3, 0.0)}),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, {}),
    "N/m": ({"kg": 1, "s": -2}, {"N/um": (1e-6, 0.0)}),
    "N.m/rad": ({"kg": 1, "m": 2, "s": -2, "rad": -1}, {}),
    "N.s/m": ({"kg": 1, "s": -1}, {}),
    "K": ({"K": 1}, {"degC": (1.0, -273.15)}),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, {"GPa": (1e-9, 0.0)}),
    "kg": ({"kg": 1}, {"g": (1e3, 0.0)}),
    "kg.m2": ({"kg": 1, "m": 2}, {}),
    "kg.m": ({"kg": 1, "m": 1}, {}),
    "kg/m3": ({"kg": 1, "m": -3}, {}),
    "1/K": ({"K": -1}, {}),
    "m/s2": ({"m": 1, "s": -2}, {}),
}


@dataclass(frozen=True)
class Var:
    """One FMI 2.0 scalar variable.

    Attributes:
        name: structured name (``cage.y``).
        type: "Real", "Integer" or "Boolean".
        causality: parameter, input, output, local (FMI 2.0 Table 2.4).
        variability: fixed, tunable, discrete, continuous.
        description: one sentence for the importer's variable browser.
        unit: key of :data:`UNITS` (Real only).
        display_unit: a display unit of ``unit`` or "".
        start: start value (parameters, inputs); outputs carry none.
        min, max: bounds, checked by the setters and written to the XML (None = none).
        target: the name the adapter uses for this value (default ``name``).
    """

    name: str
    type: str
    causality: str
    variability: str
    description: str
    unit: str = ""
    display_unit: str = ""
    start: float | int | bool | None = None
    min: float | None = None
    max: float | None = None

    def __post_init__(self) -> None:
        if self.type not in ("Real", "Integer", "Boolean"):
            raise ValueError(f"{self.name}: type {self.type!r}")
        if self.type == "Real" and self.unit not in UNITS:
            raise ValueError(f"{self.name}: unit {self.unit!r} not in UNITS")
        if self.display_unit and self.display_unit not in UNITS[self.unit][1]:
            raise ValueError(f"{self.name}: display unit {self.display_unit!r} not defined for {self.unit!r}")
        if self.type != "Real" and self.variability == "continuous":
            raise ValueError(f"{self.name}: {self.type} cannot be continuous")
        if self.causality in ("parameter", "input") and self.start is None:
            raise ValueError(f"{self.name}: {self.causality} needs a start value")
        if self.causality == "parameter" and self.variability not in ("fixed", "tunable"):
            raise ValueError(f"{self.name}: parameters are fixed or tunable")
        if self.causality == "output" and self.start is not None:
            raise ValueError(f"{self.name}: outputs are calculated, no start")

    @property
    def initial(self) -> str | None:
        """The ``initial`` attribute written to the XML (None = leave out)."""
        return legal_initial(self.causality, self.variability)


def legal_initial(causality: str, variability: str) -> str | None:
    """The ``initial`` value this project uses for a causality/variability pair.

    FMI 2.0 Table 2.5: parameters are ``exact``; inputs take no ``initial``;
    outputs are ``calculated`` (their value follows from inputs and state after
    initialization, so they appear in InitialUnknowns).
    """
    if causality == "parameter":
        return "exact"
    if causality == "input":
        return None
    if causality in ("output", "local"):
        return "calculated"
    raise ValueError(f"causality {causality!r} not used here")


def _p(name, unit, start, description, lo=None, hi=None, display="", type_="Real"):
    return Var(name, type_, "parameter", "fixed", description, unit if type_ == "Real" else "",
               display, start, lo, hi)


def _i(name, unit, start, description, lo=None, hi=None, display=""):
    return Var(name, "Real", "input", "continuous", description, unit, display, start, lo, hi)


def _o(name, unit, description, display="", type_="Real", variability="continuous"):
    return Var(name, type_, "output", variability, description, unit if type_ == "Real" else "", display)


#: The bearing FMU (fmu_src/bearing_fmu.py). Defaults are the 7204AC of bearing_model.parameters.
BEARING_VARIABLES: tuple[Var, ...] = (
    # -- geometry (assembly temperature, 20 C) ---------------------------------------
    _p("geometry.outer_diameter", "m", 47.0e-3, "Bearing outside diameter D at 20 C", 1e-3, 1.0, "mm"),
    _p("geometry.bore", "m", 20.0e-3, "Bearing bore d at 20 C", 1e-3, 1.0, "mm"),
    _p("geometry.width", "m", 14.0e-3, "Ring width B", 1e-3, 0.5, "mm"),
    _p("geometry.ball_diameter", "m", 7.938e-3, "Ball diameter Dw", 1e-4, 0.2, "mm"),
    _p("geometry.n_balls", "", 10, "Number of balls Z", 3, 60, type_="Integer"),
    _p("geometry.pitch_diameter", "m", 33.5e-3, "Pitch diameter d_m of the ball-centre circle", 1e-3, 1.0, "mm"),
    _p("geometry.radial_clearance", "m", 0.091e-3, "Diametral radial internal clearance Pd", 0.0, 1e-3, "mm"),
    _p("geometry.f_inner", "1", 0.525, "Inner groove curvature ratio r_i / Dw", 0.5, 0.6),
    _p("geometry.f_outer", "1", 0.536178, "Outer groove curvature ratio r_o / Dw", 0.5, 0.6),
    _p("geometry.inner_land_diameter", "m", 28.5e-3, "Inner-ring shoulder (cage guide land) diameter", 1e-3, 1.0, "mm"),
    _p("geometry.outer_land_diameter", "m", 40.0e-3, "Outer-ring shoulder diameter", 1e-3, 1.0, "mm"),
    # -- materials (Table 3) ----------------------------------------------------------
    _p("materials.rings.elastic_modulus", "Pa", 200.0e9, "Young's modulus of the rings (G95Cr18)", 1e6, 2e12, "GPa"),
    _p("materials.rings.poisson_ratio", "1", 0.28, "Poisson's ratio of the rings", 0.0, 0.499),
    _p("materials.rings.density", "kg/m3", 7800.0, "Density of the rings", 100.0, 25000.0),
    _p("materials.rings.expansion_coefficient", "1/K", 11.5e-6, "Linear thermal expansion of the rings", 0.0, 1e-3),
    _p("materials.balls.elastic_modulus", "Pa", 200.0e9, "Young's modulus of the balls (G95Cr18)", 1e6, 2e12, "GPa"),
    _p("materials.balls.poisson_ratio", "1", 0.28, "Poisson's ratio of the balls", 0.0, 0.499),
    _p("materials.balls.density", "kg/m3", 7800.0, "Density of the balls", 100.0, 25000.0),
    _p("materials.balls.expansion_coefficient", "1/K", 11.5e-6, "Linear thermal expansion of the balls", 0.0, 1e-3),
    _p("materials.cage.elastic_modulus", "Pa", 2.83e9, "Young's modulus of the cage (nylon 66)", 1e6, 2e12, "GPa"),
    _p("materials.cage.poisson_ratio", "1", 0.4, "Poisson's ratio of the cage", 0.0, 0.499),
    _p("materials.cage.density", "kg/m3", 1150.0, "Density of the cage", 100.0, 25000.0),
    _p("materials.cage.expansion_coefficient", "1/K", 1.2e-6, "Linear thermal expansion of the cage (Table 3 value)", 0.0, 1e-3),
    # -- cage and clearances ------------------------------------------------------------
    _p("cage.pocket_clearance", "m", 0.24e-3, "Diametral ball-pocket clearance C_p", 1e-6, 2e-3, "mm"),
    _p("cage.guide_clearance", "m", 0.40e-3, "Diametral cage-bore to guide-land clearance", 1e-6, 3e-3, "mm"),
    _p("cage.outer_diameter", "m", 38.5e-3, "Cage outside diameter", 1e-3, 1.0, "mm"),
    _p("cage.width", "m", 10.0e-3, "Cage axial width", 1e-4, 0.5, "mm"),
    _p("cage.land_width", "m", 3.0e-3, "Axial length of the cage bore riding on the land", 1e-5, 0.5, "mm"),
    _p("cage.pocket_friction", "1", 0.10, "Coulomb coefficient ball/pocket", 0.0, 1.0),
    _p("cage.land_friction", "1", 0.10, "Coulomb coefficient cage bore/land", 0.0, 1.0),
    _p("cage.imbalance", "m", 0.0, "Cage mass-centre offset from its geometric centre", 0.0, 1e-3, "mm"),
    # -- traction and environment -------------------------------------------------------
    _p("traction.scale", "1", 1.0, "Factor on the ball-race traction coefficient (Gupta law, Eq. 1-2)", 0.0, 10.0),
    _p("traction.rolling_resistance", "1", 0.02, "Elastic-hysteresis loss factor of the rolling resistance", 0.0, 1.0),
    _p("environment.temperature", "K", 98.15, "Operating temperature (dimensions contracted from 20 C)", 4.0, 500.0, "degC"),
    _p("environment.pressure", "Pa", 101325.0, "Gas pressure around the bearing (N2)", 0.0, 1e7),
    # -- coupling and numerics -----------------------------------------------------------
    _p("coupling.mode", "", 1, "Coupling mode: 0 displacement-driven (rotor imposes ring motion), "
       "1 load-driven (applied loads, standalone)", 0, 1, type_="Integer"),
    _p("solver.max_step", "s", 2.0e-5, "Upper bound of the internal integration step (the engine's error "
       "control may take smaller ones)", 1e-9, 1e-3, "ms"),
    _p("static_stiffness.enabled", "", False, "Compute the static_stiffness.* outputs (balls re-equilibrated: "
       "about 10 static solves, ~0.7 s, per communication point at which a master reads them); when false they "
       "are NaN", type_="Boolean"),
    _p("stability.window", "s", 0.02, "Length of the trailing window of the running stability measures "
       "(sampled every 20 us)", 1e-3, 10.0, "ms"),
    # -- inputs ---------------------------------------------------------------------------
    _i("inner_ring.speed", "rad/s", 2094.3951023931954, "Inner-ring (shaft) angular speed", 0.0, 6283.185307179586, "rpm"),
    _i("inner_ring.x", "m", 0.0, "Inner-ring axial displacement from its static equilibrium under load.* "
       "(mode 0)", -2e-4, 2e-4, "mm"),
    _i("inner_ring.y", "m", 0.0, "Inner-ring radial displacement along y from the static equilibrium (mode 0)",
       -2e-4, 2e-4, "mm"),
    _i("inner_ring.z", "m", 0.0, "Inner-ring radial displacement along z from the static equilibrium (mode 0)",
       -2e-4, 2e-4, "mm"),
    _i("inner_ring.theta_y", "rad", 0.0, "Inner-ring tilt about y from the static equilibrium (mode 0)",
       -2e-3, 2e-3, "deg"),
    _i("inner_ring.theta_z", "rad", 0.0, "Inner-ring tilt about z from the static equilibrium (mode 0)",
       -2e-3, 2e-3, "deg"),
    _i("inner_ring.vx", "m/s", 0.0, "Inner-ring axial velocity (mode 0)", -10.0, 10.0, "mm/s"),
    _i("inner_ring.vy", "m/s", 0.0, "Inner-ring radial velocity along y (mode 0)", -10.0, 10.0, "mm/s"),
    _i("inner_ring.vz", "m/s", 0.0, "Inner-ring radial velocity along z (mode 0)", -10.0, 10.0, "mm/s"),
    _i("inner_ring.omega_y", "rad/s", 0.0, "Inner-ring tilt rate about y (mode 0)", -100.0, 100.0),
    _i("inner_ring.omega_z", "rad/s", 0.0, "Inner-ring tilt rate about z (mode 0)", -100.0, 100.0),
    _i("load.axial", "N", 2000.0, "Applied axial load on the inner ring along +x (mode 1; in mode 0 the "
       "static load that defines the reference position, fixed after initialization)", 1.0, 20000.0),
    _i("load.radial", "N", 800.0, "Applied radial load on the inner ring along +y (mode 1)", 0.0, 20000.0),
    _i("load.moment", "N.m", 0.0, "Applied tilting moment on the inner ring about z (mode 1)", -500.0, 500.0),
    # -- outputs --------------------------------------------------------------------------
    _o("reaction.Fx", "N", "Bearing force on the inner ring, axial x"),
    _o("reaction.Fy", "N", "Bearing force on the inner ring, radial y"),
    _o("reaction.Fz", "N", "Bearing force on the inner ring, radial z"),
    _o("reaction.My", "N.m", "Bearing moment on the inner ring about y"),
    _o("reaction.Mz", "N.m", "Bearing moment on the inner ring about z"),
    _o("stiffness.axial", "N/m", "Contact axial stiffness -dFx/dx about the current state, balls and cage held "
       "(what the shaft feels within a communication step; for co-simulation coupling)", "N/um"),
    _o("stiffness.radial_y", "N/m", "Contact radial stiffness -dFy/dy about the current state, balls and cage held "
       "(what the shaft feels within a communication step; for co-simulation coupling)", "N/um"),
    _o("stiffness.radial_z", "N/m", "Contact radial stiffness -dFz/dz about the current state, balls and cage held "
       "(what the shaft feels within a communication step; for co-simulation coupling)", "N/um"),
    _o("stiffness.radial_yz", "N/m", "Contact cross stiffness -dFy/dz about the current state, balls and cage held "
       "(what the shaft feels within a communication step; for co-simulation coupling)", "N/um"),
    _o("stiffness.tilt_y", "N.m/rad", "Contact tilt stiffness -dMy/dtheta_y about the current state, balls and cage held "
       "(what the shaft feels within a communication step; for co-simulation coupling)"),
    _o("stiffness.tilt_z", "N.m/rad", "Contact tilt stiffness -dMz/dtheta_z about the current state, balls and cage held "
       "(what the shaft feels within a communication step; for co-simulation coupling)"),
    _o("static_stiffness.axial", "N/m", "Quasi-static axial stiffness -dFx/dx, balls re-equilibrated (for "
       "critical-speed and static analyses; NaN unless static_stiffness.enabled)", "N/um"),
    _o("static_stiffness.radial_y", "N/m", "Quasi-static radial stiffness -dFy/dy, balls re-equilibrated (for "
       "critical-speed and static analyses; NaN unless static_stiffness.enabled)", "N/um"),
    _o("static_stiffness.radial_z", "N/m", "Quasi-static radial stiffness -dFz/dz, balls re-equilibrated (for "
       "critical-speed and static analyses; NaN unless static_stiffness.enabled)", "N/um"),
    _o("static_stiffness.radial_yz", "N/m", "Quasi-static cross stiffness -dFy/dz, balls re-equilibrated (for "
       "critical-speed and static analyses; NaN unless static_stiffness.enabled)", "N/um"),
    _o("static_stiffness.tilt_y", "N.m/rad", "Quasi-static tilt stiffness -dMy/dtheta_y, balls re-equilibrated (for "
       "critical-speed and static analyses; NaN unless static_stiffness.enabled)"),
    _o("static_stiffness.tilt_z", "N.m/rad", "Quasi-static tilt stiffness -dMz/dtheta_z, balls re-equilibrated (for "
       "critical-speed and static analyses; NaN unless static_stiffness.enabled)"),
    _o("cage.speed", "rad/s", "Cage angular speed about the bearing axis", "rpm"),
    _o("cage.slip", "1", "Cage slip ratio: 1 - cage speed / epicyclic (no-slip) cage speed"),
    _o("cage.y", "m", "Cage mass-centre position along y, relative to the bearing axis", "mm"),
    _o("cage.z", "m", "Cage mass-centre position along z, relative to the bearing axis", "mm"),
    _o("cage.whirl_speed", "m/s", "Speed of the cage mass centre along its orbit (the v of Eq. 6)", "mm/s"),
    _o("cage.land_force", "N", "Current cage-land contact force"),
    _o("cage.max_pocket_force", "N", "Current largest ball-pocket contact force"),
    _o("friction.torque", "N.m", "Friction torque of the bearing on the inner ring"),
    _o("friction.drive_torque", "N.m", "Torque the shaft must supply to hold the inner-ring speed"),
    _o("stability.sigma_v", "1", "Running whirl-speed deviation ratio sigma_v (Eq. 6) over the trailing window"),
    _o("stability.orbit_class", "", "Cage-orbit class over the trailing window: -1 undetermined, 0 point, "
       "1 circle, 2 periodic, 3 polygonal/chaotic", type_="Integer", variability="discrete"),
    _o("stability.max_pocket_force", "N", "Largest ball-pocket force in the trailing window"),
    _o("stability.max_land_force", "N", "Largest cage-land force in the trailing window"),
)


#: A damped oscillator used to test the plumbing and the compliance suite without the engine.
TOY_VARIABLES: tuple[Var, ...] = (
    _p("mass", "kg", 1.0, "Oscillator mass", 1e-6, 1e6),
    _p("stiffness", "N/m", 1.0e4, "Spring stiffness", 0.0, 1e12),
    _p("damping", "N.s/m", 2.0, "Viscous damping", 0.0, 1e9),
    _p("x0", "m", 1.0e-3, "Initial displacement", -1.0, 1.0, "mm"),
    _p("solver.max_step", "s", 1.0e-4, "Upper bound of the internal integration step", 1e-9, 1.0, "ms"),
    _i("force", "N", 0.0, "External force on the mass", -1e6, 1e6),
    _o("x", "m", "Displacement of the mass", "mm"),
    _o("v", "m/s", "Velocity of the mass", "mm/s"),
    _o("spring_force", "N", "Spring and damper force on the mass"),
    _o("energy", "N.m", "Mechanical energy (kinetic + spring)"),
)

def _rotor_rows() -> tuple[Var, ...]:
    rows = [
        _p("rotor.mass", "kg", 1.5, "Rotor mass including the disc", 1e-3, 1e4),
        _p("rotor.unbalance", "kg.m", 2.0e-6, "Static unbalance m_u e of the disc", 0.0, 1.0),
        _p("rotor.gravity", "m/s2", 9.81, "Gravitational acceleration along +y (y points down)", 0.0, 100.0),
        _p("rotor.damping", "N.s/m", 0.0, "External viscous damping of the rotor centre", 0.0, 1e7),
        _p("rotor.side_load", "N", 0.0, "Steady radial force on the disc along +y (belt pull, gear mesh); "
           "set each bearing's load.radial to half of weight plus side load", 0.0, 1e5),
        _p("rotor.speed", "rad/s", 2094.3951023931954, "Shaft speed (drives the unbalance force)", 0.0,
           6283.185307179586, "rpm"),
        _p("solver.max_step", "s", 2.0e-6, "Upper bound of the RK4 sub-step", 1e-9, 1e-3, "ms"),
    ]
    for b in ("a", "b"):
        mirror = " (mirrored mounting: x along -x of the rotor)" if b == "b" else ""
        for c in ("Fx", "Fy", "Fz"):
            rows.append(_i(f"bearing_{b}.{c}", "N", 0.0, f"Reaction {c} of bearing {b.upper()} on its inner ring, "
                           f"in the bearing's frame{mirror}", -1e6, 1e6))
    for b in ("a", "b"):
        for c, unit, d in (("x", "m", "mm"), ("y", "m", "mm"), ("z", "m", "mm"), ("vx", "m/s", "mm/s"),
                           ("vy", "m/s", "mm/s"), ("vz", "m/s", "mm/s")):
            rows.append(_o(f"bearing_{b}.{c}", unit, f"Inner-ring motion {c} imposed on bearing {b.upper()}, in "
                           f"the bearing's frame", d))
    for c in ("x", "y", "z"):
        rows.append(_o(f"rotor.{c}", "m", f"Rotor centre displacement {c} from the static equilibrium", "mm"))
    return tuple(rows)


#: The rotor FMU (fmu_src/rotor_fmu.py), for engines that couple FMUs only (libcosim).
ROTOR_VARIABLES: tuple[Var, ...] = _rotor_rows()
