"""The numba right-hand side of the bearing dynamics (paper Eq. 4 and 5).

One function, :func:`rhs`, returns dy/dt for the state laid out in :mod:`bearing_model.state`,
and, on request, the diagnostics (contact loads and angles, pocket and land forces, torques,
ring reactions, energies). Forces, all evaluated from the actual positions of the parts:

* **Ball-race contacts** (inner and outer): the groove is a torus around its ring axis; the
  normal approach is delta = |b - g| + R_b - r_groove (b ball centre, g nearest point of the
  groove-centre circle), the contact angle follows from the actual positions, Q = K delta^1.5
  (Hertz, :mod:`bearing_model.hertz`) plus Hunt-Crossley-like damping. Traction is
  integrated over the contact ellipse: ``n_strips`` Gauss points along the major axis, each
  carrying the load of its strip of the Hertz pressure (line load proportional to
  1 - eta^2/a^2), the local slip velocity computed on the deformed contact surface (radius
  R_d = 2 r D / (2 r + D), Harris & Kotzalas Sec. 6.4), so that spin, gyroscopic pivoting
  and the two rolling lines (Heathcote slip) all produce slip. Traction law: Gupta (Eq. 1)
  with load-dependent coefficients (Eq. 2). Rolling resistance: elastic hysteresis,
  F_R = (3/16) alpha_h (b / R_x) Q (Johnson 1985, Eq. 9.21), applied as a moment opposing
  the relative rolling (the F_R terms of Eq. 4).
* **Ball-pocket** (Sec. 3.2.1-3.2.2, Eq. 3): cylindrical pocket along the cage radius; normal
  force from the offset of the ball centre from the pocket axis (Hertz ball in a concave
  cylinder, nylon 66 on steel) with damping; sliding friction from a regularised Coulomb law.
  Eq. (3)'s rolling and sliding terms are EHL terms proportional to an oil viscosity eta_0;
  in a dry MoS2/N2 contact there is no oil film, so they are replaced by solid-film Coulomb
  friction (coefficient ``cage.pocket_friction``).
* **Cage-land** (Sec. 3.2.3): inner-ring guided cage; contact when the cage-to-ring
  eccentricity exceeds the radial guide clearance, linear conformal line-contact stiffness
  (pi/4) E* L, damping, Coulomb friction opposing the sliding of the bore on the land, plus
  an optional linear squeeze damping (``cage.land_damping``).
* **Gas** (N2 at temperature): quadratic drag on each ball, F_D = 1/2 rho C_D pi R_b^2 |v| v
  (F_D of Eq. 4), drag moment on ball spin, skin-friction windage torque on the cage.
* **Gravity** (optional) along -y; cage mass imbalance as a rotating force m_c e w_c^2.

Equations of motion: Newton for every ball centre in inertial Cartesian axes (centrifugal
and Coriolis terms of Eq. 4 appear through the kinematics); J dw/dt = M for the isotropic
ball (Eq. 4's gyroscopic terms G_y, G_z are what this gives in the ball-azimuth frame);
Newton-Euler for the cage with the gyroscopic coupling of the small-tilt equations (Eq. 5);
the inner ring either load-driven (translations and tilts integrated) or displacement-driven
(motion imposed, reactions returned). Every force acts at one material point on both bodies,
so the energy accounts balance exactly: dW_in/dt = d(KE + PE)/dt + dW_diss/dt.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import state as S

_TINY = 1e-300
# No fast-math flags: strict IEEE arithmetic, so that LLVM cannot round a kernel compiled in
# the running process differently from the same kernel loaded from numba's cache
# (tests/test_reproducibility.py; a chaotic cage whirl grows any rounding difference to tens
# of um). Fused multiply-add contraction ("contract") broke that on one machine (85 um in
# cage_y over 0.1 s), reassociation ("reassoc") on an AVX-512 machine (AMD EPYC, 2026-12-19),
# where "nsz", "arcp" and "afn" alone did not. Runs on different machines may still differ
# (libm, SIMD width). Without any flag a right-hand-side evaluation cost the same as with
# "nsz", "arcp", "afn" and "reassoc" within that machine's noise (6.47 against 6.71 us, best of
# 5 alternating processes of 5 timings each); removing "contract" alone cost 6 % on a quieter
# machine (6.38 against 6.03 us).


@njit(cache=True, inline="always")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


# Eq. (2) coefficients are tabulated per contact type (inner, outer) against q = Q^(1/3)
# (TABLE_N points up to TABLE_Q13_MAX, linear interpolation). The contact already has
# q = K^(1/3) sqrt(delta), so the lookup needs no transcendental function; this replaces a
# log and four exp per contact evaluation. X = X0 (Q / E*R^2)^X1 is smooth in q above the
# first few grid points: the interpolation error is below 4e-5 relative for Q > 0.1 N (the
# grid spacing is 6e-3 N^(1/3)); below, the contact carries less than 0.1 N.
TABLE_N = 4096
TABLE_Q13_MAX = 25.0  # [N^(1/3)]: Q up to 15.6 kN


@njit(cache=True)
def traction_table(TL, wbar_inner, wbar_outer):
    """Tabulate (A, B, C, D) of Eq. (2) for the inner (0) and outer (1) race contacts on a
    uniform grid of Q^(1/3), with the law's extrapolation rule and scale
    (TL = traction.TractionLaw.to_array(); wbar_* = E* R^2 of each contact [N]).
    Returns a (2, TABLE_N, 4) array."""
    tab = np.empty((2, TABLE_N, 4))
    dq = TABLE_Q13_MAX / (TABLE_N - 1)
    for c in range(2):
        scale = wbar_inner if c == 0 else wbar_outer
        for i in range(TABLE_N):
            q = max(i, 0.5) * dq
            w = q * q * q / scale
            if TL[11] == 0.0:  # clamp to the calibrated range
                if w < TL[9]:
                    w = TL[9]
                elif w > TL[10]:
                    w = TL[10]
            lw = math.log(w)
            tab[c, i, 0] = TL[12] * TL[0] * math.exp(TL[1] * lw)
            tab[c, i, 1] = TL[12] * TL[2] * math.exp(TL[3] * lw)
            tab[c, i, 2] = TL[4] * math.exp(TL[5] * lw)
            tab[c, i, 3] = TL[12] * TL[6] * math.exp(TL[7] * lw)
    return tab


@njit(cache=True)
def _traction_coeffs(q13, c, TAB):
    """Eq. (2): A, B, C, D of contact type c (0 inner, 1 outer) at q13 = Q^(1/3) [N^(1/3)]."""
    u = q13 * ((TABLE_N - 1) / TABLE_Q13_MAX)
    if u >= TABLE_N - 1:
        i = TABLE_N - 2
        f = 1.0
    else:
        i = int(u)
        f = u - i
    g = 1.0 - f
    return (g * TAB[c, i, 0] + f * TAB[c, i + 1, 0], g * TAB[c, i, 1] + f * TAB[c, i + 1, 1],
            g * TAB[c, i, 2] + f * TAB[c, i + 1, 2], g * TAB[c, i, 3] + f * TAB[c, i + 1, 3])


@njit(cache=True)
def _race_contact(
    # ball
    bx, by, bz, vbx, vby, vbz, wbx, wby, wbz, Rb, mb,
    # groove-centre point g and the race's rigid-body motion (point O, velocity vO, angular velocity W)
    gx, gy, gz, r_groove, Ox, Oy, Oz, vOx, vOy, vOz, Wx, Wy, Wz,
    # circumferential unit vector at the ball (rolling direction, minor axis xi)
    tx, ty, tz,
    # contact constants
    K, Kc3, acoef, bcoef, Rd, Rx, ctype, zeta, mu_scale, rr_alpha, slip_reg, n_strips, GN, GW, TL,
    out,
):
    """One ball-race contact. Adds the force/moment on the ball to out[0:6] and on the race
    (moment about O) to out[6:12]; returns (Q, delta, dissipated power, PE, mean |slip|).

    Units: lengths m, velocities m/s, rates rad/s, forces N, moments N m, power W, energy J.
    """
    dx = bx - gx
    dy = by - gy
    dz = bz - gz
    dist = math.sqrt(dx * dx + dy * dy + dz * dz) + _TINY
    delta = dist + Rb - r_groove
    if delta <= 0.0:
        return 0.0, delta, 0.0, 0.0, 0.0
    nx = dx / dist
    ny = dy / dist
    nz = dz / dist
    # contact centre on the deformed surface
    rc = Rb - 0.5 * delta
    px = bx + rc * nx
    py = by + rc * ny
    pz = bz + rc * nz
    # relative normal velocity (approach rate), ball minus race at the contact point
    rwx, rwy, rwz = _cross(Wx, Wy, Wz, px - Ox, py - Oy, pz - Oz)
    vrx = vOx + rwx
    vry = vOy + rwy
    vrz = vOz + rwz
    ddot = (vbx - vrx) * nx + (vby - vry) * ny + (vbz - vrz) * nz
    sq = math.sqrt(delta)
    Qe = K * delta * sq
    Q, Qd = _damped_normal(Qe, 2.0 * zeta * math.sqrt(1.5 * K * sq * mb), ddot)
    # normal force on the ball: -Q n at the contact centre
    fbx = -Q * nx
    fby = -Q * ny
    fbz = -Q * nz
    diss = Qd * ddot
    pe = 0.4 * K * delta * delta * sq
    # ellipse major axis eta = n x t (in the meridian plane); n lies in the meridian plane
    # of the groove and t is normal to it, both unit vectors, so eta is a unit vector too
    ex, ey, ez = _cross(nx, ny, nz, tx, ty, tz)
    # contact size from the elastic load: (K delta^1.5)^(1/3) = K^(1/3) sqrt(delta)
    q13 = Kc3 * sq
    a = acoef * q13
    mbx = 0.0
    mby = 0.0
    mbz = 0.0
    slip_sum = 0.0
    if Q > 0.0 and mu_scale > 0.0:
        A, B, C, Dd = _traction_coeffs(q13, ctype, TL)
        # The slip at q = p + eta e - h n is affine in (eta, h):
        #   s(q) = s(p) + eta (w_b - W) x e - h (w_b - W) x n     (ball minus race)
        # so three vectors per contact give the slip at every strip.
        dwx = wbx - Wx
        dwy = wby - Wy
        dwz = wbz - Wz
        cx, cy, cz = _cross(wbx, wby, wbz, px - bx, py - by, pz - bz)
        rx, ry, rz = _cross(Wx, Wy, Wz, px - Ox, py - Oy, pz - Oz)
        s0x = vbx + cx - vOx - rx
        s0y = vby + cy - vOy - ry
        s0z = vbz + cz - vOz - rz
        s1x, s1y, s1z = _cross(dwx, dwy, dwz, ex, ey, ez)
        s2x, s2y, s2z = _cross(dwx, dwy, dwz, nx, ny, nz)
        # tangential projections (remove the normal component)
        t0 = s0x * nx + s0y * ny + s0z * nz
        s0x -= t0 * nx
        s0y -= t0 * ny
        s0z -= t0 * nz
        t0 = s1x * nx + s1y * ny + s1z * nz
        s1x -= t0 * nx
        s1y -= t0 * ny
        s1z -= t0 * nz
        t0 = s2x * nx + s2y * ny + s2z * nz
        s2x -= t0 * nx
        s2y -= t0 * ny
        s2z -= t0 * nz
        Fx = 0.0  # sum of strip forces on the ball
        Fy = 0.0
        Fz = 0.0
        Gx = 0.0  # sum of eta * force
        Gy = 0.0
        Gz = 0.0
        Hx = 0.0  # sum of h * force
        Hy = 0.0
        Hz = 0.0
        reg2 = slip_reg * slip_reg
        inv2rd = 0.5 / Rd
        for k in range(n_strips):
            eta = GN[k] * a
            h = eta * eta * inv2rd  # sagitta of the deformed surface (parabolic, a << R_d)
            sx = s0x + eta * s1x - h * s2x
            sy = s0y + eta * s1y - h * s2y
            sz = s0z + eta * s1z - h * s2z
            s2 = sx * sx + sy * sy + sz * sz
            inv = 1.0 / math.sqrt(s2 + reg2)
            # regularised sliding speed s^2 / sqrt(s^2 + s_reg^2): equals |s| to 1e-8 above
            # 1e-2 m/s (s_reg = 1e-4 m/s) and vanishes smoothly at zero slip
            sm = s2 * inv
            mu = (A + B * sm) * math.exp(-C * sm) + Dd
            if mu < 0.0:
                mu = 0.0
            f = -mu_scale * mu * Q * GW[k] * inv
            ftx = f * sx
            fty = f * sy
            ftz = f * sz
            Fx += ftx
            Fy += fty
            Fz += ftz
            Gx += eta * ftx
            Gy += eta * fty
            Gz += eta * ftz
            Hx += h * ftx
            Hy += h * fty
            Hz += h * ftz
            diss -= f * s2
            slip_sum += GW[k] * sm
        # moments: sum (q_k - c) x F_k = (p - c) x F + e x G - n x H
        c1x, c1y, c1z = _cross(ex, ey, ez, Gx, Gy, Gz)
        c2x, c2y, c2z = _cross(nx, ny, nz, Hx, Hy, Hz)
        cx, cy, cz = _cross(px - bx, py - by, pz - bz, Fx, Fy, Fz)
        mbx += cx + c1x - c2x
        mby += cy + c1y - c2y
        mbz += cz + c1z - c2z
        cx, cy, cz = _cross(px - Ox, py - Oy, pz - Oz, Fx, Fy, Fz)
        out[9] -= cx + c1x - c2x
        out[10] -= cy + c1y - c2y
        out[11] -= cz + c1z - c2z
        out[6] -= Fx
        out[7] -= Fy
        out[8] -= Fz
        fbx += Fx
        fby += Fy
        fbz += Fz
        # rolling resistance: moment about eta opposing the relative rolling
        if rr_alpha > 0.0:
            b = bcoef * q13
            FR = 0.1875 * rr_alpha * (b / Rx) * Q
            wrel = (wbx - Wx) * ex + (wby - Wy) * ey + (wbz - Wz) * ez
            M = -FR * Rb * wrel / (abs(wrel) + 1.0)  # regularised sign, 1 rad/s
            mbx += M * ex
            mby += M * ey
            mbz += M * ez
            out[9] -= M * ex
            out[10] -= M * ey
            out[11] -= M * ez
            diss -= M * wrel
    # normal force on the race, at p
    cx, cy, cz = _cross(px - Ox, py - Oy, pz - Oz, Q * nx, Q * ny, Q * nz)
    out[9] += cx
    out[10] += cy
    out[11] += cz
    out[6] += Q * nx
    out[7] += Q * ny
    out[8] += Q * nz
    out[0] += fbx
    out[1] += fby
    out[2] += fbz
    out[3] += mbx
    out[4] += mby
    out[5] += mbz
    return Q, delta, diss, pe, slip_sum


@njit(cache=True, inline="always")
def _damped_normal(Fe, cdamp, ddot):
    """Normal force of a damped one-sided contact: the elastic part ``Fe`` plus the damping
    ``cdamp * ddot`` (``ddot`` the approach rate), held at zero when the sum would pull (a
    contact cannot). Returns (F, Fd), Fd the damping part actually applied (-Fe when held),
    which the power balance needs. [N]"""
    Fd = cdamp * ddot
    F = Fe + Fd
    if F < 0.0:
        return 0.0, -Fe
    return F, Fd


@njit(cache=True, inline="always")
def _coulomb(N, mu, rx, ry, rz, vreg):
    """Regularised Coulomb friction for a tangential slip (rx, ry, rz) [m/s] under normal load N [N]:
    force = k (rx, ry, rz) with k = -mu N / sqrt(|r|^2 + vreg^2). Returns (k, friction magnitude [N],
    dissipated power [W])."""
    r2 = rx * rx + ry * ry + rz * rz
    k = -mu * N / math.sqrt(r2 + vreg * vreg)
    return k, -k * math.sqrt(r2), -k * r2


@njit(cache=True)
def _outer_groove_offset(ca, sa, R_co, P):
    """Outer groove-centre perturbation (dr, dx) [m] at ball azimuth (cos, sin)."""
    dr = 0.0
    dxa = R_co * (P[S.P_MIS_Y] * sa - P[S.P_MIS_Z] * ca)
    psi = math.atan2(sa, ca)
    if P[S.P_WAV_AMP] > 0.0:
        dr += P[S.P_WAV_AMP] * math.cos(P[S.P_WAV_ORDER] * psi)
    if P[S.P_DEF_DEPTH] > 0.0:
        d = psi - P[S.P_DEF_ANGLE]
        d = math.atan2(math.sin(d), math.cos(d))
        w = P[S.P_DEF_WIDTH]
        dr += P[S.P_DEF_DEPTH] * math.exp(-0.5 * (d / w) * (d / w))  # a dent: the surface recedes outwards
    return dr, dxa


@njit(cache=True, inline="always")
def ring_rotation(ty, tz):
    """Entries of R = Rz(tz) Ry(ty), row by row: the inner ring's attitude (tilts in rad)."""
    cy = math.cos(ty)
    sy = math.sin(ty)
    cz = math.cos(tz)
    sz = math.sin(tz)
    return cz * cy, -sz, cz * sy, sz * cy, cz, sz * sy, -sy, 0.0, cy


