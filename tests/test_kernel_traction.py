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
