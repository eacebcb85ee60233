"""State-vector layout and packed parameter array, in one place.

The numba kernels see the bearing as flat float64 arrays; this module is the only place that
knows where each quantity lives. Inertial frame: x along the bearing axis, y and z radial
(the paper's X, Y, Z); the outer ring is fixed, the inner ring spins about +x.

State vector ``y`` (length ``n_state(Z)``), SI units:

* balls, 9 per ball, ball j at ``BALL0 + 9 j``: position x, y, z [m]; velocity vx, vy, vz
  [m/s]; angular velocity wx, wy, wz [rad/s] in inertial axes (an isotropic sphere needs no
  attitude: J dw/dt = M exactly).
* cage, 12 at ``cage0(Z)``: centre x, y, z [m]; spin angle phi about x [rad]; small tilts
  ty, tz about y and z [rad]; vx, vy, vz [m/s]; spin rate wx and tilt rates wy, wz [rad/s].
* inner ring, 11 at ``ring0(Z)``: centre x, y, z [m]; tilts ty, tz [rad]; spin angle phi
  [rad]; vx, vy, vz [m/s]; tilt rates wy, wz [rad/s]. Its spin rate is an input.
* energy accounts, 2 at ``energy0(Z)``: work done on the bearing by the drive and the
  loads [J], and work dissipated by friction, traction, damping and drag [J].
"""
from __future__ import annotations

import numpy as np

# --- per-ball block -------------------------------------------------------------------
NB = 9  # states per ball
BX, BY, BZ, BVX, BVY, BVZ, BWX, BWY, BWZ = range(9)
# --- cage block (offsets inside the block) --------------------------------------------
NC = 12
CX, CY, CZ, CPHI, CTY, CTZ, CVX, CVY, CVZ, CWX, CWY, CWZ = range(12)
# --- inner-ring block -----------------------------------------------------------------
NR = 11
RX, RY, RZ, RTY, RTZ, RPHI, RVX, RVY, RVZ, RWY, RWZ = range(11)
NE = 2
E_IN, E_DISS = range(2)


def cage0(z: int) -> int:
    """Index of the first cage state."""
    return NB * z


def ring0(z: int) -> int:
    """Index of the first inner-ring state."""
    return NB * z + NC


def energy0(z: int) -> int:
    """Index of the first energy account."""
    return NB * z + NC + NR


def n_state(z: int) -> int:
    """Length of the state vector for ``z`` balls."""
    return NB * z + NC + NR + NE


# --- packed scalar parameters P --------------------------------------------------------
_P_NAMES = [
    "Z", "mode",                       # mode 0 load-driven, 1 displacement-driven
    "omega_i",                         # inner-ring spin rate [rad/s]
    "Fa", "Fr", "Mz_applied",          # applied loads on the inner ring (load mode) [N, N m]
    # imposed ring motion (displacement mode): position at t_ref and rate
    "t_ref", "imp_x", "imp_y", "imp_z", "imp_ty", "imp_tz",
    "imp_vx", "imp_vy", "imp_vz", "imp_wy", "imp_wz",
    # grooves
    "x_ci", "R_ci", "r_gi",            # inner groove centre axial offset, radius; groove radius [m]
    "R_co", "r_go",                    # outer groove centre radius; groove radius [m]
    "K_i", "K_o", "Kc3_i", "Kc3_o", "acoef_i", "bcoef_i", "acoef_o", "bcoef_o",  # Hertz Q = K d^1.5, a = ac Q^1/3
    "Rd_i", "Rd_o",                    # radius of the deformed contact surface along the major axis [m]
    "Rx_i", "Rx_o",                    # effective radius in the rolling direction [m]
    "wbar_i", "wbar_o",                # E* R_eq^2 of each race contact for Eq. (2) [N]
    "zeta_race",
    # traction
    "mu_scale", "rr_alpha", "slip_reg", "n_strips",
    # cage
    "m_c", "Icx", "Ict", "r_pocket_c", "R_pocket", "K_p", "zeta_pocket", "mu_pocket", "v_reg_pocket",
    "R_land", "R_cage_bore", "k_land", "zeta_land", "mu_land", "c_land_squeeze", "cage_imbalance",
    "R_cage_out", "cage_width",
    # ring
    "m_r", "Irt", "Irp", "free_tilt",
    # gas and gravity
    "rho_gas", "mu_gas", "Cd", "drag_scale", "g",
    # outer-ring imperfections
    "imp_active", "wav_amp", "wav_order", "def_depth", "def_angle", "def_width", "mis_y", "mis_z",
    # divergence bound
    "max_pen",
]
P = {name: i for i, name in enumerate(_P_NAMES)}
NP = len(_P_NAMES)

