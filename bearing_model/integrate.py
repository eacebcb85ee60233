"""Time integration: a compiled Dormand-Prince 5(4) integrator and a scipy reference path.

:func:`verlet_run` is the fast path (adaptive velocity Verlet, second order, two
evaluations per step, error-controlled) and :func:`dopri_run` the accurate one: the whole step loop (stages, error control, dense output,
divergence checks) runs inside numba, calling :func:`bearing_model.kernels.rhs` directly, so
there is no Python overhead per step. It is the classical RK5(4)7M pair of Dormand & Prince
(J. Comput. Appl. Math. 6, 1980) with first-same-as-last, a PI step-size controller
(Hairer & Wanner, Solving ODEs II, Sec. IV.2) and cubic Hermite dense output between the
accepted steps for outputs at a fixed interval.

:func:`scipy_run` integrates the *same* right-hand side with ``scipy.integrate.solve_ivp``
(any of its methods): the reference path the tests and the benchmark compare against.

Status codes of a run: 0 reached the end; 1 non-finite state; 2 a contact penetration beyond
``model.max_penetration``; 3 step size below ``h_min``; 4 step budget exhausted.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import state as S
from .kernels import rhs

STATUS_MESSAGES = {
    0: "ok",
    1: "non-finite state",
    2: "contact penetration beyond model.max_penetration",
    3: "step size fell below h_min",
    4: "step budget exhausted",
}

# Dormand-Prince 5(4) tableau
_C2, _C3, _C4, _C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
# error coefficients b - b_hat
_E1 = 71.0 / 57600.0
_E3 = -71.0 / 16695.0
_E4 = 71.0 / 1920.0
_E5 = -17253.0 / 339200.0
_E6 = 22.0 / 525.0
_E7 = -1.0 / 40.0


@njit(cache=True)
def _write_outputs(t, h, y0, f0, y1, f1, t_next_out, dt_out, n_out, Y_out, D_out, T_out,
                   P, BP, GN, GW, TL, yo, ftmp, dtmp):
    """Write the outputs due in (t, t + h] (h = 0: those due at t) by cubic Hermite
    interpolation between (y0, f0) and (y1, f1), each with its diagnostics.
    Returns (t_next_out, n_out, right-hand-side evaluations spent)."""
    n = y0.shape[0]
    n_max_out = Y_out.shape[0]
    t1 = t + h
    spent = 0
    while n_out < n_max_out and t_next_out <= t1 + 1e-15:
        if h > 0.0:
            th = (t_next_out - t) / h
            h00 = (1.0 + 2.0 * th) * (1.0 - th) * (1.0 - th)
            h10 = th * (1.0 - th) * (1.0 - th)
            h01 = th * th * (3.0 - 2.0 * th)
            h11 = th * th * (th - 1.0)
            for i in range(n):
                yo[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]
            tk = t_next_out
        else:
            for i in range(n):
                yo[i] = y0[i]
            tk = t
        Y_out[n_out, :] = yo
        rhs(tk, yo, P, BP, GN, GW, TL, ftmp, dtmp, True)
        spent += 1
        D_out[n_out, :] = dtmp
        T_out[n_out] = tk
        n_out += 1
        t_next_out += dt_out
    return t_next_out, n_out, spent


@njit(cache=True)
def dopri_run(t0, y0, t_end, h0, h_max, h_min, rtol, atol, P, BP, GN, GW, TL,
              t_next_out, dt_out, Y_out, D_out, T_out, max_steps):
    """Integrate from ``t0`` to ``t_end``; write outputs at ``t_next_out + k dt_out``.

    Returns (t, y, h, n_out, status, n_steps, n_rejected, n_rhs). ``y`` is the last accepted
    state (the last good one when the run stops early); ``h`` is the step to start the next
    call from: the controller's proposal, not a last step shortened to land on ``t_end``
    (which can be picoseconds); outputs fill ``Y_out``/``D_out``/``T_out`` from row 0 up to
    ``n_out``.
    """
    n = y0.shape[0]
    nd = D_out.shape[1]
    y = y0.copy()
    t = t0
    h = min(h0, h_max)
    h_free = h
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    k7 = np.empty(n)
    yt = np.empty(n)
    y5 = np.empty(n)
    dtmp = np.empty(nd)
    yo = np.empty(n)
    ftmp = np.empty(n)
    rhs(t, y, P, BP, GN, GW, TL, k1, dtmp, False)
    n_rhs = 1
    status = 0
    steps = 0
    rejected = 0
    err_old = 1e-4
    # outputs at t0 itself
    t_next_out, n_out, spent = _write_outputs(t, 0.0, y, k1, y, k1, t_next_out, dt_out, 0, Y_out, D_out, T_out,
                                              P, BP, GN, GW, TL, yo, ftmp, dtmp)
    n_rhs += spent
    while t < t_end - 1e-15:
        if steps >= max_steps:
            status = 4
            break
        if h < h_min:
            status = 3
            break
        last = False
        if t + h >= t_end:
            # land on t_end; the controller's own proposal is kept for the next call
            h_free = h
            h = t_end - t
            last = True
        for i in range(n):
            yt[i] = y[i] + h * _A21 * k1[i]
        rhs(t + _C2 * h, yt, P, BP, GN, GW, TL, k2, dtmp, False)
        for i in range(n):
            yt[i] = y[i] + h * (_A31 * k1[i] + _A32 * k2[i])
        rhs(t + _C3 * h, yt, P, BP, GN, GW, TL, k3, dtmp, False)
        for i in range(n):
            yt[i] = y[i] + h * (_A41 * k1[i] + _A42 * k2[i] + _A43 * k3[i])
        rhs(t + _C4 * h, yt, P, BP, GN, GW, TL, k4, dtmp, False)
        for i in range(n):
            yt[i] = y[i] + h * (_A51 * k1[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i])
        rhs(t + _C5 * h, yt, P, BP, GN, GW, TL, k5, dtmp, False)
        for i in range(n):
            yt[i] = y[i] + h * (_A61 * k1[i] + _A62 * k2[i] + _A63 * k3[i] + _A64 * k4[i] + _A65 * k5[i])
        rhs(t + h, yt, P, BP, GN, GW, TL, k6, dtmp, False)
        for i in range(n):
            y5[i] = y[i] + h * (_B1 * k1[i] + _B3 * k3[i] + _B4 * k4[i] + _B5 * k5[i] + _B6 * k6[i])
        pen = rhs(t + h, y5, P, BP, GN, GW, TL, k7, dtmp, False)
        n_rhs += 6
        # error norm (RMS)
        acc = 0.0
        finite = True
        for i in range(n):
            e = h * (_E1 * k1[i] + _E3 * k3[i] + _E4 * k4[i] + _E5 * k5[i] + _E6 * k6[i] + _E7 * k7[i])
            sc = atol[i] + rtol * max(abs(y[i]), abs(y5[i]))
            r = e / sc
            acc += r * r
            if not math.isfinite(y5[i]):
                finite = False
        err = math.sqrt(acc / n)
        if not finite or not math.isfinite(err):
            # shrink hard; if the step is already tiny the state itself has gone bad
            if h <= 4.0 * h_min:
                status = 1
                break
            h *= 0.25
            rejected += 1
            continue
        if err <= 1.0:
            if pen > 1.0:
                status = 2
                break
            # dense output on [t, t + h] (cubic Hermite with k1, k7)
            t_next_out, n_out, spent = _write_outputs(t, h, y, k1, y5, k7, t_next_out, dt_out, n_out, Y_out,
                                                      D_out, T_out, P, BP, GN, GW, TL, yo, ftmp, dtmp)
            n_rhs += spent
            t = t + h
            for i in range(n):
                y[i] = y5[i]
                k1[i] = k7[i]
            steps += 1
            # PI controller (Hairer-Wanner: beta = 0.04, exponent 0.2 - 0.75 beta)
            fac = 0.9 * err ** (-0.17) * err_old ** 0.04 if err > 1e-10 else 5.0
            fac = min(5.0, max(0.2, fac))
            err_old = max(err, 1e-4)
            if last:
                h = max(h, h_free)
            else:
                h = min(h * fac, h_max)
        else:
            rejected += 1
            fac = max(0.2, 0.9 * err ** (-0.2))
            h *= fac
    return t, y, h, n_out, status, steps, rejected, n_rhs


@njit(cache=True)
def verlet_run(t0, y0, t_end, h0, h_max, h_min, rtol, atol, P, BP, GN, GW, TL,
               t_next_out, dt_out, Y_out, D_out, T_out, max_steps, partner):
    """Adaptive velocity-Verlet (Stoermer-Verlet with a Heun corrector for velocity-dependent
    forces), second order, the same calling convention as :func:`dopri_run`.

    Positions q with a velocity partner v (``state.position_partners``):
    q1 = q + h v + h^2/2 a(y0); every velocity-like state (velocities, spin rates, energy
    accounts) is predicted by Euler and corrected by the trapezoidal rule with the
    derivative at the predicted state: v1 = v + h/2 (a0 + a1) (Hairer, Lubich & Wanner,
    Geometric Numerical Integration, Sec. I.1.4 and XIII.1). Error estimate: the difference
    to the trapezoidal position update, h^2/4 |a1 - a0|, and to the Euler velocity,
    h/2 |a1 - a0|, in the same scaled RMS norm as dopri_run. Two right-hand-side
    evaluations per step (predicted and accepted state). Its stability interval on the
    imaginary axis is h |lambda| < 2 (1 per evaluation), against about 0.55 per evaluation
    for Dormand-Prince: that is what makes it faster on the ~50 kHz contact modes, which
    bound the step of any explicit method here (|lambda|max = 3.3e5 1/s at the reference
    case). Measured against a tight DOP853 reference: see benchmarks/bench_engine.py.
    """
    n = y0.shape[0]
    nd = D_out.shape[1]
    y = y0.copy()
    t = t0
    h = min(h0, h_max)
    h_free = h
    f0 = np.empty(n)
    f1 = np.empty(n)
    yp = np.empty(n)
    y1 = np.empty(n)
    yo = np.empty(n)
    dtmp = np.empty(nd)
    ftmp = np.empty(n)
    rhs(t, y, P, BP, GN, GW, TL, f0, dtmp, False)
    n_rhs = 1
    status = 0
    steps = 0
    rejected = 0
    err_old = 1e-4
    t_next_out, n_out, spent = _write_outputs(t, 0.0, y, f0, y, f0, t_next_out, dt_out, 0, Y_out, D_out, T_out,
                                              P, BP, GN, GW, TL, yo, ftmp, dtmp)
    n_rhs += spent
    while t < t_end - 1e-15:
        if steps >= max_steps:
            status = 4
            break
        if h < h_min:
            status = 3
            break
        last = False
        if t + h >= t_end:
            # land on t_end; the controller's own proposal is kept for the next call
            h_free = h
            h = t_end - t
            last = True
        hh = 0.5 * h * h
        for i in range(n):
            k = partner[i]
            if k >= 0:
                yp[i] = y[i] + h * f0[i] + hh * f0[k]
            else:
                yp[i] = y[i] + h * f0[i]
        pen = rhs(t + h, yp, P, BP, GN, GW, TL, f1, dtmp, False)
        n_rhs += 1
        acc = 0.0
        finite = True
        for i in range(n):
            k = partner[i]
            if k >= 0:
                y1[i] = yp[i]
                e = 0.5 * hh * (f1[k] - f0[k])
            elif k == -2:
                y1[i] = yp[i]
                e = 0.0
            else:
                y1[i] = y[i] + 0.5 * h * (f0[i] + f1[i])
                e = 0.5 * h * (f1[i] - f0[i])
            sc = atol[i] + rtol * max(abs(y[i]), abs(y1[i]))
            r = e / sc
            acc += r * r
            if not math.isfinite(y1[i]):
                finite = False
        err = math.sqrt(acc / n)
        if not finite or not math.isfinite(err):
            if h <= 4.0 * h_min:
                status = 1
                break
            h *= 0.25
            rejected += 1
            continue
        if err <= 1.0:
            if pen > 1.0:
                status = 2
                break
            rhs(t + h, y1, P, BP, GN, GW, TL, f1, dtmp, False)
            n_rhs += 1
            t_next_out, n_out, spent = _write_outputs(t, h, y, f0, y1, f1, t_next_out, dt_out, n_out, Y_out,
                                                      D_out, T_out, P, BP, GN, GW, TL, yo, ftmp, dtmp)
            n_rhs += spent
            t = t + h
            for i in range(n):
                y[i] = y1[i]
                f0[i] = f1[i]
            steps += 1
            # second-order pair: exponent 1/2 (error ~ h^2 of the embedded first-order part)
            fac = 0.9 * err ** (-0.35) * err_old ** 0.1 if err > 1e-10 else 2.0
            fac = min(2.0, max(0.3, fac))
            err_old = max(err, 1e-4)
            if last:
                h = max(h, h_free)
            else:
                h = min(h * fac, h_max)
        else:
            rejected += 1
            h *= max(0.3, 0.9 * err ** (-0.5))
    return t, y, h, n_out, status, steps, rejected, n_rhs


@njit(cache=True)
def _rhs_only(t, y, P, BP, GN, GW, TL, nd):
    dy = np.empty(y.shape[0])
    d = np.empty(nd)
    rhs(t, y, P, BP, GN, GW, TL, dy, d, False)
    return dy


@njit(cache=True)
def diagnostics(t, y, P, BP, GN, GW, TL, nd):
    """Diagnostics vector (state.DIAG_*) and dy/dt at one state."""
    dy = np.empty(y.shape[0])
    d = np.empty(nd)
    rhs(t, y, P, BP, GN, GW, TL, dy, d, True)
    return d, dy


def scipy_run(model, y0, t0, t_end, t_eval, method="DOP853", rtol=1e-9, atol=None):
    """Reference path: ``scipy.integrate.solve_ivp`` on the same compiled right-hand side.

    Returns the ``OdeResult``. Slow (a Python call per evaluation); meant for short windows.
    """
    from scipy.integrate import solve_ivp

    z = model.n_balls
    nd = S.n_diag(z)
    args = (model.P, model.BP, model.GN, model.GW, model.TL, nd)
    if atol is None:
        atol = S.default_atol(z) * 1e-3

    def f(t, y):
        return _rhs_only(t, y, *args)

    return solve_ivp(f, (t0, t_end), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
