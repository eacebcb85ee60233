"""Model assembly: from a :class:`BearingSpec` and an :class:`OperatingPoint` to kernel arrays.

:func:`assemble` turns the frozen parameter objects into the packed float64 arrays that the
numba kernels read (layout in :mod:`bearing_model.state`): contact constants from
:mod:`bearing_model.hertz`, the traction law from :mod:`bearing_model.traction`, masses and
inertias, gas properties, and the Gauss points for the traction integration. Everything is
computed at the operating temperature (:mod:`bearing_model.thermal`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import state as S
from .hertz import ball_pocket_constants, ball_race_constants, effective_modulus
from .parameters import BearingSpec, OperatingPoint
from .thermal import at_operating_temperature
from .kernels import traction_table
from .traction import TractionLaw, default_traction_law

__all__ = ["Model", "assemble", "cage_mass_properties", "gauss_strips"]


def gauss_strips(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points t_k on [-1, 1] along the ellipse major axis and the load share
    of each strip, proportional to the Hertz line load (1 - t^2) (normalised to sum 1)."""
    t, w = np.polynomial.legendre.leggauss(n)
    share = 0.75 * (1.0 - t * t) * w if n > 1 else np.ones(1)
    return t.astype(np.float64), (share / share.sum()).astype(np.float64)


def cage_mass_properties(spec: BearingSpec) -> tuple[float, float, float]:
    """Mass [kg], axial and transverse inertia [kg m^2] of the cage: an annulus (bore = inner
    land + guide gap, outside diameter, width) minus Z cylindrical pockets of diameter
    Dw + pocket gap through the radial wall. Values given in the spec take precedence."""
    g, c = spec.geometry, spec.cage
    ri = 0.5 * (g.inner_land_diameter + c.guide_clearance)
    ro = 0.5 * c.outer_diameter
    w = c.width
    rho = spec.materials.cage.density
    dp = g.ball_diameter + c.pocket_clearance
    v_ring = math.pi * (ro * ro - ri * ri) * w
    v_pockets = g.n_balls * math.pi * 0.25 * dp * dp * (ro - ri)
    m = rho * (v_ring - v_pockets)
    frac = m / (rho * v_ring)
    ix = frac * rho * v_ring * 0.5 * (ro * ro + ri * ri)
    it = frac * rho * v_ring * (0.25 * (ro * ro + ri * ri) + w * w / 12.0)
    return (c.mass or m, c.inertia_axial or ix, c.inertia_transverse or it)


@dataclass(frozen=True)
class Model:
    """Packed arrays for the kernels plus the operating-temperature spec they came from."""

    spec: BearingSpec          #: the spec at operating temperature
    P: np.ndarray              #: packed scalar parameters (state.P)
    BP: np.ndarray             #: per-ball radius, mass, inertia, pocket cos/sin (Z, 5)
    GN: np.ndarray             #: Gauss points along the major axis
    GW: np.ndarray             #: load share per Gauss point
    TL: np.ndarray             #: Eq. (2) coefficient tables of the race contacts (kernels.traction_table),
    #: with Traction.slip_scale applied (B and C divided by it)
    law: TractionLaw           #: the Eq. (2) law as fitted (its scale inside TL; slip_scale is not in it)

    @property
    def n_balls(self) -> int:
        """Number of balls Z."""
        return int(self.P[S.P["Z"]])

    def epicyclic_cage_speed(self, omega_i: float | None = None) -> float:
        """Pure-rolling cage speed (omega_i / 2)(1 - gamma) [rad/s], outer ring fixed."""
        g = self.spec.geometry
        w = self.P[S.P["omega_i"]] if omega_i is None else omega_i
        return 0.5 * w * (1.0 - g.gamma)