# The same indices as module constants for the numba kernels (global ints are compile-time
# constants there).
globals().update({f"P_{name.upper()}": i for name, i in P.items()})

# per-ball parameter table BP[j, :]
BP_R, BP_M, BP_J, BP_COS, BP_SIN = range(5)  # radius, mass, inertia, cos/sin of 2 pi j / Z
NBP = 5

# --- diagnostics written at output times -----------------------------------------------
# scalars first, then per-ball blocks of Z each
DIAG_SCALARS = [
    "land_force", "land_friction", "friction_torque", "drive_torque",
    "ring_Fx", "ring_Fy", "ring_Fz", "ring_My", "ring_Mz",
    "kinetic_energy", "potential_energy", "power_in", "power_dissipated", "max_penetration",
]
DIAG_PER_BALL = ["Qi", "Qo", "alpha_i", "alpha_o", "pocket_force", "pocket_friction",
                 "slip_i", "slip_o"]
D = {name: i for i, name in enumerate(DIAG_SCALARS)}
NDS = len(DIAG_SCALARS)
globals().update({f"D_{name.upper()}": i for name, i in D.items()})
for _k, _name in enumerate(DIAG_PER_BALL):
    globals()[f"DB_{_name.upper()}"] = _k


def n_diag(z: int) -> int:
    """Length of the diagnostics vector."""
    return NDS + len(DIAG_PER_BALL) * z


def diag_slice(name: str, z: int) -> slice | int:
    """Where a named diagnostic lives in the diagnostics vector."""
    if name in D:
        return D[name]
    k = DIAG_PER_BALL.index(name)
    return slice(NDS + k * z, NDS + (k + 1) * z)


def default_atol(z: int, pos: float = 1e-9, vel: float = 1e-5, rate: float = 1e-2) -> np.ndarray:
    """Absolute tolerances per state [m, m/s, rad, rad/s, J]; the energy accounts are excluded."""
    a = np.empty(n_state(z))
    for j in range(z):
        b = NB * j
        a[b:b + 3] = pos
        a[b + 3:b + 6] = vel
        a[b + 6:b + 9] = rate
    c = cage0(z)
    a[c:c + 3] = pos
    a[c + CPHI] = 1e-6
    a[c + CTY:c + CTZ + 1] = 1e-7
    a[c + CVX:c + CVZ + 1] = vel
    a[c + CWX:c + CWZ + 1] = rate
    r = ring0(z)
    a[r:r + 3] = pos
    a[r + RTY:r + RTZ + 1] = 1e-7
    a[r + RPHI] = 1e6  # the spin angle is a pure integral of the input: not error-controlled
    a[r + RVX:r + RVZ + 1] = vel
    a[r + RWY:r + RWZ + 1] = rate
    e = energy0(z)
    a[e:e + NE] = 1e30  # accounts, not dynamics
    return a


def position_partners(z: int) -> np.ndarray:
    """For each state: the index of the state that is its time derivative when it is a
    position whose rate is itself a state (ball and cage positions and angles, ring position
    and tilts), -2 for a position whose rate is not a state (the ring spin angle), and -1 for
    velocity-like states (velocities, angular velocities, energy accounts)."""
    p = np.full(n_state(z), -1, dtype=np.int64)
    for j in range(z):
        b = NB * j
        p[b + BX], p[b + BY], p[b + BZ] = b + BVX, b + BVY, b + BVZ
    c = cage0(z)
    for q, v in ((CX, CVX), (CY, CVY), (CZ, CVZ), (CPHI, CWX), (CTY, CWY), (CTZ, CWZ)):
        p[c + q] = c + v
    r = ring0(z)
    for q, v in ((RX, RVX), (RY, RVY), (RZ, RVZ), (RTY, RWY), (RTZ, RWZ)):
        p[r + q] = r + v
    p[r + RPHI] = -2
    return p
