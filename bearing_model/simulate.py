"""Simulation: ``simulate()`` for whole runs and the stepping ``Simulator`` for co-simulation.

Two coupling modes of the inner ring (the outer ring is fixed):

* ``"load"``: the paper's studies. The inner ring's translations and tilts are integrated
  under the applied axial and radial loads and moment.
* ``"displacement"``: the rotor coupling. The ring's position and velocity are imposed
  (held linear in time over each ``advance``), and the bearing's reaction forces and moments
  on the ring are returned.

A run starts from the equilibrium of the dynamic model's own contact laws at the operating
point (:func:`static_start`: every ball and the ring in force balance with the centrifugal
load of the orbital motion; the ball spin from no-slip kinematics at both contact centres
with outer-race control). That start is close to the Jones-Harris quasi-static solution of
:mod:`bearing_model.quasistatic`, which the tests use as the independent reference. Inside
the dynamics there is no race-control assumption: traction decides every ball's spin.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from . import state as S
from .kernels import ring_rotation
from .integrate import STATUS_MESSAGES, diagnostics, dopri_run, scipy_run, verlet_run
from .model import Model, assemble
from .parameters import BearingSpec, OperatingPoint, check_range
from .results import Result

__all__ = ["SimulationSettings", "StepStatus", "Simulator", "simulate", "static_start"]


@dataclass(frozen=True)
class SimulationSettings:
    """Numerical settings of a run.

    Attributes:
        rtol: relative tolerance of the error control [-].
        atol_position, atol_velocity, atol_rate: absolute tolerances [m, m/s, rad/s].
        max_step: upper bound of the internal step [s].
        min_step: the run stops (status 3) if the controller asks for less [s].
        output_interval: spacing of the recorded outputs [s].
        metric_window: window of the running stability measures (Simulator) [s].
        integrator: "verlet" (compiled adaptive velocity Verlet, second order: the fast
            path), "dopri" (compiled Dormand-Prince 5(4): the accurate path) or a
            ``solve_ivp`` method name ("DOP853", "RK45", "Radau", ...: the reference path).
    """

    rtol: float = 1e-6
    atol_position: float = 1e-8
    atol_velocity: float = 1e-4
    atol_rate: float = 1e-1
    max_step: float = 2e-5
    min_step: float = 1e-11
    output_interval: float = 2e-5
    metric_window: float = 0.02
    integrator: str = "verlet"

    def __post_init__(self) -> None:
        check_range("settings.rtol", self.rtol, 1e-13, 1e-2)
        check_range("settings.atol_position", self.atol_position, 1e-15, 1e-5, unit="m")
        check_range("settings.atol_velocity", self.atol_velocity, 1e-12, 1.0, unit="m/s")
        check_range("settings.atol_rate", self.atol_rate, 1e-10, 100.0, unit="rad/s")
        check_range("settings.max_step", self.max_step, 1e-9, 1e-3, unit="s")
        check_range("settings.min_step", self.min_step, 1e-16, self.max_step, unit="s")
        check_range("settings.output_interval", self.output_interval, 1e-7, 1.0, unit="s")
        check_range("settings.metric_window", self.metric_window, self.output_interval * 10, 100.0, unit="s")
        if self.integrator not in ("dopri", "verlet", "DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA"):
            raise ValueError(f"settings.integrator = {self.integrator!r}; allowed 'verlet', 'dopri' or a solve_ivp "
                             f"method (DOP853, RK45, RK23, Radau, BDF, LSODA)")

    def atol(self, z: int) -> np.ndarray:
        """Absolute tolerance vector for ``z`` balls."""
        return S.default_atol(z, self.atol_position, self.atol_velocity, self.atol_rate)


@dataclass(frozen=True)
class StepStatus:
    """Outcome of :meth:`Simulator.advance`."""

    ok: bool
    message: str
    t: float


# ------------------------------------------------------------------------------------------
# start state
# ------------------------------------------------------------------------------------------
def _ball_kinematics(model: Model, y: np.ndarray) -> None:
    """Set each ball's orbital velocity and spin for no slip in the rolling direction at both
    contact centres and no spin at the outer contact (outer-race control); cage at the mean
    orbital speed. Modifies ``y`` in place. Ring assumed spinning at omega_i about x."""
    P = model.P
    z = model.n_balls
    wi = P[S.P["omega_i"]]
    r0 = S.ring0(z)
    O = y[r0:r0 + 3]
    wm_all = []
    for j in range(z):
        b = S.NB * j
        bx, by, bz = y[b:b + 3]
        rb = model.BP[j, S.BP_R]
        rho = math.hypot(by, bz)
        ca, sa = by / rho, bz / rho
        # outer contact normal (from the ball centre to the contact, in x-r coordinates)
        gr = P[S.P["R_co"]]
        do = np.array([bx - 0.0, rho - gr])
        no = do / np.linalg.norm(do)
        # inner contact normal: in the tilted ring frame, then its axial and radial
        # components in the inertial ball-azimuth frame
        R = np.array(ring_rotation(y[r0 + S.RTY], y[r0 + S.RTZ])).reshape(3, 3)
        up = R.T @ (np.array([bx, by, bz]) - O)
        rho_p = math.hypot(up[1], up[2])
        gp = np.array([P[S.P["x_ci"]], P[S.P["R_ci"]] * up[1] / rho_p, P[S.P["R_ci"]] * up[2] / rho_p])
        n3 = R @ (up - gp)
        n3 /= np.linalg.norm(n3)
        ni = np.array([n3[0], n3[1] * ca + n3[2] * sa])
        # unknowns (w_m, w_x, w_r):   rows: inner rolling, outer rolling, outer spin
        A = np.array([
            [rho, rb * ni[1], -rb * ni[0]],
            [rho, rb * no[1], -rb * no[0]],
            [0.0, no[0], no[1]],
        ])
        rhs_ = np.array([wi * (rho + rb * ni[1]), 0.0, 0.0])
        wm, wx, wr = np.linalg.solve(A, rhs_)
        wm_all.append(wm)
        y[b + S.BVX:b + S.BVZ + 1] = [0.0, -wm * rho * sa, wm * rho * ca]
        y[b + S.BWX:b + S.BWZ + 1] = [wx, wr * ca, wr * sa]
    c0 = S.cage0(z)
    y[c0 + S.CWX] = float(np.mean(wm_all))


def _initial_guess(model: Model, mode: str, ring_pos: np.ndarray | None) -> np.ndarray:
    P = model.P
    z = model.n_balls
    g = model.spec.geometry
    y = np.zeros(S.n_state(z))
    a0 = g.free_contact_angle
    r0 = S.ring0(z)
    if mode == "load":
        fa = max(P[S.P["Fa"]], 1.0)
        q = fa / (z * math.sin(a0))
        d = (q / P[S.P["K_i"]]) ** (2 / 3) + (q / P[S.P["K_o"]]) ** (2 / 3)
        y[r0 + S.RX] = d / math.sin(a0)
    else:
        y[r0:r0 + 5] = ring_pos
    for j in range(z):
        rb = model.BP[j, S.BP_R]
        r_go = P[S.P["r_go"]]
        xb = (r_go - rb) * math.sin(a0)
        rb_c = P[S.P["R_co"]] + (r_go - rb) * math.cos(a0)
        psi = 2.0 * math.pi * j / z
        y[S.NB * j:S.NB * j + 3] = [xb + 0.5 * y[r0 + S.RX], rb_c * math.cos(psi), rb_c * math.sin(psi)]
    return y


def static_start(model: Model, mode: str = "load", ring_pos: np.ndarray | None = None,
                 tol: float = 1e-7) -> tuple[np.ndarray, dict]:
    """Equilibrium start state of the dynamic model at its operating point.

    Unknowns: each ball's axial and radial position (at its nominal azimuth 2 pi j / Z) and,
    in load mode, the ring's x, y, z, ty, tz. Equations: ball force balance with the
    centripetal acceleration of the orbital motion, ring force and moment balance against
    the applied loads; evaluated with the kernel itself (traction, drag and damping off),
    so the start is an equilibrium of exactly the contact laws that the dynamics uses.
    Returns (state vector, info dict with the residual norm [N] and iterations).
    """
    from scipy.optimize import least_squares

    z = model.n_balls
    P0 = model.P.copy()
    P0[S.P["mu_scale"]] = 0.0
    P0[S.P["rho_gas"]] = 0.0
    P0[S.P["rr_alpha"]] = 0.0
    P0[S.P["g"]] = 0.0
    # damping is a dynamic effect: with a tilted ring the balls' orbit about the bearing
    # axis has a small normal velocity against the race, which would bias the equilibrium
    P0[S.P["zeta_race"]] = 0.0
    # the cage is placed after the solve: no pocket or land forces during it
    P0[S.P["K_p"]] = 0.0
    P0[S.P["k_land"]] = 0.0
    nd = S.n_diag(z)
    r0 = S.ring0(z)
    if mode == "displacement":
        P0[S.P["mode"]] = 1.0
        P0[S.P["t_ref"]] = 0.0
        for k, name in enumerate(("imp_x", "imp_y", "imp_z", "imp_ty", "imp_tz")):
            P0[S.P[name]] = ring_pos[k]
        for name in ("imp_vx", "imp_vy", "imp_vz", "imp_wy", "imp_wz"):
            P0[S.P[name]] = 0.0
    y = _initial_guess(model, mode, ring_pos)
    psis = 2.0 * math.pi * np.arange(z) / z
    n_ring = 5 if mode == "load" else 0
    free_tilt = model.P[S.P["free_tilt"]] > 0.5
    scale_x = 1e-6

    def unpack(u: np.ndarray) -> np.ndarray:
        yy = y.copy()
        for j in range(z):
            xb, rho = u[2 * j] * scale_x + y[S.NB * j], u[2 * j + 1] * scale_x + math.hypot(
                y[S.NB * j + 1], y[S.NB * j + 2])
            yy[S.NB * j:S.NB * j + 3] = [xb, rho * math.cos(psis[j]), rho * math.sin(psis[j])]
        if n_ring:
            yy[r0:r0 + 5] = y[r0:r0 + 5] + u[2 * z:2 * z + 5] * np.array(
                [scale_x, scale_x, scale_x, 1e-4, 1e-4])
            # The loads lie in the x-y plane (Fr along +y, moment about z) and the ball set is
            # mirror-symmetric about it, so z = theta_y = 0 exactly; they are held there, as a
            # free ring has almost no stiffness along that direction (a tilt about the
            # pressure centre) and the solver would otherwise wander along it.
            yy[r0 + S.RZ] = 0.0
            yy[r0 + S.RTY] = 0.0
            if not free_tilt:
                yy[r0 + S.RTZ] = 0.0
        _ball_kinematics(model, yy)
        return yy

    def resid(u: np.ndarray) -> np.ndarray:
        yy = unpack(u)
        _, dy = diagnostics(0.0, yy, P0, model.BP, model.GN, model.GW, model.TL, nd)
        out = np.empty(2 * z + n_ring)
        for j in range(z):
            b = S.NB * j
            m = model.BP[j, S.BP_M]
            ca, sa = math.cos(psis[j]), math.sin(psis[j])
            rho = yy[b + 1] * ca + yy[b + 2] * sa
            vt = -yy[b + S.BVY] * sa + yy[b + S.BVZ] * ca
            ar = dy[b + S.BVY] * ca + dy[b + S.BVZ] * sa
            out[2 * j] = m * dy[b + S.BVX]
            out[2 * j + 1] = m * (ar + vt * vt / rho)  # Newton radially with centripetal accel.
        if n_ring:
            mr = P0[S.P["m_r"]]
            it = P0[S.P["Irt"]]
            out[2 * z:2 * z + 3] = mr * dy[r0 + S.RVX:r0 + S.RVZ + 1]
            out[2 * z + 3:2 * z + 5] = it * dy[r0 + S.RWY:r0 + S.RWZ + 1] * (100.0 if free_tilt else 0.0)
            out[2 * z + 2] = 0.0  # z and theta_y held by symmetry
            out[2 * z + 3] = 0.0
        return out

    u0 = np.zeros(2 * z + n_ring)
    sol = least_squares(resid, u0, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=4000)
    yy = unpack(sol.x)
    # cage concentric with the ring, at the balls' mean axial position, phase 0
    c0 = S.cage0(z)
    yy[c0 + S.CX] = float(np.mean(yy[0:S.NB * z:S.NB]))
    yy[c0 + S.CY] = yy[r0 + S.RY]
    yy[c0 + S.CZ] = yy[r0 + S.RZ]
    res = float(np.max(np.abs(sol.fun))) if sol.fun.size else 0.0
    return yy, {"residual_N": res, "nfev": int(sol.nfev), "success": bool(sol.success and res < 1e-3)}


# ------------------------------------------------------------------------------------------
# results assembly
# ------------------------------------------------------------------------------------------
def _series_from(model: Model, T: np.ndarray, Y: np.ndarray, Dg: np.ndarray, omega: np.ndarray,
                 epi_per_omega: float) -> dict:
    z = model.n_balls
    c0, r0, e0 = S.cage0(z), S.ring0(z), S.energy0(z)
    s: dict[str, np.ndarray] = {}
    s["cage_x"] = Y[:, c0 + S.CX]
    s["cage_y"] = Y[:, c0 + S.CY]
    s["cage_z"] = Y[:, c0 + S.CZ]
    s["cage_vy"] = Y[:, c0 + S.CVY]
    s["cage_vz"] = Y[:, c0 + S.CVZ]
    s["cage_speed"] = Y[:, c0 + S.CWX]
    epi = epi_per_omega * omega
    with np.errstate(divide="ignore", invalid="ignore"):
        s["cage_slip"] = np.where(epi > 0, 1.0 - s["cage_speed"] / np.where(epi > 0, epi, 1.0), 0.0)
    s["cage_tilt_y"] = Y[:, c0 + S.CTY]
    s["cage_tilt_z"] = Y[:, c0 + S.CTZ]
    by = Y[:, 1:S.NB * z:S.NB]
    bz = Y[:, 2:S.NB * z:S.NB]
    vby = Y[:, S.BVY:S.NB * z:S.NB]
    vbz = Y[:, S.BVZ:S.NB * z:S.NB]
    s["ball_orbital_speed"] = (by * vbz - bz * vby) / (by * by + bz * bz)
    wx = Y[:, S.BWX:S.NB * z:S.NB]
    wy = Y[:, S.BWY:S.NB * z:S.NB]
    wz = Y[:, S.BWZ:S.NB * z:S.NB]
    s["ball_spin_speed"] = np.sqrt(wx * wx + wy * wy + wz * wz)
    for name in ("Qi", "Qo", "alpha_i", "alpha_o", "pocket_force", "pocket_friction"):
        s[name] = Dg[:, S.diag_slice(name, z)]
    for name in ("land_force", "land_friction", "friction_torque", "drive_torque", "ring_Fx", "ring_Fy",
                 "ring_Fz", "ring_My", "ring_Mz", "kinetic_energy", "potential_energy"):
        s[name] = Dg[:, S.diag_slice(name, z)]
    s["ring_x"] = Y[:, r0 + S.RX]
    s["ring_y"] = Y[:, r0 + S.RY]
    s["ring_z"] = Y[:, r0 + S.RZ]
    s["ring_ty"] = Y[:, r0 + S.RTY]
    s["ring_tz"] = Y[:, r0 + S.RTZ]
    s["shaft_speed"] = omega
    s["work_in"] = Y[:, e0 + S.E_IN]
    s["work_dissipated"] = Y[:, e0 + S.E_DISS]
    return {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in s.items()}


def _params_dict(spec: BearingSpec, op: OperatingPoint, mode: str, settings: SimulationSettings) -> dict:
    d = {"spec": spec.to_dict(), "operating": op.to_dict(), "mode": mode,
         "settings": dataclasses.asdict(settings)}
    return d


# ------------------------------------------------------------------------------------------
# stepping API
# ------------------------------------------------------------------------------------------
_RING_NAMES = ("x", "y", "z", "theta_y", "theta_z")
_HEADER = 20  # t, h, omega, Fa, Fr, Mz, t_ref, pos5, vel5, n_buf, head, mode


_IMP_POS = ("imp_x", "imp_y", "imp_z", "imp_ty", "imp_tz")
_IMP_VEL = ("imp_vx", "imp_vy", "imp_vz", "imp_wy", "imp_wz")
_REACTION_KEYS = [S.D[n] for n in ("ring_Fx", "ring_Fy", "ring_Fz", "ring_My", "ring_Mz")]


def _central_stiffness(reaction, base: np.ndarray, step: float) -> np.ndarray:
    """-d reaction / d ring position (5 x 5) by central differences about ``base``; steps
    ``step`` [m] for the translations and ``10 step`` [rad] for the tilts."""
    steps = np.array([step, step, step, step * 10, step * 10])
    K = np.zeros((5, 5))
    for k in range(5):
        f = []
        for sgn in (1.0, -1.0):
            pos = base.copy()
            pos[k] += sgn * steps[k]
            f.append(np.asarray(reaction(pos), dtype=float))
        K[:, k] = -(f[0] - f[1]) / (2.0 * steps[k])
    return K


class Simulator:
    """A bearing that can be advanced in time, for co-simulation and long runs.

    All inputs in SI. See the module docstring for the two modes. The complete mutable state
    (time, state vector, step size, inputs, running-metric buffer) round-trips bit-exactly
    through :meth:`get_state` / :meth:`set_state`.
    """

    _BUF_COLS = ("t", "cage_y", "cage_z", "cage_vy", "cage_vz", "cage_speed", "max_pocket_force", "land_force")

    def __init__(self, spec: BearingSpec, op: OperatingPoint, mode: str = "load",
                 settings: SimulationSettings | None = None, keep_history: bool = True):
        if mode not in ("load", "displacement"):
            raise ValueError(f"mode = {mode!r}; allowed 'load' or 'displacement'")
        self.spec = spec
        self.op = op
        self.mode = mode
        self.settings = settings or SimulationSettings()
        self.model = assemble(spec, op, mode)
        self.z = self.model.n_balls
        self._nd = S.n_diag(self.z)
        self._atol = self.settings.atol(self.z)
        self._partner = S.position_partners(self.z)
        self.keep_history = keep_history
        self.t = 0.0
        self.h = 1e-7
        self.y: np.ndarray | None = None
        self._next_out = 0.0
        nbuf = int(round(self.settings.metric_window / self.settings.output_interval)) + 1
        self._buf = np.zeros((nbuf, len(self._BUF_COLS)))
        self._n_buf = 0
        self._head = 0
        self._hist_T: list[np.ndarray] = []
        self._hist_Y: list[np.ndarray] = []
        self._hist_D: list[np.ndarray] = []
        self._hist_W: list[np.ndarray] = []
        self.start_info: dict = {}
        g = self.model.spec.geometry
        self.start_contact_angle = float(g.free_contact_angle)
        self.epicyclic_ratio = 0.5 * (1.0 - g.gamma)  # until initialize() knows the loaded angle
        self.wall_time = 0.0
        self.n_steps = 0
        self.n_rejected = 0
        self.n_rhs = 0

    # -- inputs ------------------------------------------------------------------------
    @property
    def P(self) -> np.ndarray:
        """The packed parameter array (inputs live in it)."""
        return self.model.P

    def set_shaft_speed(self, omega: float) -> None:
        """Inner-ring speed [rad/s]."""
        check_range("inner_ring.speed", omega, 0.0, 6283.2, unit="rad/s")
        self.P[S.P["omega_i"]] = float(omega)

    def set_loads(self, axial: float, radial: float, moment: float = 0.0) -> None:
        """Applied loads on the inner ring (load mode only) [N, N, N m]."""
        if self.mode != "load":
            raise ValueError("set_loads: the simulator is in 'displacement' mode; loads apply in 'load' mode")
        check_range("load.axial", axial, 1.0, 20000.0, unit="N")
        check_range("load.radial", radial, 0.0, 20000.0, unit="N")
        check_range("load.moment", moment, -500.0, 500.0, unit="N m")
        self.P[S.P["Fa"]] = float(axial)
        self.P[S.P["Fr"]] = float(radial)
        self.P[S.P["Mz_applied"]] = float(moment)

    def set_ring_motion(self, pos, vel) -> None:
        """Imposed inner-ring position (x, y, z, theta_y, theta_z) [m, rad] and rates [m/s, rad/s]
        at the current time (displacement mode only)."""
        if self.mode != "displacement":
            raise ValueError("set_ring_motion: the simulator is in 'load' mode; motion is imposed in "
                             "'displacement' mode")
        pos = np.asarray(pos, dtype=float).reshape(5)
        vel = np.asarray(vel, dtype=float).reshape(5)
        lim = (5e-4, 5e-4, 5e-4, 5e-3, 5e-3)
        for k in range(5):
            check_range(f"inner_ring.{_RING_NAMES[k]}", pos[k], -lim[k], lim[k], unit="m" if k < 3 else "rad")
            check_range(f"inner_ring.d{_RING_NAMES[k]}", vel[k], -10.0 if k < 3 else -100.0,
                        10.0 if k < 3 else 100.0, unit="m/s" if k < 3 else "rad/s")
        P = self.P
        P[S.P["t_ref"]] = self.t
        for k, name in enumerate(("imp_x", "imp_y", "imp_z", "imp_ty", "imp_tz")):
            P[S.P[name]] = pos[k]
        for k, name in enumerate(("imp_vx", "imp_vy", "imp_vz", "imp_wy", "imp_wz")):
            P[S.P[name]] = vel[k]
        if self.y is not None:
            r0 = S.ring0(self.z)
            self.y[r0:r0 + 5] = pos

    # -- life cycle ----------------------------------------------------------------------
    def initialize(self, ring_pos=None) -> dict:
        """Static equilibrium start at t = 0 (see :func:`static_start`)."""
        if self.mode == "displacement":
            if ring_pos is None:
                ring_pos = np.array([self.P[S.P[n]] for n in ("imp_x", "imp_y", "imp_z", "imp_ty", "imp_tz")])
                if not np.any(ring_pos):
                    ring_pos = self.equilibrium_ring_position()
                    self.set_ring_motion(ring_pos, np.zeros(5))
            ring_pos = np.asarray(ring_pos, dtype=float)
        y, info = static_start(self.model, self.mode, ring_pos)
        self.y = y
        # Cage slip is measured against the pure-rolling (epicyclic) cage speed at the loaded
        # contact angle of the start: w_c = (w_i / 2)(1 - Dw cos(alpha) / d_m), alpha the mean
        # of the inner and outer contact angles over the balls.
        d, _ = diagnostics(0.0, y, self.model.P, self.model.BP, self.model.GN, self.model.GW, self.model.TL,
                           self._nd)
        z = self.z
        alpha = 0.5 * (np.mean(d[S.diag_slice("alpha_i", z)]) + np.mean(d[S.diag_slice("alpha_o", z)]))
        g = self.model.spec.geometry
        self.start_contact_angle = float(alpha)
        self.epicyclic_ratio = 0.5 * (1.0 - g.ball_diameter * math.cos(alpha) / g.pitch_diameter)
        self.t = 0.0
        self.h = 1e-7
        self._next_out = 0.0
        self.start_info = info
        return info

    def equilibrium_ring_position(self) -> np.ndarray:
        """Ring position (x, y, z, theta_y, theta_z) [m, rad] that carries the operating
        point's loads: a load-mode static solve at the current speed."""
        op = dataclasses.replace(self.op, shaft_speed=float(self.P[S.P["omega_i"]]))
        m = assemble(self.spec, op, "load")
        y, _ = static_start(m, "load")
        r0 = S.ring0(self.z)
        return y[r0:r0 + 5].copy()

    def advance(self, t_end: float) -> StepStatus:
        """Integrate to ``t_end`` [s]. On failure the state stays at the last good point."""
        if self.y is None:
            raise RuntimeError("advance: call initialize() first")
        if not math.isfinite(t_end) or t_end < self.t:
            raise ValueError(f"advance: t_end = {t_end!r} must be finite and >= the current time {self.t!r}")
        if t_end == self.t:
            return StepStatus(True, "ok", self.t)
        s = self.settings
        dt_out = s.output_interval
        n_cap = int((t_end - self._next_out) / dt_out) + 2
        n_cap = max(n_cap, 1)
        Yo = np.empty((n_cap, self.y.size))
        Do = np.empty((n_cap, self._nd))
        To = np.empty(n_cap)
        t0w = time.perf_counter()
        m = self.model
        # A call starting from a step below min_step stops at once with "step size fell below
        # h_min". The integrators used to return a last step clipped to land on t_end, which
        # can be a few picoseconds (measured: co-simulation at a 1580 N side load, the FMU's
        # step at t = 0.1113 s); they now return the controller's proposal, and this floor
        # stays as a guard for a step restored from a state or set from outside.
        h0 = max(self.h, s.min_step)
        if s.integrator in ("dopri", "verlet"):
            if s.integrator == "dopri":
                t, y, h, n_out, status, steps, rej, nrhs = dopri_run(
                    self.t, self.y, t_end, h0, s.max_step, s.min_step, s.rtol, self._atol,
                    m.P, m.BP, m.GN, m.GW, m.TL, self._next_out, dt_out, Yo, Do, To, 50_000_000)
            else:
                t, y, h, n_out, status, steps, rej, nrhs = verlet_run(
                    self.t, self.y, t_end, h0, s.max_step, s.min_step, s.rtol, self._atol,
                    m.P, m.BP, m.GN, m.GW, m.TL, self._next_out, dt_out, Yo, Do, To, 50_000_000,
                    self._partner)
            self.n_steps += steps
            self.n_rejected += rej
            self.n_rhs += nrhs
        else:
            t_eval = self._next_out + dt_out * np.arange(n_cap)
            t_eval = np.clip(t_eval[t_eval <= t_end + 1e-15], self.t, t_end)
            sol = scipy_run(m, self.y, self.t, t_end, t_eval, method=s.integrator, rtol=s.rtol,
                            atol=self._atol)
            n_out = sol.t.size
            for k in range(n_out):
                Yo[k] = sol.y[:, k]
                Do[k], _ = diagnostics(sol.t[k], Yo[k], m.P, m.BP, m.GN, m.GW, m.TL, self._nd)
                To[k] = sol.t[k]
            status = 0 if sol.success else 3
            t, y, h = (t_end, sol.y[:, -1].copy(), self.h) if sol.success else (self.t, self.y, self.h)
            self.n_rhs += sol.nfev
        self.wall_time += time.perf_counter() - t0w
        self.t, self.y, self.h = float(t), y, float(h)
        self._next_out += n_out * dt_out
        if n_out:
            self._record(To[:n_out], Yo[:n_out], Do[:n_out])
        if status != 0:
            return StepStatus(False, f"diverged at t={self.t:.6g} s: {STATUS_MESSAGES[status]}", self.t)
        return StepStatus(True, "ok", self.t)

    def _record(self, T, Y, Dg) -> None:
        z = self.z
        c0 = S.cage0(z)
        pocket = Dg[:, S.diag_slice("pocket_force", z)]
        rows = np.column_stack([T, Y[:, c0 + S.CY], Y[:, c0 + S.CZ], Y[:, c0 + S.CVY], Y[:, c0 + S.CVZ],
                                Y[:, c0 + S.CWX], pocket.max(axis=1), Dg[:, S.D["land_force"]]])
        nb = self._buf.shape[0]
        for row in rows[-nb:]:
            self._buf[self._head] = row
            self._head = (self._head + 1) % nb
            self._n_buf = min(self._n_buf + 1, nb)
        if self.keep_history:
            self._hist_T.append(T.copy())
            self._hist_Y.append(Y.copy())
            self._hist_D.append(Dg.copy())
            self._hist_W.append(np.full(T.size, self.P[S.P["omega_i"]]))

    # -- outputs -------------------------------------------------------------------------
    def _diag_now(self):
        m = self.model
        return diagnostics(self.t, self.y, m.P, m.BP, m.GN, m.GW, m.TL, self._nd)

    def reactions(self) -> np.ndarray:
        """Bearing force and moment on the inner ring [Fx, Fy, Fz, My, Mz] [N, N m]."""
        d, _ = self._diag_now()
        return np.array([d[S.D["ring_Fx"]], d[S.D["ring_Fy"]], d[S.D["ring_Fz"]], d[S.D["ring_My"]],
                         d[S.D["ring_Mz"]]])

    def contact_stiffness(self, step: float = 1e-8) -> np.ndarray:
        """Stiffness of the dynamic model about the current state, 5 x 5
        -d(reaction)/d(ring position) [N/m, N/rad, N m/m, N m/rad] with the balls and the cage
        held where they are (central differences of the kernel's ring force, ring velocities
        unchanged; no time step). This is what the shaft feels over times shorter than the
        ball-contact resonance (~50 kHz here): the inner contacts alone, roughly twice the
        quasi-static :meth:`stiffness`, in which the outer contacts act in series. A
        co-simulation master uses it to stabilise the rotor-bearing loop. ``step`` [m] (tilts
        ``10 step`` rad). Cost: ten kernel evaluations."""
        if self.y is None:
            raise ValueError("contact_stiffness: the simulator is not initialized (call initialize())")
        m, r0 = self.model, S.ring0(self.z)
        P = m.P.copy()
        P[S.P["t_ref"]] = self.t
        base = self.y[r0:r0 + 5].copy()
        if self.mode == "displacement":  # the kernel reads the imposed position from P at t_ref
            base = np.array([m.P[S.P[n]] for n in _IMP_POS]) + np.array(
                [m.P[S.P[n]] for n in _IMP_VEL]) * (self.t - m.P[S.P["t_ref"]])

        def reaction(pos):
            y = self.y.copy()
            y[r0:r0 + 5] = pos
            for kk, name in enumerate(_IMP_POS):
                P[S.P[name]] = pos[kk]
            d, _ = diagnostics(self.t, y, P, m.BP, m.GN, m.GW, m.TL, self._nd)
            return d[_REACTION_KEYS]

        return _central_stiffness(reaction, base, step)

    def stiffness(self, step: float = 1e-6) -> np.ndarray:
        """Quasi-static stiffness -d(reaction)/d(ring position), 5 x 5 [N/m, N/rad, N m/m, N m/rad],
        by central differences of the static equilibrium (balls re-equilibrated) about the
        current ring position at the current speed."""
        r0 = S.ring0(self.z)
        base = self.y[r0:r0 + 5].copy() if self.y is not None else self.equilibrium_ring_position()
        m = assemble(self.spec, dataclasses.replace(self.op, shaft_speed=float(self.P[S.P["omega_i"]])),
                     "displacement")

        def reaction(pos):
            y, _ = static_start(m, "displacement", pos)
            for kk, name in enumerate(_IMP_POS):  # the kernel reads the imposed ring position from P
                m.P[S.P[name]] = pos[kk]
            m.P[S.P["t_ref"]] = 0.0
            d, _ = diagnostics(0.0, y, m.P, m.BP, m.GN, m.GW, m.TL, self._nd)
            return d[_REACTION_KEYS]

        return _central_stiffness(reaction, base, step)

    def outputs(self) -> dict[str, float]:
        """Instantaneous scalar outputs at the current time (SI)."""
        d, _ = self._diag_now()
        z = self.z
        c0 = S.cage0(z)
        y = self.y
        wc = y[c0 + S.CWX]
        epi = self.epicyclic_ratio * self.P[S.P["omega_i"]]
        ry, rz = y[c0 + S.CY], y[c0 + S.CZ]
        vy, vz = y[c0 + S.CVY], y[c0 + S.CVZ]
        return {
            "cage_speed": float(wc),
            "cage_slip": float(1.0 - wc / epi) if epi > 0 else 0.0,
            "cage_y": float(ry), "cage_z": float(rz),
            "cage_whirl_speed": float(math.hypot(vy, vz)),
            "friction_torque": float(d[S.D["friction_torque"]]),
            "drive_torque": float(d[S.D["drive_torque"]]),
            "max_pocket_force": float(np.max(d[S.diag_slice("pocket_force", z)])),
            "land_force": float(d[S.D["land_force"]]),
        }

    def window_metrics(self, window: float | None = None) -> dict:
        """Running stability measures over the last ``window`` seconds of recorded outputs."""
        from .stability import classify_orbit, whirl_speed_deviation

        nb = self._buf.shape[0]
        if self._n_buf == 0:
            return {"sigma_v": math.nan, "orbit_class": "undetermined", "orbit_class_code": -1,
                    "max_pocket_force": math.nan, "max_land_force": math.nan, "n_samples": 0}
        idx = (self._head - self._n_buf + np.arange(self._n_buf)) % nb
        b = self._buf[idx]
        if window is not None:
            b = b[b[:, 0] >= b[-1, 0] - window]
        v = np.hypot(b[:, 3], b[:, 4])
        out = {"max_pocket_force": float(b[:, 6].max()), "max_land_force": float(b[:, 7].max()),
               "n_samples": int(b.shape[0])}
        try:
            out["sigma_v"] = float(whirl_speed_deviation(v))
        except ValueError:
            out["sigma_v"] = math.nan
        codes = {"point": 0, "circle": 1, "periodic": 2, "polygonal/chaotic": 3}
        try:
            oc = classify_orbit(b[:, 0], b[:, 1], b[:, 2], self.model.spec.cage.guide_clearance,
                                cage_speed=float(np.mean(b[:, 5])))
            out["orbit_class"] = oc.label
            out["orbit_class_code"] = codes.get(oc.label, -1)
        except ValueError:
            out["orbit_class"] = "undetermined"
            out["orbit_class_code"] = -1
        return out

    # -- state ---------------------------------------------------------------------------
    def get_state(self) -> np.ndarray:
        """Flat float64 copy of everything mutable (bit-exact round trip with set_state)."""
        P = self.P
        hdr = np.zeros(_HEADER)
        hdr[0:7] = [self.t, self.h, P[S.P["omega_i"]], P[S.P["Fa"]], P[S.P["Fr"]], P[S.P["Mz_applied"]],
                    P[S.P["t_ref"]]]
        hdr[7:12] = [P[S.P[n]] for n in ("imp_x", "imp_y", "imp_z", "imp_ty", "imp_tz")]
        hdr[12:17] = [P[S.P[n]] for n in ("imp_vx", "imp_vy", "imp_vz", "imp_wy", "imp_wz")]
        hdr[17:20] = [self._n_buf, self._head, self._next_out]
        y = self.y if self.y is not None else np.full(S.n_state(self.z), np.nan)
        return np.concatenate([hdr, y, self._buf.ravel()])

    def set_state(self, arr) -> None:
        """Restore a state from :meth:`get_state` (same spec, mode and settings)."""
        arr = np.asarray(arr, dtype=np.float64)
        n = S.n_state(self.z)
        if arr.size != _HEADER + n + self._buf.size:
            raise ValueError(f"set_state: state has {arr.size} numbers; expected {_HEADER + n + self._buf.size}")
        P = self.P
        self.t, self.h = float(arr[0]), float(arr[1])
        for k, name in enumerate(("omega_i", "Fa", "Fr", "Mz_applied", "t_ref")):
            P[S.P[name]] = arr[2 + k]
        for k, name in enumerate(("imp_x", "imp_y", "imp_z", "imp_ty", "imp_tz", "imp_vx", "imp_vy", "imp_vz",
                                  "imp_wy", "imp_wz")):
            P[S.P[name]] = arr[7 + k]
        self._n_buf, self._head, self._next_out = int(arr[17]), int(arr[18]), float(arr[19])
        y = arr[_HEADER:_HEADER + n].copy()
        self.y = None if np.all(np.isnan(y)) else y
        self._buf = arr[_HEADER + n:].reshape(self._buf.shape).copy()

    # -- results -------------------------------------------------------------------------
    def result(self, status: str = "ok") -> Result:
        """Everything recorded since :meth:`initialize` as a :class:`Result`."""
        z = self.z
        if self._hist_T:
            T = np.concatenate(self._hist_T)
            Y = np.concatenate(self._hist_Y)
            Dg = np.concatenate(self._hist_D)
            W = np.concatenate(self._hist_W)
        else:
            T = np.zeros(0)
            Y = np.zeros((0, S.n_state(z)))
            Dg = np.zeros((0, self._nd))
            W = np.zeros(0)
        series = _series_from(self.model, T, Y, Dg, W, self.epicyclic_ratio)
        hot = self.model.spec
        meta = {
            "epicyclic_cage_speed": float(self.epicyclic_ratio * self.P[S.P["omega_i"]]),
            "epicyclic_ratio": float(self.epicyclic_ratio),
            "start_contact_angle": float(self.start_contact_angle),
            "pocket_clearance": float(hot.cage.pocket_clearance),
            "guide_clearance": float(hot.cage.guide_clearance),
            "radial_clearance": float(hot.geometry.radial_clearance),
            "n_balls": int(z),
            "shaft_speed": float(self.P[S.P["omega_i"]]),
            "wall_time": float(self.wall_time),
            "n_steps": int(self.n_steps),
            "n_rejected": int(self.n_rejected),
            "n_rhs": int(self.n_rhs),
            "start_residual_N": float(self.start_info.get("residual_N", math.nan)),
            "cage_mass": float(self.model.P[S.P["m_c"]]),
        }
        return Result(t=T, series=series, params=_params_dict(self.spec, self.op, self.mode, self.settings),
                      status=status, meta=meta)


def simulate(spec: BearingSpec | None = None, op: OperatingPoint | None = None, duration: float = 0.2,
             mode: str = "load", settings: SimulationSettings | None = None, progress: bool = False,
             chunk: float = 0.005) -> Result:
    """Run the bearing from its static start for ``duration`` seconds and return a Result.

    On divergence the run stops with ``Result.status`` naming the cause, keeping the outputs
    up to the last good point.
    """
    spec = spec or BearingSpec()
    op = op or OperatingPoint()
    check_range("duration", duration, 0.0, 100.0, lo_open=True, unit="s")
    sim = Simulator(spec, op, mode, settings)
    sim.initialize()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(duration * 1000.0, 3), unit="ms", desc="simulating", leave=False)
    status = "ok"
    t = 0.0
    while t < duration - 1e-15:
        t_next = min(duration, t + chunk)
        st = sim.advance(t_next)
        if bar is not None:
            bar.update(round((sim.t - t) * 1000.0, 3))
        t = sim.t
        if not st.ok:
            status = st.message
            break
    if bar is not None:
        bar.close()
    return sim.result(status)
