"""Dimensions at the operating temperature (thermal contraction from assembly).

Every length of the spec is given at the assembly temperature (20 C, 293.15 K). At the
operating temperature T each part contracts freely with its own linear expansion
coefficient c_l (Table 3): L(T) = L_20 (1 + c_l (T - 293.15 K)). Rings and balls are
G95Cr18 (11.5e-6 /K), the cage nylon 66 (1.2e-6 /K as Table 3 prints it).

Consequences at -175 C (Delta T = -195 K) for the defaults, computed by this module:
the radial internal clearance shrinks with the steel (0.091 -> 0.0908 mm); the guide gap
*grows* (steel land shrinks 0.064 mm, nylon bore 0.007 mm: 0.40 -> 0.457 mm); the pocket
gap grows (0.24 -> 0.256 mm). Uniform free contraction is assumed: no fits, no
temperature gradients (the paper gives none).
"""
from __future__ import annotations

import dataclasses

from .parameters import ASSEMBLY_TEMPERATURE_K, BearingSpec

__all__ = ["at_operating_temperature", "refusal_when_cold", "ASSEMBLY_TEMPERATURE_K"]


def _scale(value: float, alpha: float, dT: float) -> float:
    return value * (1.0 + alpha * dT)


def at_operating_temperature(spec: BearingSpec) -> BearingSpec:
    """Return the spec with geometry and cage contracted to ``spec.environment.temperature``.

    The returned spec has ``environment.thermal_contraction = False`` so that it is never
    contracted twice. With the option off the spec is returned unchanged.
    """
    env = spec.environment
    if not env.thermal_contraction:
        return spec
    dT = env.temperature - ASSEMBLY_TEMPERATURE_K
    a_r = spec.materials.rings.expansion_coefficient
    a_b = spec.materials.balls.expansion_coefficient
    a_c = spec.materials.cage.expansion_coefficient
    g, c = spec.geometry, spec.cage
    dw = _scale(g.ball_diameter, a_b, dT)
    # Raceway diameters contract with the rings, the balls with their own coefficient.
    d_i = _scale(g.inner_raceway_diameter, a_r, dT)
    d_o = _scale(g.outer_raceway_diameter, a_r, dT)
    pd = d_o - d_i - 2.0 * dw
    dm = 0.5 * (d_i + d_o)
    land_i = _scale(g.inner_land_diameter, a_r, dT)
    geometry = dataclasses.replace(
        g,
        outer_diameter=_scale(g.outer_diameter, a_r, dT),
        bore=_scale(g.bore, a_r, dT),
        width=_scale(g.width, a_r, dT),
        ball_diameter=dw,
        pitch_diameter=dm,
        radial_clearance=pd,
        # groove radii contract with the rings: f = r_groove / Dw changes slightly
        f_inner=g.f_inner * (1.0 + a_r * dT) / (1.0 + a_b * dT),
        f_outer=g.f_outer * (1.0 + a_r * dT) / (1.0 + a_b * dT),
        inner_land_diameter=land_i,
        outer_land_diameter=_scale(g.outer_land_diameter, a_r, dT),
        ball_diameter_deviation=tuple(_scale(x, a_b, dT) for x in g.ball_diameter_deviation),
    )
    pocket_d = _scale(g.ball_diameter + c.pocket_clearance, a_c, dT)
    cage_bore = _scale(g.inner_land_diameter + c.guide_clearance, a_c, dT)
    cage = dataclasses.replace(
        c,
        pocket_clearance=pocket_d - dw,
        guide_clearance=cage_bore - land_i,
        outer_diameter=_scale(c.outer_diameter, a_c, dT),
        width=_scale(c.width, a_c, dT),
        land_width=_scale(c.land_width, a_c, dT),
    )
    environment = dataclasses.replace(env, thermal_contraction=False)
    return dataclasses.replace(spec, geometry=geometry, cage=cage, environment=environment)


def refusal_when_cold(spec: BearingSpec) -> str | None:
    """The parameter check's message when ``spec``, contracted to its operating temperature
    (:func:`at_operating_temperature`), leaves a valid range (a cage-guide clearance closed
    by the cage's contraction, say); None when the engine accepts it."""
    try:
        at_operating_temperature(spec)
    except ValueError as e:
        return str(e)
    return None