def assemble(spec: BearingSpec, op: OperatingPoint, mode: str = "load",
             law: TractionLaw | None = None) -> Model:
    """Build the kernel arrays for ``spec`` at ``op``.

    ``mode`` is "load" (inner ring integrated under the applied loads) or "displacement"
    (inner-ring motion imposed, reactions returned).
    """
    if mode not in ("load", "displacement"):
        raise ValueError(f"mode = {mode!r}; allowed 'load' or 'displacement'")
    hot = at_operating_temperature(spec)
    g, c, m, tr, env, mo, imp = hot.geometry, hot.cage, hot.materials, hot.traction, hot.environment, \
        hot.model, hot.imperfections
    z = g.n_balls
    dw = g.ball_diameter
    alpha0 = g.free_contact_angle
    gamma = g.gamma
    e_rb = effective_modulus(m.rings.elastic_modulus, m.rings.poisson_ratio,
                             m.balls.elastic_modulus, m.balls.poisson_ratio)
    e_cb = effective_modulus(m.cage.elastic_modulus, m.cage.poisson_ratio,
                             m.balls.elastic_modulus, m.balls.poisson_ratio)
    e_cr = effective_modulus(m.cage.elastic_modulus, m.cage.poisson_ratio,
                             m.rings.elastic_modulus, m.rings.poisson_ratio)
    ci = ball_race_constants(dw, g.f_inner, gamma, "inner", e_rb, mo.hertz_method, mo.inner_stiffness_scale)
    co = ball_race_constants(dw, g.f_outer, gamma, "outer", e_rb, mo.hertz_method, mo.outer_stiffness_scale)
    cp = ball_pocket_constants(dw, dw + c.pocket_clearance, e_cb, mo.hertz_method)
    if law is None:
        law = default_traction_law()
    law = law.replace(extrapolation=tr.extrapolation)
    # Eq. (2) is dimensionless: each bearing contact uses its own E* R^2 with R = 1/Sum_rho,
    # the same definition as the tribometer's equivalent radius (traction module).
    # The law's Wbar interval is kept as calibrated.
    # mass from the assembly-temperature cage (conserved on cooling), inertias from the
    # contracted dimensions
    mc = cage_mass_properties(spec)[0]
    _, icx, ict = cage_mass_properties(hot)
    m_hot = cage_mass_properties(hot)[0]
    if spec.cage.mass == 0.0 and m_hot > 0.0:
        icx *= mc / m_hot if spec.cage.inertia_axial == 0.0 else 1.0
        ict *= mc / m_hot if spec.cage.inertia_transverse == 0.0 else 1.0
    n = len(S.P)
    P = np.zeros(n)

    def put(name: str, value: float) -> None:
        P[S.P[name]] = float(value)

    A = g.groove_center_distance
    put("Z", z)
    put("mode", 0.0 if mode == "load" else 1.0)
    put("omega_i", op.shaft_speed)
    put("Fa", op.axial_load)
    put("Fr", op.radial_load)
    put("Mz_applied", op.moment_load)
    put("x_ci", A * math.sin(alpha0))
    put("R_ci", 0.5 * g.inner_raceway_diameter + g.f_inner * dw)
    put("r_gi", g.f_inner * dw)
    put("R_co", 0.5 * g.outer_raceway_diameter - g.f_outer * dw)
    put("r_go", g.f_outer * dw)
    put("K_i", ci.K)
    put("K_o", co.K)
    put("Kc3_i", ci.K ** (1.0 / 3.0))
    put("Kc3_o", co.K ** (1.0 / 3.0))
    put("acoef_i", ci.a_coef)
    put("bcoef_i", ci.b_coef)
    put("acoef_o", co.a_coef)
    put("bcoef_o", co.b_coef)
    put("Rd_i", 2.0 * g.f_inner * dw / (2.0 * g.f_inner + 1.0))
    put("Rd_o", 2.0 * g.f_outer * dw / (2.0 * g.f_outer + 1.0))
    put("Rx_i", ci.Rx)
    put("Rx_o", co.Rx)
    put("wbar_i", e_rb / ci.Sum_rho ** 2)
    put("wbar_o", e_rb / co.Sum_rho ** 2)
    TL = traction_table(np.asarray(law.to_array(), dtype=np.float64), e_rb / ci.Sum_rho ** 2,
                        e_rb / co.Sum_rho ** 2)
    if tr.slip_scale != 1.0:
        # the curve stretched along dU (Traction.slip_scale): (A + B dU/s) exp(-C dU/s) + D
        TL[:, :, 1] /= tr.slip_scale
        TL[:, :, 2] /= tr.slip_scale
    put("zeta_race", mo.race_contact_damping_ratio)
    put("mu_scale", tr.scale)  # law.scale is inside the table
    put("rr_alpha", tr.rolling_resistance)
    put("slip_reg", tr.slip_regularization)
    put("n_strips", tr.strips)
    put("m_c", mc)
    put("Icx", icx)
    put("Ict", ict)
    put("r_pocket_c", 0.5 * g.pitch_diameter)
    put("R_pocket", 0.5 * (dw + c.pocket_clearance))
    put("K_p", cp.K)
    put("zeta_pocket", c.contact_damping_ratio)
    put("mu_pocket", c.pocket_friction)
    put("v_reg_pocket", 0.05)
    put("R_land", 0.5 * g.inner_land_diameter)
    put("R_cage_bore", 0.5 * (g.inner_land_diameter + c.guide_clearance))
    put("k_land", 0.25 * math.pi * e_cr * c.land_width)
    put("zeta_land", c.contact_damping_ratio)
    put("mu_land", c.land_friction)
    put("c_land_squeeze", c.land_damping)
    put("cage_imbalance", c.imbalance)
    put("R_cage_out", 0.5 * c.outer_diameter)
    put("cage_width", c.width)
    put("m_r", mo.inner_ring_mass)
    put("Irt", mo.inner_ring_inertia)
    put("Irp", 2.0 * mo.inner_ring_inertia)
    put("free_tilt", 1.0 if mo.free_tilt else 0.0)
    put("rho_gas", env.gas_density)
    put("mu_gas", env.viscosity)
    put("Cd", env.drag_coefficient)
    put("drag_scale", env.drag_scale)
    put("g", env.gravity)
    put("imp_active", 1.0 if imp.active else 0.0)
    put("wav_amp", imp.outer_waviness_amplitude if imp.outer_waviness_order > 0 else 0.0)
    put("wav_order", imp.outer_waviness_order)
    put("def_depth", imp.outer_defect_depth)
    put("def_angle", imp.outer_defect_angle)
    put("def_width", imp.outer_defect_width)
    put("mis_y", imp.outer_misalignment_y)
    put("mis_z", imp.outer_misalignment_z)
    put("max_pen", mo.max_penetration)
    BP = np.zeros((z, S.NBP))
    devs = g.ball_diameter_deviation or (0.0,) * z
    cold = spec.geometry
    devs_cold = cold.ball_diameter_deviation or (0.0,) * z
    rho_b = m.balls.density
    for j in range(z):
        d = dw + devs[j]
        # mass is conserved on cooling: from the assembly-temperature diameter and density
        d_cold = cold.ball_diameter + devs_cold[j]
        mb = rho_b * math.pi * d_cold ** 3 / 6.0
        BP[j, S.BP_R] = 0.5 * d
        BP[j, S.BP_M] = mb
        BP[j, S.BP_J] = 0.1 * mb * d * d
        BP[j, S.BP_COS] = math.cos(2.0 * math.pi * j / z)
        BP[j, S.BP_SIN] = math.sin(2.0 * math.pi * j / z)
    GN, GW = gauss_strips(tr.strips)
    return Model(spec=hot, P=P, BP=BP, GN=GN, GW=GW, TL=TL, law=law)
