"""The dynamics kernel's tabulated Eq. (2) coefficients against the traction module's law."""
import numpy as np
import pytest

from bearing_model import BearingSpec, OperatingPoint
from bearing_model import state as S
from bearing_model.kernels import _traction_coeffs
from bearing_model.model import assemble


@pytest.mark.parametrize("extrapolation", ["power", "clamp"])
def test_kernel_table_matches_the_law(extrapolation):
    """A, B, C, D from the kernel's q = Q^(1/3) table equal TractionLaw.coefficients_at_wbar at
    the contact's own Wbar = Q / (E* R^2), within 1e-4 relative for 0.1 N <= Q <= 10 kN, for
    both race contacts (the interpolation error bound of the table is 4e-5)."""
    spec = BearingSpec().replace(**{"traction.extrapolation": extrapolation})
    m = assemble(spec, OperatingPoint())
    law = m.law
    for c, key in ((0, "wbar_i"), (1, "wbar_o")):
        wbar = m.P[S.P[key]]
        for Q in np.geomspace(0.1, 1e4, 97):
            got = np.array(_traction_coeffs(Q ** (1.0 / 3.0), c, m.TL))
            ref = np.array(law.coefficients_at_wbar(Q / wbar), dtype=float)
            np.testing.assert_allclose(got, ref, rtol=1e-4, atol=0.0, err_msg=f"contact {c}, Q = {Q} N")


@pytest.mark.parametrize("s", [0.8, 1.25])
def test_slip_scale_stretches_the_curve_along_the_sliding_speed(s):
    """traction.slip_scale s: the kernel's mu at s dU equals the nominal kernel's mu at dU for
    every load and sliding speed (Eq. 1 with B/s, C/s), so the peak keeps its value and moves
    to s times its sliding speed; A and D, the level, are unchanged."""
    from bearing_model.traction import mu_from_coeffs

    nom = assemble(BearingSpec(), OperatingPoint())
    st = assemble(BearingSpec().replace(**{"traction.slip_scale": s}), OperatingPoint())
    du = np.linspace(0.0, 3.0, 601)
    for c in (0, 1):
        for Q in (50.0, 300.0, 900.0):
            cn = _traction_coeffs(Q ** (1.0 / 3.0), c, nom.TL)
            cs = _traction_coeffs(Q ** (1.0 / 3.0), c, st.TL)
            assert cs[0] == cn[0] and cs[3] == cn[3]
            mn = np.array([mu_from_coeffs(u, *cn) for u in du])
            ms = np.array([mu_from_coeffs(s * u, *cs) for u in du])
            np.testing.assert_allclose(ms, mn, rtol=1e-12, atol=1e-15)
            # the peak: same value, at s times the sliding speed (to the grid step)
            fine = np.linspace(0.0, 3.0 * s, 6001)
            ms_f = np.array([mu_from_coeffs(u, *cs) for u in fine])
            assert ms_f.max() == pytest.approx(mn.max(), rel=1e-4)
            assert fine[np.argmax(ms_f)] == pytest.approx(s * du[np.argmax(mn)], abs=2 * s * (du[1] - du[0]))
