"""Parameter validation, thermal contraction and the derived free contact angle.

Every rejected parameter must raise ``ValueError`` with a message that names the parameter,
the offending value and the allowed range (or the allowed values), so that a user can fix
the input without reading the code. The thermal and contact-angle checks are against hand
computations from the formulas of the paper's Table 3 and Harris & Kotzalas Eq. 2.27.
"""
from __future__ import annotations

import math
import re

import pytest

from bearing_model import BearingSpec, OperatingPoint
from bearing_model.parameters import ASSEMBLY_TEMPERATURE_K, Geometry, Traction
from bearing_model.thermal import at_operating_temperature


def _raises(fn, *fragments: str) -> str:
    """Call ``fn``; it must raise ValueError whose message contains every fragment."""
    with pytest.raises(ValueError) as ei:
        fn()
    msg = str(ei.value)
    for frag in fragments:
        assert frag in msg, f"message {msg!r} does not contain {frag!r}"
    return msg


def _has_range(msg: str) -> None:
    """The message states an interval like '[0, 0.0007938]' or '(0, 0.001]'."""
    assert re.search(r"[\[(]\s*-?[\d.e+-]+|inf", msg) and "range" in msg, msg


# ------------------------------------------------------------------------------------------
# rejected inputs
# ------------------------------------------------------------------------------------------
def test_negative_radial_clearance_rejected():
    msg = _raises(lambda: Geometry(radial_clearance=-1e-5), "geometry.radial_clearance", "-1e-05")
    _has_range(msg)


def test_cage_outside_diameter_beyond_outer_land_rejected():
    # outer land 40 mm: a 41 mm cage does not fit between the lands
    msg = _raises(lambda: BearingSpec().replace(**{"cage.outer_diameter": 41e-3}), "cage.outer_diameter", "0.041")
    _has_range(msg)
    assert "0.04)" in msg  # the open upper bound is the outer land diameter


def test_cage_bore_beyond_ball_circle_rejected():
    # inner land 28.5 mm + 3 mm guide gap = 31.5 mm bore > d_m - Dw/2 = 29.53 mm
    msg = _raises(lambda: BearingSpec().replace(**{"cage.guide_clearance": 3e-3}), "cage.guide_clearance", "0.003")
    _has_range(msg)


def test_too_many_balls_rejected():
    # chord between neighbours must exceed Dw: Z_max = floor(pi / asin(Dw / d_m)) = 13
    z_max = math.floor(math.pi / math.asin(7.938e-3 / 33.5e-3))
    assert z_max == 13
    msg = _raises(lambda: Geometry(n_balls=z_max + 1), "geometry.n_balls", str(z_max + 1))
    _has_range(msg)
    assert f"{z_max}]" in msg
    Geometry(n_balls=z_max)  # the largest that fits is accepted


def test_pocket_gap_too_large_rejected():
    # pockets merge when Dw + gap exceeds ... the documented bound 0.5 (pi d_m / Z - Dw) = 1.293 mm
    bound = 0.5 * (math.pi * 33.5e-3 / 10 - 7.938e-3)
    msg = _raises(lambda: BearingSpec().replace(**{"cage.pocket_clearance": 2e-3}), "cage.pocket_clearance", "0.002")
    _has_range(msg)
    assert f"{bound:g}" in msg
    BearingSpec().replace(**{"cage.pocket_clearance": 0.99 * bound})


@pytest.mark.parametrize("strips", [0, 4, 21])
def test_bad_traction_strips_rejected(strips):
    msg = _raises(lambda: Traction(strips=strips), "traction.strips", str(strips))
    assert "allowed" in msg


@pytest.mark.parametrize("path,value,fragments", [
    ("traction.slip_scale", 0.0, ("traction.slip_scale", "0", "[0.2, 5]")),
    ("traction.slip_scale", float("inf"), ("traction.slip_scale", "inf")),
    ("model.hertz_method", "hamrock", ("model.hertz_method", "'hamrock'", "'exact' or 'hamrock_brewe'")),
    ("model.inner_stiffness_scale", 0.4, ("model.inner_stiffness_scale", "0.4", "[0.5, 2]")),
    ("model.outer_stiffness_scale", 2.5, ("model.outer_stiffness_scale", "2.5", "[0.5, 2]")),
])
def test_bad_form_options_rejected(path, value, fragments):
    _raises(lambda: BearingSpec().replace(**{path: value}), *fragments)


@pytest.mark.parametrize("path", ["cage.pocket_gap", "cagex.pocket_clearance", "pocket_clearance",
                                  "materials.ring.density"])
def test_unknown_dotted_path_rejected(path):
    msg = _raises(lambda: BearingSpec().replace(**{path: 1e-4}))
    # the message names what was asked for and what is known
    leaf = path.split(".")[-1] if path.startswith("cage.") else path.split(".")[0]
    assert leaf in msg, msg
    assert "known" in msg or "expected" in msg, msg


def test_dotted_path_replace_applies_value():
    s = BearingSpec().replace(**{"cage.pocket_clearance": 3e-4, "materials.cage.density": 1200.0})
    assert s.cage.pocket_clearance == 3e-4
    assert s.materials.cage.density == 1200.0
    assert BearingSpec().cage.pocket_clearance == 0.24e-3  # the original is untouched


