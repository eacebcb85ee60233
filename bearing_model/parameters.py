"""Parameters of the bearing, its environment and the operating point.

Frozen dataclasses grouped by lifetime (style of ROSS / PyBaMM): a :class:`BearingSpec`
(geometry, materials, cage, traction, environment, model options) is built once per design;
an :class:`OperatingPoint` once per run. Everything is SI: m, kg, s, N, Pa, K, rad.

Defaults are the paper's 7204AC (Tables 2 and 3, Section 5). Where the paper is silent the
choice is written next to the field, and repeated in the README ("Modelling choices"):

* **Clearance and contact angle.** Table 2 gives both a 25 deg nominal contact angle and a
  0.091 mm radial internal clearance. Both are kept true at once by choosing the groove
  curvature ratios: with cos(alpha0) = 1 - Pd / (2 (f_i + f_o - 1) Dw) (Harris & Kotzalas,
  Eq. 2.27), alpha0 = 25 deg at Pd = 0.091 mm needs f_i + f_o = 1.061178. We take a typical
  inner f_i = 0.525 and derive f_o = 0.536178. The free contact angle is then *derived*
  from the clearance: a clearance study (Section 5.4) changes the contact angle, as it does
  in a real bearing with fixed grooves.
* **Radial internal clearance** ``Pd`` is the diametral play (outer raceway diameter minus
  inner raceway diameter minus two ball diameters), Harris' convention.
* **Pocket and guide gaps are diametral** (pocket diameter minus ball diameter; cage bore
  minus land diameter). With 0.24 / 0.40 mm the cage is ball-piloted first: a radial cage
  excursion of 0.12 mm closes a pocket before 0.20 mm reaches the land.
* **Pitch diameter** d_m = (D + d) / 2 = 33.5 mm.
* **Land and cage** (estimates for a 7204 with an inner-ring guided nylon cage): inner land
  28.5 mm, outer land 40.0 mm, cage bore = land + guide gap, cage outside diameter 38.5 mm,
  width 10 mm. Cage mass and inertia are computed from this annulus minus the pockets
  (2.95 g, I_x = 8.6e-7 kg m^2), inside the 2.5-3.4 g range of physics.md.
* **Temperature.** Dimensions in the spec are at the assembly temperature (20 C). With
  ``thermal_contraction=True`` (the default) every dimension is contracted to the operating
  temperature with Table 3's linear expansion coefficients (:mod:`bearing_model.thermal`).
  Note that Table 3 gives nylon 66 a coefficient of 1.2e-6 /K, ten times below handbook
  values (~8e-5 /K); we use the paper's value by default and say so.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any

__all__ = [
    "Geometry",
    "Material",
    "Materials",
    "Cage",
    "Traction",
    "Environment",
    "ModelOptions",
    "Imperfections",
    "BearingSpec",
    "OperatingPoint",
    "check_range",
    "rpm_to_rad_s",
    "rad_s_to_rpm",
]

ASSEMBLY_TEMPERATURE_K = 293.15


def rpm_to_rad_s(n_rpm: float) -> float:
    """Convert a speed in rev/min to rad/s."""
    return n_rpm * 2.0 * math.pi / 60.0


def rad_s_to_rpm(w: float) -> float:
    """Convert a speed in rad/s to rev/min."""
    return w * 60.0 / (2.0 * math.pi)


def check_range(name: str, value: float, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False, unit: str = "") -> None:
    """Raise ``ValueError`` naming ``name``, its ``value`` and the allowed range.

    ``lo``/``hi`` are inclusive unless ``lo_open``/``hi_open``. Non-finite values are
    always rejected.
    """
    u = f" {unit}" if unit else ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number") from None
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "+inf" if hi is None else f"{hi:g}"
    rng = f"{'(' if lo_open or lo is None else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"
    if not math.isfinite(v):
        raise ValueError(f"{name} = {value!r}{u} is not finite; allowed range {rng}{u}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(f"{name} = {v:g}{u} is out of range; allowed range {rng}{u}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ValueError(f"{name} = {v:g}{u} is out of range; allowed range {rng}{u}")


class _Validated:
    """Mixin: run ``_validate`` after construction; build from a (nested) dict."""

    def __post_init__(self) -> None:  # noqa: D105
        self._validate()

    def _validate(self) -> None:  # pragma: no cover - overridden
        pass

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (JSON-serialisable)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]):
        """Build from a dict; unknown keys raise ``ValueError`` naming the key."""
        names = {f.name: f for f in fields(cls)}
        kwargs = {}
        for k, v in d.items():
            if k not in names:
                raise ValueError(f"unknown parameter {cls.__name__}.{k}; known: {sorted(names)}")
            sub = _SUBTYPES.get((cls.__name__, k))
            kwargs[k] = sub.from_dict(v) if (sub is not None and isinstance(v, dict)) else v
        return cls(**kwargs)


@dataclass(frozen=True)
class Geometry(_Validated):
    """Ring and ball geometry at the assembly temperature (Table 2 and documented choices).

    Attributes (all lengths in m, angles in rad):
        outer_diameter: D, bearing outside diameter (Table 2: 47 mm).
        bore: d, bearing bore (Table 2: 20 mm).
        width: B, ring width (Table 2: 14 mm).
        ball_diameter: Dw (Table 2: 7.938 mm).
        n_balls: Z (Table 2: 10).
        pitch_diameter: d_m, diameter of the ball-centre circle (choice: (D + d) / 2).
        radial_clearance: Pd, diametral radial internal clearance (Table 2: 0.091 mm).
        f_inner, f_outer: groove curvature ratios r_groove / Dw (choice, see module doc).
        inner_land_diameter: the inner-ring shoulder that guides the cage (choice 28.5 mm).
        outer_land_diameter: outer-ring shoulder diameter (choice 40.0 mm).
        ball_diameter_deviation: per-ball deviations from Dw [m] (empty: all equal); used
            by the diagnosis catalogue (ball diameter variation).
    """

    outer_diameter: float = 47.0e-3
    bore: float = 20.0e-3
    width: float = 14.0e-3
    ball_diameter: float = 7.938e-3
    n_balls: int = 10
    pitch_diameter: float = 33.5e-3
    radial_clearance: float = 0.091e-3
    f_inner: float = 0.525
    f_outer: float = 0.536178
    inner_land_diameter: float = 28.5e-3
    outer_land_diameter: float = 40.0e-3
    ball_diameter_deviation: tuple[float, ...] = ()

    def _validate(self) -> None:
        check_range("geometry.bore", self.bore, 0.0, None, lo_open=True, unit="m")
        check_range("geometry.outer_diameter", self.outer_diameter, self.bore, None, lo_open=True, unit="m")
        check_range("geometry.width", self.width, 0.0, None, lo_open=True, unit="m")
        check_range("geometry.ball_diameter", self.ball_diameter, 0.0,
                    0.5 * (self.outer_diameter - self.bore), lo_open=True, hi_open=True, unit="m")
        check_range("geometry.pitch_diameter", self.pitch_diameter, self.bore + self.ball_diameter,
                    self.outer_diameter - self.ball_diameter, lo_open=True, hi_open=True, unit="m")
        if int(self.n_balls) != self.n_balls:
            raise ValueError(f"geometry.n_balls = {self.n_balls!r} must be an integer")
        # Balls must fit on the pitch circle: chord between neighbours > Dw.
        z_max = int(math.floor(math.pi / math.asin(min(1.0, self.ball_diameter / self.pitch_diameter))))
        check_range("geometry.n_balls", self.n_balls, 3, z_max, unit="balls (fit on the pitch circle)")
        check_range("geometry.radial_clearance", self.radial_clearance, 0.0, 0.1 * self.ball_diameter,
                    unit="m (diametral)")
        check_range("geometry.f_inner", self.f_inner, 0.5, 0.6, lo_open=True)
        check_range("geometry.f_outer", self.f_outer, 0.5, 0.6, lo_open=True)
        inner_race_d = self.pitch_diameter - self.ball_diameter - 0.5 * self.radial_clearance
        outer_race_d = self.pitch_diameter + self.ball_diameter + 0.5 * self.radial_clearance
        check_range("geometry.inner_land_diameter", self.inner_land_diameter, inner_race_d,
                    self.pitch_diameter, lo_open=True, hi_open=True, unit="m")
        check_range("geometry.outer_land_diameter", self.outer_land_diameter, self.pitch_diameter,
                    outer_race_d, lo_open=True, hi_open=True, unit="m")
        if self.ball_diameter_deviation:
            if len(self.ball_diameter_deviation) != self.n_balls:
                raise ValueError(
                    f"geometry.ball_diameter_deviation has {len(self.ball_diameter_deviation)} entries; "
                    f"expected n_balls = {self.n_balls} (or none)")
            for j, dev in enumerate(self.ball_diameter_deviation):
                check_range(f"geometry.ball_diameter_deviation[{j + 1}]", dev,
                            -0.01 * self.ball_diameter, 0.01 * self.ball_diameter, unit="m")

    # -- derived geometry ---------------------------------------------------------------
    @property
    def groove_center_distance(self) -> float:
        """A = (f_i + f_o - 1) Dw, distance between the groove curvature centres [m]."""
        return (self.f_inner + self.f_outer - 1.0) * self.ball_diameter

    @property
    def free_contact_angle(self) -> float:
        """Unloaded contact angle from the clearance [rad] (Harris & Kotzalas Eq. 2.27)."""
        c = 1.0 - self.radial_clearance / (2.0 * self.groove_center_distance)
        return math.acos(max(-1.0, min(1.0, c)))

    @property
    def inner_raceway_diameter(self) -> float:
        """Inner groove bottom diameter d_i = d_m - Dw - Pd/2 [m]."""
        return self.pitch_diameter - self.ball_diameter - 0.5 * self.radial_clearance

    @property
    def outer_raceway_diameter(self) -> float:
        """Outer groove bottom diameter d_o = d_m + Dw + Pd/2 [m]."""
        return self.pitch_diameter + self.ball_diameter + 0.5 * self.radial_clearance

    @property
    def gamma(self) -> float:
        """Dw cos(alpha0) / d_m (Harris), at the free contact angle."""
        return self.ball_diameter * math.cos(self.free_contact_angle) / self.pitch_diameter


@dataclass(frozen=True)
class Material(_Validated):
    """An isotropic elastic material (Table 3)."""

    name: str = "G95Cr18"
    elastic_modulus: float = 200.0e9  #: E [Pa]
    poisson_ratio: float = 0.28  #: nu [-]
    density: float = 7800.0  #: rho [kg/m^3]
    expansion_coefficient: float = 11.5e-6  #: linear thermal expansion [1/K]
    conductivity: float = 29.3  #: thermal conductivity [W/(m K)] (Table 3; not used by the dynamics)

    def _validate(self) -> None:
        check_range(f"{self.name}.elastic_modulus", self.elastic_modulus, 1e6, 2e12, unit="Pa")
        check_range(f"{self.name}.poisson_ratio", self.poisson_ratio, 0.0, 0.5, hi_open=True)
        check_range(f"{self.name}.density", self.density, 100.0, 25000.0, unit="kg/m^3")
        check_range(f"{self.name}.expansion_coefficient", self.expansion_coefficient, 0.0, 1e-3, unit="1/K")
        check_range(f"{self.name}.conductivity", self.conductivity, 0.0, None, lo_open=True, unit="W/(m K)")


def _steel() -> Material:
    return Material()


def _nylon66() -> Material:
    return Material(name="nylon66", elastic_modulus=2.83e9, poisson_ratio=0.4, density=1150.0,
                    expansion_coefficient=1.2e-6, conductivity=0.25)


@dataclass(frozen=True)
class Materials(_Validated):
    """Materials of rings, balls and cage (Table 3: G95Cr18 rings and balls, nylon 66 cage)."""

    rings: Material = field(default_factory=_steel)
    balls: Material = field(default_factory=_steel)
    cage: Material = field(default_factory=_nylon66)


@dataclass(frozen=True)
class Cage(_Validated):
    """Inner-ring guided nylon 66 cage with cylindrical pockets (Sections 3.2, 5.4-5.6).

    Attributes:
        pocket_clearance: C_p, diametral pocket gap = pocket diameter - Dw [m] (0.24 mm).
        guide_clearance: diametral guide gap = cage bore - inner land diameter [m] (0.40 mm).
        outer_diameter: cage outside diameter [m] (choice 38.5 mm).
        width: axial width [m] (choice 10 mm).
        land_width: axial length of the cage bore riding on the inner land [m] (choice 3 mm).
        mass, inertia_axial, inertia_transverse: 0 means "compute from the annulus minus the
            pockets" [kg, kg m^2].
        imbalance: cage mass-centre offset from its geometric centre [m] (diagnosis
            catalogue: cage mass imbalance; default 0).
        pocket_friction: Coulomb coefficient ball/pocket (MoS2-coated steel on nylon 66;
            choice 0.10, typical of dry nylon on steel at low temperature).
        land_friction: Coulomb coefficient cage bore/inner land (same pairing, 0.10).
        land_damping: linear squeeze damping between cage and land [N s/m] (catalogue
            "guide-land film or damping"; default 0: a dry solid-lubricated land).
        contact_damping_ratio: Hunt-Crossley style damping of pocket and land contacts,
            as a fraction of critical damping of the contact's own mode (choice 0.1).
    """

    pocket_clearance: float = 0.24e-3
    guide_clearance: float = 0.40e-3
    outer_diameter: float = 38.5e-3
    width: float = 10.0e-3
    land_width: float = 3.0e-3
    mass: float = 0.0
    inertia_axial: float = 0.0
    inertia_transverse: float = 0.0
    imbalance: float = 0.0
    pocket_friction: float = 0.10
    land_friction: float = 0.10
    land_damping: float = 0.0
    contact_damping_ratio: float = 0.10

    def _validate(self) -> None:
        check_range("cage.pocket_clearance", self.pocket_clearance, 0.0, 2.0e-3, lo_open=True, unit="m (diametral)")
        check_range("cage.guide_clearance", self.guide_clearance, 0.0, 3.0e-3, lo_open=True, unit="m (diametral)")
        check_range("cage.width", self.width, 1e-4, None, unit="m")
        check_range("cage.land_width", self.land_width, 1e-5, self.width, unit="m")
        check_range("cage.mass", self.mass, 0.0, None, unit="kg (0 = computed)")
        check_range("cage.inertia_axial", self.inertia_axial, 0.0, None, unit="kg m^2 (0 = computed)")
        check_range("cage.inertia_transverse", self.inertia_transverse, 0.0, None, unit="kg m^2 (0 = computed)")
        check_range("cage.imbalance", self.imbalance, 0.0, 1e-3, unit="m")
        check_range("cage.pocket_friction", self.pocket_friction, 0.0, 1.0)
        check_range("cage.land_friction", self.land_friction, 0.0, 1.0)
        check_range("cage.land_damping", self.land_damping, 0.0, 1e4, unit="N s/m")
        check_range("cage.contact_damping_ratio", self.contact_damping_ratio, 0.0, 2.0)


@dataclass(frozen=True)
class Traction(_Validated):
    """Ball-race traction options (Gupta law, Eq. 1-2; constants in :mod:`bearing_model.traction`).

    Attributes:
        scale: factor on the traction coefficient (catalogue "traction change"; 1 nominal).
        rolling_resistance: elastic-hysteresis loss factor alpha_h of the rolling
            resistance F_R = (3/16) alpha_h (b/R) Q (Johnson, Contact Mechanics Eq. 9.21);
            choice 0.02 for a soft MoS2 film on steel.
        strips: Gauss points along the contact ellipse major axis for the traction
            integration (spin and pivoting slip vary along it).
        slip_regularization: speed below which the slip direction is smoothed [m/s].
        extrapolation: "clamp" (coefficients held at the calibrated Wbar range ends outside
            the 70-390 N tribometer loads) or "power" (Eq. 2 power laws continued).
        slip_scale: stretch s of the traction curve along the sliding-speed axis [-]:
            mu(dU) of Eq. (1) is evaluated at dU / s, i.e. B -> B / s and C -> C / s, so the
            peak traction keeps its value and moves to s times its sliding speed, and the
            initial slope dmu/ddU changes by 1 / s (1 nominal: the curve as fitted to the
            ball-disc data). A change of the curve's shape, not its level (``scale``): the
            concealed-effect benchmark's truth differs from the nominal model in it.
    """

    scale: float = 1.0
    rolling_resistance: float = 0.02
    strips: int = 5
    slip_regularization: float = 1.0e-4
    extrapolation: str = "power"
    slip_scale: float = 1.0

    def _validate(self) -> None:
        check_range("traction.scale", self.scale, 0.0, 10.0)
        check_range("traction.rolling_resistance", self.rolling_resistance, 0.0, 1.0)
        check_range("traction.strips", self.strips, 1, 15, unit="points")
        if self.strips not in (1, 3, 5, 7, 9):
            raise ValueError(f"traction.strips = {self.strips!r}; allowed values 1, 3, 5, 7, 9")
        check_range("traction.slip_regularization", self.slip_regularization, 1e-8, 1e-1, unit="m/s")
        if self.extrapolation not in ("clamp", "power"):
            raise ValueError(f"traction.extrapolation = {self.extrapolation!r}; allowed 'clamp' or 'power'")
        check_range("traction.slip_scale", self.slip_scale, 0.2, 5.0)


@dataclass(frozen=True)
class Environment(_Validated):
    """Gas atmosphere and temperature.

    Attributes:
        temperature: operating temperature [K] (paper: -175 to -170 C; default -175 C).
        pressure: gas pressure [Pa] (choice: 1 atm).
        gas_molar_mass: [kg/mol] (N2 0.028014).
        gas_viscosity: dynamic viscosity [Pa s]; 0 means "N2 by Sutherland's law".
        drag_coefficient: ball drag coefficient C_D (choice 0.5, sphere at Re ~ 1e4).
        drag_scale: factor on all gas drag (catalogue "gas drag"; 1 nominal).
        gravity: gravitational acceleration [m/s^2]; 0 switches gravity off (default off,
            as the paper). Direction -y.
        thermal_contraction: contract dimensions from 20 C to ``temperature`` (Table 3).
    """

    temperature: float = 98.15
    pressure: float = 101325.0
    gas_molar_mass: float = 0.028014
    gas_viscosity: float = 0.0
    drag_coefficient: float = 0.5
    drag_scale: float = 1.0
    gravity: float = 0.0
    thermal_contraction: bool = True

    def _validate(self) -> None:
        check_range("environment.temperature", self.temperature, 4.0, 500.0, unit="K")
        check_range("environment.pressure", self.pressure, 0.0, 1e7, unit="Pa")
        check_range("environment.gas_molar_mass", self.gas_molar_mass, 1e-3, 0.5, unit="kg/mol")
        check_range("environment.gas_viscosity", self.gas_viscosity, 0.0, 1e-2, unit="Pa s")
        check_range("environment.drag_coefficient", self.drag_coefficient, 0.0, 5.0)
        check_range("environment.drag_scale", self.drag_scale, 0.0, 100.0)
        check_range("environment.gravity", self.gravity, 0.0, 100.0, unit="m/s^2")

    @property
    def gas_density(self) -> float:
        """Ideal-gas density p M / (R T) [kg/m^3] (N2 at 98 K, 1 atm: 3.48)."""
        return self.pressure * self.gas_molar_mass / (8.314462618 * self.temperature)

    @property
    def viscosity(self) -> float:
        """Gas dynamic viscosity [Pa s]: given, or N2 by Sutherland (mu0 1.663e-5 at 273 K, S 107 K)."""
        if self.gas_viscosity > 0.0:
            return self.gas_viscosity
        t = self.temperature
        return 1.663e-5 * (t / 273.15) ** 1.5 * (273.15 + 107.0) / (t + 107.0)


@dataclass(frozen=True)
class ModelOptions(_Validated):
    """Numerical model options.

    Attributes:
        race_contact_damping_ratio: damping of the ball-race normal contact as a fraction
            of critical for the ball on that contact (choice 0.05; a dry coated contact).
        inner_ring_mass: mass that the load-driven inner ring carries [kg] (choice: the
            7204 inner ring, 0.028 kg).
        inner_ring_inertia: transverse inertia for the tilt DOF [kg m^2] (choice 2.0e-6).
        free_tilt: integrate inner-ring tilts in the load-driven mode under the applied
            moment (default False: the tilts are held by the shaft, whose other support
            carries the moment). A single angular contact bearing has no first-order tilt
            stiffness about its pressure centre under pure thrust (all contact lines meet
            there), so a free ring drifts in tilt; with Fa 2000 N and Fr 800 N a free ring
            tilts 3.7 mrad and spreads the contact angles over 20-38 deg (Jones-Harris).
        max_penetration: divergence bound for any contact deflection [m].
        hertz_method: how the Hertz constants (K, a, b of each ball-race and ball-pocket
            contact) are computed from the curvatures: "exact" (the elliptic-integral
            solution, Harris & Kotzalas Eq. 6.24-6.44; default) or "hamrock_brewe" (the
            Hamrock & Brewe 1983 curve fits; for the 7204AC K +1.1 % inner and -0.4 % outer).
            Used by the dynamics and by its static start alike. The concealed-effect
            benchmark's truth differs from the nominal model in it (a contact-law form).
        inner_stiffness_scale, outer_stiffness_scale: factor on the load-deflection constant
            K of every ball-inner-race / ball-outer-race contact, Q = s K delta^1.5 [-]
            (default 1; the contact ellipse at a given load is kept). A contact-law
            tolerance: the modulus of the steel at the operating temperature is not in the
            paper (Table 3 gives one value; that of bearing steels rises by a few percent
            from 20 C to -175 C), the two Hertz solutions differ by about 1 % and the
            groove radii carry their manufacturing tolerance. The diagnosis's form
            tolerances use it. Used by the dynamics and by its static start alike.
    """

    race_contact_damping_ratio: float = 0.05
    inner_ring_mass: float = 0.028
    inner_ring_inertia: float = 2.0e-6
    free_tilt: bool = False
    max_penetration: float = 50.0e-6
    hertz_method: str = "exact"
    inner_stiffness_scale: float = 1.0
    outer_stiffness_scale: float = 1.0

    def _validate(self) -> None:
        check_range("model.race_contact_damping_ratio", self.race_contact_damping_ratio, 0.0, 2.0)
        check_range("model.inner_ring_mass", self.inner_ring_mass, 1e-4, 1e3, unit="kg")
        check_range("model.inner_ring_inertia", self.inner_ring_inertia, 1e-10, 1e2, unit="kg m^2")
        check_range("model.max_penetration", self.max_penetration, 1e-6, 1e-3, unit="m")
        check_range("model.inner_stiffness_scale", self.inner_stiffness_scale, 0.5, 2.0)
        check_range("model.outer_stiffness_scale", self.outer_stiffness_scale, 0.5, 2.0)
        if self.hertz_method not in ("exact", "hamrock_brewe"):
            raise ValueError(f"model.hertz_method = {self.hertz_method!r}; allowed 'exact' or 'hamrock_brewe'")


@dataclass(frozen=True)
class Imperfections(_Validated):
    """Departures from the ideal bearing (all zero by default; used by the diagnosis catalogue).

    Attributes:
        outer_waviness_amplitude: radial amplitude of outer-raceway waviness [m].
        outer_waviness_order: number of waves around the outer raceway [-].
        outer_defect_depth: depth of a localized outer-race defect (a dent) [m].
        outer_defect_angle: azimuth of the defect centre from +y towards +z [rad].
        outer_defect_width: angular half-width of the defect [rad].
        outer_misalignment_y, outer_misalignment_z: static tilt of the outer ring about the
            y and z axes [rad].
    """

    outer_waviness_amplitude: float = 0.0
    outer_waviness_order: int = 0
    outer_defect_depth: float = 0.0
    outer_defect_angle: float = 0.0
    outer_defect_width: float = 0.02
    outer_misalignment_y: float = 0.0
    outer_misalignment_z: float = 0.0

    def _validate(self) -> None:
        check_range("imperfections.outer_waviness_amplitude", self.outer_waviness_amplitude, 0.0, 20e-6, unit="m")
        check_range("imperfections.outer_waviness_order", self.outer_waviness_order, 0, 200)
        check_range("imperfections.outer_defect_depth", self.outer_defect_depth, 0.0, 50e-6, unit="m")
        check_range("imperfections.outer_defect_angle", self.outer_defect_angle, -2 * math.pi, 2 * math.pi, unit="rad")
        check_range("imperfections.outer_defect_width", self.outer_defect_width, 1e-4, 1.0, unit="rad")
        check_range("imperfections.outer_misalignment_y", self.outer_misalignment_y, -5e-3, 5e-3, unit="rad")
        check_range("imperfections.outer_misalignment_z", self.outer_misalignment_z, -5e-3, 5e-3, unit="rad")

    @property
    def active(self) -> bool:
        """True when any outer-ring imperfection is switched on."""
        return bool(self.outer_waviness_amplitude > 0 and self.outer_waviness_order > 0) or \
            self.outer_defect_depth > 0 or self.outer_misalignment_y != 0 or self.outer_misalignment_z != 0


@dataclass(frozen=True)
class BearingSpec(_Validated):
    """Everything about the bearing and its surroundings that does not change during a run."""

    geometry: Geometry = field(default_factory=Geometry)
    materials: Materials = field(default_factory=Materials)
    cage: Cage = field(default_factory=Cage)
    traction: Traction = field(default_factory=Traction)
    environment: Environment = field(default_factory=Environment)
    model: ModelOptions = field(default_factory=ModelOptions)
    imperfections: Imperfections = field(default_factory=Imperfections)

    def _validate(self) -> None:
        g, c = self.geometry, self.cage
        bore = g.inner_land_diameter + c.guide_clearance
        # The cage ring must fit between the lands and carry the pocket circle.
        check_range("cage.outer_diameter", c.outer_diameter, g.pitch_diameter + 0.5 * (g.ball_diameter) * 0.5,
                    g.outer_land_diameter, hi_open=True, unit="m")
        check_range("cage.guide_clearance", c.guide_clearance, 0.0,
                    g.pitch_diameter - 0.5 * g.ball_diameter - g.inner_land_diameter, lo_open=True,
                    unit="m (diametral; cage bore = inner land + gap must stay inside the ball circle)")
        if bore >= c.outer_diameter:
            raise ValueError(f"cage bore {bore:g} m (inner land + guide gap) >= cage.outer_diameter "
                             f"{c.outer_diameter:g} m; allowed: bore < outer diameter")
        check_range("cage.pocket_clearance", c.pocket_clearance, 0.0,
                    0.5 * (math.pi * g.pitch_diameter / g.n_balls - g.ball_diameter), lo_open=True,
                    unit="m (diametral; pockets must not merge on the pitch circle)")

    def replace(self, **changes: Any) -> "BearingSpec":
        """Copy with dotted-path changes, e.g. ``spec.replace(**{"cage.pocket_clearance": 3e-4})``."""
        groups: dict[str, dict[str, Any]] = {}
        for path, value in changes.items():
            group, _, name = path.partition(".")
            if not name or group not in {f.name for f in fields(self)}:
                raise ValueError(f"unknown parameter path {path!r}; expected '<group>.<name>' with group in "
                                 f"{[f.name for f in fields(self)]}")
            groups.setdefault(group, {})[name] = value
        new = {}
        for group, vals in groups.items():
            obj = getattr(self, group)
            known = {f.name for f in fields(obj)}
            for k in vals:
                if k not in known and group != "materials":
                    raise ValueError(f"unknown parameter {group}.{k}; known: {sorted(known)}")
            if group == "materials":
                sub = {}
                for k, v in vals.items():
                    part, _, attr = k.partition(".")
                    if part not in ("rings", "balls", "cage") or not attr:
                        raise ValueError(f"unknown parameter materials.{k}; expected materials.<rings|balls|cage>.<field>")
                    sub.setdefault(part, {})[attr] = v
                new[group] = dataclasses.replace(obj, **{p: dataclasses.replace(getattr(obj, p), **a)
                                                         for p, a in sub.items()})
            else:
                new[group] = dataclasses.replace(obj, **vals)
        return dataclasses.replace(self, **new)


_SUBTYPES = {
    ("BearingSpec", "geometry"): Geometry,
    ("BearingSpec", "materials"): Materials,
    ("BearingSpec", "cage"): Cage,
    ("BearingSpec", "traction"): Traction,
    ("BearingSpec", "environment"): Environment,
    ("BearingSpec", "model"): ModelOptions,
    ("BearingSpec", "imperfections"): Imperfections,
    ("Materials", "rings"): Material,
    ("Materials", "balls"): Material,
    ("Materials", "cage"): Material,
}


@dataclass(frozen=True)
class OperatingPoint(_Validated):
    """Operating point (Section 5: 20,000 r/min, Fa 2000 N, Fr 800 N for the reference case).

    Attributes:
        shaft_speed: inner-ring angular speed [rad/s] (outer ring fixed).
        axial_load: Fa on the inner ring along +x [N].
        radial_load: Fr on the inner ring along +y [N].
        moment_load: tilting moment on the inner ring about z [N m] (default 0).
    """

    shaft_speed: float = rpm_to_rad_s(20000.0)
    axial_load: float = 2000.0
    radial_load: float = 800.0
    moment_load: float = 0.0

    def _validate(self) -> None:
        check_range("operating.shaft_speed", self.shaft_speed, 0.0, rpm_to_rad_s(60000.0), unit="rad/s")
        check_range("operating.axial_load", self.axial_load, 1.0, 20000.0, unit="N (the single ACBB needs a thrust)")
        check_range("operating.radial_load", self.radial_load, 0.0, 20000.0, unit="N")
        check_range("operating.moment_load", self.moment_load, -500.0, 500.0, unit="N m")

    @classmethod
    def from_rpm(cls, n_rpm: float, axial_load: float, radial_load: float = 0.0, moment_load: float = 0.0):
        """Build from a speed in rev/min."""
        check_range("operating.shaft_speed_rpm", n_rpm, 0.0, 60000.0, unit="r/min")
        return cls(rpm_to_rad_s(n_rpm), axial_load, radial_load, moment_load)