@njit(cache=True)
def ring_kinematics(t, y, P, Z):
    """Inner-ring position (x, y, z, ty, tz) and rates at time t for either mode."""
    r0 = S.NB * Z + S.NC
    if P[S.P_MODE] > 0.5:
        dt = t - P[S.P_T_REF]
        return (P[S.P_IMP_X] + P[S.P_IMP_VX] * dt, P[S.P_IMP_Y] + P[S.P_IMP_VY] * dt,
                P[S.P_IMP_Z] + P[S.P_IMP_VZ] * dt, P[S.P_IMP_TY] + P[S.P_IMP_WY] * dt,
                P[S.P_IMP_TZ] + P[S.P_IMP_WZ] * dt,
                P[S.P_IMP_VX], P[S.P_IMP_VY], P[S.P_IMP_VZ], P[S.P_IMP_WY], P[S.P_IMP_WZ])
    return (y[r0 + S.RX], y[r0 + S.RY], y[r0 + S.RZ], y[r0 + S.RTY], y[r0 + S.RTZ],
            y[r0 + S.RVX], y[r0 + S.RVY], y[r0 + S.RVZ], y[r0 + S.RWY], y[r0 + S.RWZ])


@njit(cache=True)
def rhs(t, y, P, BP, GN, GW, TL, dy, diag, want_diag):
    """dy/dt of the bearing state; fills ``diag`` when ``want_diag``.

    Returns the largest contact penetration over all contacts relative to the bound
    ``max_pen`` (a value > 1 means the state is beyond the physical bound).
    """
    Z = int(P[S.P_Z])
    c0 = S.NB * Z
    r0 = c0 + S.NC
    e0 = r0 + S.NR
    nst = int(P[S.P_N_STRIPS])
    out = np.zeros(12)
    # inner ring
    Ox, Oy, Oz, rty, rtz, vOx, vOy, vOz, rwy, rwz = ring_kinematics(t, y, P, Z)
    wi = P[S.P_OMEGA_I]
    # exact ring attitude R = Rz(tz) Ry(ty); axis a = R e_x; angular velocity
    # W = wi a + tz' e_z + ty' Rz e_y (rigid motion, so contact power balances exactly)
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = ring_rotation(rty, rtz)
    stz = math.sin(rtz)
    ctz = math.cos(rtz)
    Wix = wi * R00 - stz * rwy
    Wiy = wi * R10 + ctz * rwy
    Wiz = wi * R20 + rwz
    # cage
    cx_ = y[c0 + S.CX]
    cy_ = y[c0 + S.CY]
    cz_ = y[c0 + S.CZ]
    cphi = y[c0 + S.CPHI]
    cty = y[c0 + S.CTY]
    ctz = y[c0 + S.CTZ]
    cvx = y[c0 + S.CVX]
    cvy = y[c0 + S.CVY]
    cvz = y[c0 + S.CVZ]
    cwx = y[c0 + S.CWX]
    cwy = y[c0 + S.CWY]
    cwz = y[c0 + S.CWZ]
    # accumulators
    rF0 = 0.0  # force on inner ring
    rF1 = 0.0
    rF2 = 0.0
    rM0 = 0.0  # moment on inner ring about its centre
    rM1 = 0.0
    rM2 = 0.0
    oM0 = 0.0  # moment on outer ring about the origin (x-component = friction torque)
    cF0 = 0.0  # force on cage
    cF1 = 0.0
    cF2 = 0.0
    cM0 = 0.0  # moment on cage about its centre
    cM1 = 0.0
    cM2 = 0.0
    diss = 0.0
    pe = 0.0
    ke = 0.0
    pen_max = 0.0
    rho = P[S.P_RHO_GAS]
    g = P[S.P_G]
    Rp = P[S.P_R_POCKET]
    rpc = P[S.P_R_POCKET_C]
    cos_c = math.cos(cphi)
    sin_c = math.sin(cphi)
    for j in range(Z):
        b = S.NB * j
        bx = y[b + S.BX]
        by = y[b + S.BY]
        bz = y[b + S.BZ]
        vbx = y[b + S.BVX]
        vby = y[b + S.BVY]
        vbz = y[b + S.BVZ]
        wbx = y[b + S.BWX]
        wby = y[b + S.BWY]
        wbz = y[b + S.BWZ]
        Rb = BP[j, S.BP_R]
        mb = BP[j, S.BP_M]
        Jb = BP[j, S.BP_J]
        fbx = 0.0
        fby = -mb * g
        fbz = 0.0
        mbx = 0.0
        mby = 0.0
        mbz = 0.0
        ke += 0.5 * mb * (vbx * vbx + vby * vby + vbz * vbz) + 0.5 * Jb * (wbx * wbx + wby * wby + wbz * wbz)
        pe += mb * g * by
        # ---------------- inner race (in the tilted ring frame) ---------------------------
        ux = bx - Ox
        uy = by - Oy
        uz = bz - Oz
        # ring-frame coordinates u' = R^T u
        upy = R01 * ux + R11 * uy + R21 * uz
        upz = R02 * ux + R12 * uy + R22 * uz
        rho_b = math.sqrt(upy * upy + upz * upz) + _TINY
        ca = upy / rho_b
        sa = upz / rho_b
        gpx = P[S.P_X_CI]
        gpy = P[S.P_R_CI] * ca
        gpz = P[S.P_R_CI] * sa
        # back to inertial: g = O + R g'; circumferential direction R (0, -sa, ca)
        gx = Ox + R00 * gpx + R01 * gpy + R02 * gpz
        gy = Oy + R10 * gpx + R11 * gpy + R12 * gpz
        gz = Oz + R20 * gpx + R21 * gpy + R22 * gpz
        etx = -R01 * sa + R02 * ca
        ety = -R11 * sa + R12 * ca
        etz = -R21 * sa + R22 * ca
        for k in range(12):
            out[k] = 0.0
        Qi, di, dsi, pei, sli = _race_contact(
            bx, by, bz, vbx, vby, vbz, wbx, wby, wbz, Rb, mb,
            gx, gy, gz, P[S.P_R_GI], Ox, Oy, Oz, vOx, vOy, vOz, Wix, Wiy, Wiz,
            etx, ety, etz,
            P[S.P_K_I], P[S.P_KC3_I], P[S.P_ACOEF_I], P[S.P_BCOEF_I], P[S.P_RD_I], P[S.P_RX_I], 0,
            P[S.P_ZETA_RACE], P[S.P_MU_SCALE], P[S.P_RR_ALPHA], P[S.P_SLIP_REG], nst, GN, GW, TL, out)
        fbx += out[0]
        fby += out[1]
        fbz += out[2]
        mbx += out[3]
        mby += out[4]
        mbz += out[5]
        rF0 += out[6]
        rF1 += out[7]
        rF2 += out[8]
        rM0 += out[9]
        rM1 += out[10]
        rM2 += out[11]
        diss += dsi
        pe += pei
        if di > pen_max:
            pen_max = di
        # ---------------- outer race (fixed ring, optional imperfections) --------------
        rho_o = math.sqrt(by * by + bz * bz) + _TINY
        cao = by / rho_o
        sao = bz / rho_o
        gr = P[S.P_R_CO]
        gxo = 0.0
        if P[S.P_IMP_ACTIVE] > 0.5:
            dr, dxa = _outer_groove_offset(cao, sao, gr, P)
            gr += dr
            gxo += dxa
        for k in range(12):
            out[k] = 0.0
        Qo, do_, dso, peo, slo = _race_contact(
            bx, by, bz, vbx, vby, vbz, wbx, wby, wbz, Rb, mb,
            gxo, gr * cao, gr * sao, P[S.P_R_GO], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, -sao, cao,
            P[S.P_K_O], P[S.P_KC3_O], P[S.P_ACOEF_O], P[S.P_BCOEF_O], P[S.P_RD_O], P[S.P_RX_O], 1,
            P[S.P_ZETA_RACE], P[S.P_MU_SCALE], P[S.P_RR_ALPHA], P[S.P_SLIP_REG], nst, GN, GW, TL, out)
        fbx += out[0]
        fby += out[1]
        fbz += out[2]
        mbx += out[3]
        mby += out[4]
        mbz += out[5]
        oM0 += out[9]
        diss += dso
        pe += peo
        if do_ > pen_max:
            pen_max = do_
        # ---------------- ball-pocket contact (Sec. 3.2.1-3.2.2) -------------------------
        # pocket j at cage angle phi + 2 pi j / Z (angle-sum identities: no trig per ball)
        erx0 = 0.0
        ery0 = cos_c * BP[j, S.BP_COS] - sin_c * BP[j, S.BP_SIN]
        erz0 = sin_c * BP[j, S.BP_COS] + cos_c * BP[j, S.BP_SIN]
        tcx, tcy, tcz = _cross(0.0, cty, ctz, erx0, ery0, erz0)
        erx = erx0 + tcx
        ery = ery0 + tcy
        erz = erz0 + tcz
        pcx = cx_ + rpc * erx
        pcy = cy_ + rpc * ery
        pcz = cz_ + rpc * erz
        dx = bx - pcx
        dy_ = by - pcy
        dz = bz - pcz
        dr_ = dx * erx + dy_ * ery + dz * erz
        dx -= dr_ * erx
        dy_ -= dr_ * ery
        dz -= dr_ * erz
        sp = math.sqrt(dx * dx + dy_ * dy_ + dz * dz) + _TINY
        dp = sp + Rb - Rp
        Qp = 0.0
        Fpf = 0.0
        if dp > 0.0:
            nx = dx / sp
            ny = dy_ / sp
            nz = dz / sp
            px = bx + Rb * nx
            py = by + Rb * ny
            pz = bz + Rb * nz
            # velocities at the contact point
            qx, qy, qz = _cross(wbx, wby, wbz, px - bx, py - by, pz - bz)
            ubx = vbx + qx
            uby = vby + qy
            ubz = vbz + qz
            qx, qy, qz = _cross(cwx, cwy, cwz, px - cx_, py - cy_, pz - cz_)
            ucx = cvx + qx
            ucy = cvy + qy
            ucz = cvz + qz
            rx = ubx - ucx
            ry = uby - ucy
            rz = ubz - ucz
            ddot = rx * nx + ry * ny + rz * nz
            sq = math.sqrt(dp)
            Qe = P[S.P_K_P] * dp * sq
            m_eff = mb * P[S.P_M_C] / (mb + P[S.P_M_C])
            Qp, Qd = _damped_normal(Qe, 2.0 * P[S.P_ZETA_POCKET] * math.sqrt(1.5 * P[S.P_K_P] * sq * m_eff), ddot)
            diss += Qd * ddot
            pe += 0.4 * P[S.P_K_P] * dp * dp * sq
            # tangential slip and friction on the ball
            rx -= ddot * nx
            ry -= ddot * ny
            rz -= ddot * nz
            f, Fpf, pf = _coulomb(Qp, P[S.P_MU_POCKET], rx, ry, rz, P[S.P_V_REG_POCKET])
            fx = -Qp * nx + f * rx
            fy = -Qp * ny + f * ry
            fz = -Qp * nz + f * rz
            diss += pf
            fbx += fx
            fby += fy
            fbz += fz
            qx, qy, qz = _cross(px - bx, py - by, pz - bz, fx, fy, fz)
            mbx += qx
            mby += qy
            mbz += qz
            cF0 -= fx
            cF1 -= fy
            cF2 -= fz
            qx, qy, qz = _cross(px - cx_, py - cy_, pz - cz_, -fx, -fy, -fz)
            cM0 += qx
            cM1 += qy
            cM2 += qz
            if dp > pen_max:
                pen_max = dp
        # ---------------- gas drag on the ball -----------------------------------------
        if rho > 0.0 and P[S.P_DRAG_SCALE] > 0.0:
            vb = math.sqrt(vbx * vbx + vby * vby + vbz * vbz)
            kd = -0.5 * rho * P[S.P_CD] * math.pi * Rb * Rb * vb * P[S.P_DRAG_SCALE]
            fbx += kd * vbx
            fby += kd * vby
            fbz += kd * vbz
            wb = math.sqrt(wbx * wbx + wby * wby + wbz * wbz)
            # rotating-sphere drag moment M = -C_M rho R^5 |w| w with C_M ~ 0.1 (Re ~ 1e4)
            km = -0.1 * rho * Rb * Rb * Rb * Rb * Rb * wb * P[S.P_DRAG_SCALE]
            mbx += km * wbx
            mby += km * wby
            mbz += km * wbz
            diss -= kd * vb * vb + km * wb * wb
        # ---------------- ball equations of motion (Eq. 4) --------------------------------
        dy[b + S.BX] = vbx
        dy[b + S.BY] = vby
        dy[b + S.BZ] = vbz
        dy[b + S.BVX] = fbx / mb
        dy[b + S.BVY] = fby / mb
        dy[b + S.BVZ] = fbz / mb
        dy[b + S.BWX] = mbx / Jb
        dy[b + S.BWY] = mby / Jb
        dy[b + S.BWZ] = mbz / Jb
        if want_diag:
            nds = S.NDS
            diag[nds + S.DB_QI * Z + j] = Qi
            diag[nds + S.DB_QO * Z + j] = Qo
            # contact angles from the actual geometry: angle of the ball-groove line to the radial plane
            diag[nds + S.DB_ALPHA_I * Z + j] = _contact_angle(bx - gx, by - gy, bz - gz, ca, sa)
            diag[nds + S.DB_ALPHA_O * Z + j] = _contact_angle(bx - gxo, by - gr * cao, bz - gr * sao, cao, sao)
            diag[nds + S.DB_POCKET_FORCE * Z + j] = Qp
            diag[nds + S.DB_POCKET_FRICTION * Z + j] = Fpf
            diag[nds + S.DB_SLIP_I * Z + j] = sli
            diag[nds + S.DB_SLIP_O * Z + j] = slo
    # ---------------- cage-land contact (Sec. 3.2.3) ----------------------------------------
    ey_ = cy_ - Oy
    ez_ = cz_ - Oz
    ecc = math.sqrt(ey_ * ey_ + ez_ * ez_) + _TINY
    clr = P[S.P_R_CAGE_BORE] - P[S.P_R_LAND]
    dl = ecc - clr
    Fl = 0.0
    Flf = 0.0
    mc = P[S.P_M_C]
    if dl > 0.0:
        ny = ey_ / ecc
        nz = ez_ / ecc
        # contact point on the land, opposite side to the eccentricity
        px = cx_
        py = Oy - P[S.P_R_LAND] * ny
        pz = Oz - P[S.P_R_LAND] * nz
        qx, qy, qz = _cross(cwx, cwy, cwz, px - cx_, py - cy_, pz - cz_)
        ucx = cvx + qx
        ucy = cvy + qy
        ucz = cvz + qz
        qx, qy, qz = _cross(Wix, Wiy, Wiz, px - Ox, py - Oy, pz - Oz)
        rx = ucx - (vOx + qx)
        ry = ucy - (vOy + qy)
        rz = ucz - (vOz + qz)
        ddot = ry * ny + rz * nz  # rate of increase of the eccentricity
        kl = P[S.P_K_LAND]
        Fe = kl * dl
        Fl, Fd = _damped_normal(Fe, 2.0 * P[S.P_ZETA_LAND] * math.sqrt(kl * mc), ddot)
        diss += Fd * ddot
        pe += 0.5 * kl * dl * dl
        rn = ry * ny + rz * nz
        ry -= rn * ny
        rz -= rn * nz
        f, Flf, pf = _coulomb(Fl, P[S.P_MU_LAND], rx, ry, rz, P[S.P_V_REG_POCKET])
        fx = f * rx
        fy = -Fl * ny + f * ry
        fz = -Fl * nz + f * rz
        diss += pf
        cF0 += fx
        cF1 += fy
        cF2 += fz
        qx, qy, qz = _cross(px - cx_, py - cy_, pz - cz_, fx, fy, fz)
        cM0 += qx
        cM1 += qy
        cM2 += qz
        rF0 -= fx
        rF1 -= fy
        rF2 -= fz
        qx, qy, qz = _cross(px - Ox, py - Oy, pz - Oz, -fx, -fy, -fz)
        rM0 += qx
        rM1 += qy
        rM2 += qz
        if dl > pen_max:
            pen_max = dl
    # land squeeze damping (catalogue: guide-land film or damping)
    csq = P[S.P_C_LAND_SQUEEZE]
    if csq > 0.0:
        fy = -csq * (cvy - vOy)
        fz = -csq * (cvz - vOz)
        cF1 += fy
        cF2 += fz
        rF1 -= fy
        rF2 -= fz
        diss += csq * ((cvy - vOy) ** 2 + (cvz - vOz) ** 2)
    # cage windage: skin friction on bore and outside, C_f = 0.01 (choice)
    if rho > 0.0:
        Ro = P[S.P_R_CAGE_OUT]
        Ri = P[S.P_R_CAGE_BORE]
        Mw = -0.5 * rho * 0.01 * abs(cwx) * cwx * 2.0 * math.pi * P[S.P_CAGE_WIDTH] * (Ro ** 4 + Ri ** 4) \
            * P[S.P_DRAG_SCALE]
        cM0 += Mw
        diss -= Mw * cwx
    # cage imbalance: rotating force m e w^2 in the direction of the cage angle
    if P[S.P_CAGE_IMBALANCE] > 0.0:
        fi = mc * P[S.P_CAGE_IMBALANCE] * cwx * cwx
        cF1 += fi * cos_c
        cF2 += fi * sin_c
    cF1 -= mc * g
    pe += mc * g * cy_
    # ---------------- cage equations of motion (Eq. 5, small tilts, I_y = I_z) ------------
    Icx = P[S.P_ICX]
    Ict = P[S.P_ICT]
    dy[c0 + S.CX] = cvx
    dy[c0 + S.CY] = cvy
    dy[c0 + S.CZ] = cvz
    dy[c0 + S.CPHI] = cwx
    dy[c0 + S.CTY] = cwy
    dy[c0 + S.CTZ] = cwz
    dy[c0 + S.CVX] = cF0 / mc
    dy[c0 + S.CVY] = cF1 / mc
    dy[c0 + S.CVZ] = cF2 / mc
    dy[c0 + S.CWX] = cM0 / Icx
    dy[c0 + S.CWY] = (cM1 - Icx * cwx * cwz) / Ict
    dy[c0 + S.CWZ] = (cM2 + Icx * cwx * cwy) / Ict
    ke += 0.5 * mc * (cvx * cvx + cvy * cvy + cvz * cvz) + 0.5 * Icx * cwx * cwx \
        + 0.5 * Ict * (cwy * cwy + cwz * cwz)
    # ---------------- inner ring ----------------------------------------------------------
    mr = P[S.P_M_R]
    Irt = P[S.P_IRT]
    Irp = P[S.P_IRP]
    # drive power: the spin about the ring axis a = R e_x is imposed
    Mspin = rM0 * R00 + rM1 * R10 + rM2 * R20
    p_in = -Mspin * wi
    # generalised moments conjugate to the tilt rates (W_tilt = ty' (-sin tz, cos tz, 0) + tz' e_z)
    Mty = -stz * rM0 + ctz * rM1
    Mtz = rM2
    dy[r0 + S.RPHI] = wi
    if P[S.P_MODE] > 0.5:
        # displacement-driven: imposed motion; the actuator's power enters as work
        p_in += -(rF0 * vOx + rF1 * vOy + rF2 * vOz) - (Mty * rwy + Mtz * rwz)
        dy[r0 + S.RX] = vOx
        dy[r0 + S.RY] = vOy
        dy[r0 + S.RZ] = vOz
        dy[r0 + S.RTY] = rwy
        dy[r0 + S.RTZ] = rwz
        for k in range(S.RVX, S.NR):
            dy[r0 + k] = 0.0
    else:
        Fax = P[S.P_FA]
        Fry = P[S.P_FR]
        Mz = P[S.P_MZ_APPLIED]
        FxT = rF0 + Fax
        FyT = rF1 + Fry - mr * g
        FzT = rF2
        p_in += Fax * vOx + Fry * vOy + Mz * rwz
        pe += mr * g * Oy
        dy[r0 + S.RX] = vOx
        dy[r0 + S.RY] = vOy
        dy[r0 + S.RZ] = vOz
        dy[r0 + S.RVX] = FxT / mr
        dy[r0 + S.RVY] = FyT / mr
        dy[r0 + S.RVZ] = FzT / mr
        ke += 0.5 * mr * (vOx * vOx + vOy * vOy + vOz * vOz) + 0.5 * Irt * (rwy * rwy + rwz * rwz)
        if P[S.P_FREE_TILT] > 0.5:
            dy[r0 + S.RTY] = rwy
            dy[r0 + S.RTZ] = rwz
            # small-tilt equations in the generalised moments, with the gyroscopic coupling
            # of the imposed spin (skew: it does no work, so the tilt energy balances)
            dy[r0 + S.RWY] = (Mty - Irp * wi * rwz) / Irt
            dy[r0 + S.RWZ] = (Mtz + Mz + Irp * wi * rwy) / Irt
        else:
            dy[r0 + S.RTY] = 0.0
            dy[r0 + S.RTZ] = 0.0
            dy[r0 + S.RWY] = 0.0
            dy[r0 + S.RWZ] = 0.0
    dy[e0 + S.E_IN] = p_in
    dy[e0 + S.E_DISS] = diss
    if want_diag:
        diag[S.D_LAND_FORCE] = Fl
        diag[S.D_LAND_FRICTION] = Flf
        diag[S.D_FRICTION_TORQUE] = oM0
        diag[S.D_DRIVE_TORQUE] = -Mspin
        diag[S.D_RING_FX] = rF0
        diag[S.D_RING_FY] = rF1
        diag[S.D_RING_FZ] = rF2
        diag[S.D_RING_MY] = rM1
        diag[S.D_RING_MZ] = rM2
        diag[S.D_KINETIC_ENERGY] = ke
        diag[S.D_POTENTIAL_ENERGY] = pe
        diag[S.D_POWER_IN] = p_in
        diag[S.D_POWER_DISSIPATED] = diss
        diag[S.D_MAX_PENETRATION] = pen_max
    return pen_max / P[S.P_MAX_PEN]


@njit(cache=True)
def _contact_angle(dx, dy, dz, ca, sa):
    """Angle [rad] between the ball-groove-centre line and the radial plane (0 = radial)."""
    radial = dy * ca + dz * sa
    return math.atan2(abs(dx), abs(radial))