@pytest.mark.parametrize("kwargs,name,value", [
    ({"shaft_speed": -1.0}, "operating.shaft_speed", "-1"),
    ({"shaft_speed": 7000.0}, "operating.shaft_speed", "7000"),
    ({"axial_load": 0.0}, "operating.axial_load", "0"),
    ({"radial_load": -5.0}, "operating.radial_load", "-5"),
    ({"moment_load": 900.0}, "operating.moment_load", "900"),
    ({"moment_load": float("nan")}, "operating.moment_load", "nan"),
])
def test_operating_point_out_of_range(kwargs, name, value):
    msg = _raises(lambda: OperatingPoint(**kwargs), name, value)
    _has_range(msg)


def test_operating_point_rpm_out_of_range():
    msg = _raises(lambda: OperatingPoint.from_rpm(70000, 2000.0), "shaft_speed_rpm", "70000")
    _has_range(msg)


# ------------------------------------------------------------------------------------------
# thermal contraction (Table 3 coefficients), by hand
# ------------------------------------------------------------------------------------------
def test_thermal_contraction_against_hand_computation():
    spec = BearingSpec()
    g, c = spec.geometry, spec.cage
    dT = spec.environment.temperature - ASSEMBLY_TEMPERATURE_K
    assert dT == pytest.approx(-195.0)
    a_steel = 11.5e-6  # Table 3, G95Cr18
    a_nylon = 1.2e-6   # Table 3, nylon 66 (as printed)
    assert spec.materials.rings.expansion_coefficient == a_steel
    assert spec.materials.balls.expansion_coefficient == a_steel
    assert spec.materials.cage.expansion_coefficient == a_nylon
    hot = at_operating_temperature(spec)
    # guide gap: nylon bore (land + gap) contracts little, steel land contracts more
    bore_hot = (28.5e-3 + 0.40e-3) * (1.0 + a_nylon * dT)
    land_hot = 28.5e-3 * (1.0 + a_steel * dT)
    gap_hand = bore_hot - land_hot  # 0.45715 mm
    assert hot.cage.guide_clearance == pytest.approx(gap_hand, rel=1e-9)
    assert hot.cage.guide_clearance > c.guide_clearance  # grows when cooled
    assert gap_hand == pytest.approx(0.45715e-3, abs=1e-8)
    # radial clearance: raceway diameters and balls all steel -> Pd (1 + a dT)
    d_i = (33.5e-3 - 7.938e-3 - 0.5 * 0.091e-3) * (1.0 + a_steel * dT)
    d_o = (33.5e-3 + 7.938e-3 + 0.5 * 0.091e-3) * (1.0 + a_steel * dT)
    dw = 7.938e-3 * (1.0 + a_steel * dT)
    pd_hand = d_o - d_i - 2.0 * dw
    assert pd_hand == pytest.approx(0.091e-3 * (1.0 + a_steel * dT), rel=1e-9)
    assert hot.geometry.radial_clearance == pytest.approx(pd_hand, rel=1e-7)
    assert hot.geometry.radial_clearance < g.radial_clearance  # shrinks when cooled
    # pocket gap: nylon pocket diameter minus steel ball
    pocket_hand = (7.938e-3 + 0.24e-3) * (1.0 + a_nylon * dT) - dw
    assert hot.cage.pocket_clearance == pytest.approx(pocket_hand, rel=1e-9)
    assert hot.cage.pocket_clearance > c.pocket_clearance
    # pitch diameter and ball contract with the steel
    assert hot.geometry.pitch_diameter == pytest.approx(33.5e-3 * (1.0 + a_steel * dT), rel=1e-12)
    assert hot.geometry.ball_diameter == pytest.approx(dw, rel=1e-12)
    # never contracted twice
    assert at_operating_temperature(hot) is hot


def test_thermal_contraction_off_is_identity():
    spec = BearingSpec().replace(**{"environment.thermal_contraction": False})
    assert at_operating_temperature(spec) is spec


def test_free_contact_angle_25deg_closed_form():
    g = Geometry()
    A = (g.f_inner + g.f_outer - 1.0) * g.ball_diameter
    a0 = math.acos(1.0 - g.radial_clearance / (2.0 * A))  # Harris & Kotzalas Eq. 2.27
    assert math.degrees(a0) == pytest.approx(25.0, abs=2e-3)
    assert g.free_contact_angle == pytest.approx(a0, rel=1e-12)
    # a larger clearance gives a larger free contact angle (fixed grooves)
    g2 = Geometry(radial_clearance=0.12e-3)
    assert g2.free_contact_angle > g.free_contact_angle
    assert g2.free_contact_angle == pytest.approx(math.acos(1.0 - 0.12e-3 / (2.0 * A)), rel=1e-12)
    # contracted geometry: same coefficient for rings and balls keeps the angle (A and Pd scale alike)
    hot = at_operating_temperature(BearingSpec()).geometry
    assert math.degrees(hot.free_contact_angle) == pytest.approx(math.degrees(a0), abs=1e-3)
