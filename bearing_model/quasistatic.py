r"""Jones-Harris quasi-static equilibrium of the angular contact ball bearing.

Harris & Kotzalas, *Rolling Bearing Analysis*, 5th ed., Vol. 2 ("Advanced Concepts"),
Ch. 3 (high-speed ball bearings, A. B. Jones' method) and the ball kinematics it rests on.
Everything is SI: m, N, N m, rad, rad/s. Arrays are 0-based, ball j at azimuth
psi_j = 2 pi j / Z measured from +y towards +z.

Geometry (the convention of :mod:`bearing_model.kernels`)
---------------------------------------------------------
Outer ring fixed; inertial x = bearing axis. The outer groove-curvature-centre circle lies at
x = 0 with radius R_co = d_o/2 - f_o Dw; the inner one, in the inner-ring frame, at
x = x_ci = A sin(alpha0) with radius R_ci = d_i/2 + f_i Dw, A = (f_i + f_o - 1) Dw. In this
reference position every ball just touches both races (R_ci - R_co = A cos alpha0). The inner
ring is displaced by ``(dx, dy, dz, theta_y, theta_z)``: a point u of the ring moves to
O + R u with the rotation R = Rz(theta_z) Ry(theta_y), O = (dx, dy, dz) (the attitude the
dynamics kernel uses).

For a ball centre b the approach at a contact is delta = |b - g| + Dw_j/2 - f Dw (g = nearest
point of the groove-centre circle, Dw_j the ball's own diameter, f Dw the groove radius) and
Q = K delta^1.5 (Hertz, :mod:`bearing_model.hertz`; K at gamma = Dw cos(alpha0)/d_m, as in the
dynamics kernel). The normal n = (b - g)/|b - g|; the force on the ball is -Q n.

Unknowns and equations
----------------------
Per ball (Jones): the ball centre in its azimuth plane, x_b (axial) and r_b (radial), i.e.
X1 = x_b, X2 = r_b - R_co relative to the outer groove centre; the deflections follow from
them, so Jones' four unknowns per ball reduce to two. The ball is held at its azimuth by the
cage: its axial and radial force balances are solved, the small tangential remainder (the
normals lean out of the azimuth plane by ~ (ring displacement)/(radius) ~ 1e-3 rad) is the
cage force ``cage_force``. Ball forces (Jones' ball equilibrium, Harris & Kotzalas Vol. 2
Ch. 3, re-derived for these axes; the sign of the friction terms is discussed below):

    axial:  Qi sin(ai) - Qo sin(ao) - (lambda_o M_g/Dw) cos(ao) + (lambda_i M_g/Dw) cos(ai) = 0
    radial: Qi cos(ai) - Qo cos(ao) + (lambda_o M_g/Dw) sin(ao) - (lambda_i M_g/Dw) sin(ai) + F_c = 0

(written here with the angles of the 2D picture; the code uses the 3D normals). Contact
angles are positive in the load direction: the outer contact lies at +x of the ball centre,
alpha_o = atan2(n_o.e_x, n_o.e_r), alpha_i = atan2(-n_i.e_x, -n_i.e_r).

The friction terms hold the gyroscopic moment. Their sign follows from Newton, not from a
figure: the ball's absolute angular velocity is w_m e_x + w_R (cos beta e_x - sin beta e_r)
(w_R < 0 for w_i > 0); its radial part turns with the orbit, so the races must supply
dH/dt = M_g e_t, M_g = -J w_R w_m sin(beta) > 0 (Harris' M_g = J w_R w_m sin beta in
magnitude). The friction at a contact at r = (Dw/2) m (m the unit vector from the ball centre
to the contact) that gives (lambda Dw/2)(M_g/Dw) e_t lies in the meridian plane normal to m.
The reversal of the shaft speed leaves this moment unchanged (w_m and w_R both change sign).
Outer-race control: lambda_o = 2, lambda_i = 0; inner-race control: lambda_o = 0,
lambda_i = 2 (Harris). A contact without load carries no friction.

Centrifugal force F_c = m r_b w_m^2 with the actual ball-centre radius r_b (Harris writes
m d_m w_m^2 / 2; the two differ by ~0.2 %).

Kinematics (Harris Vol. 2 Ch. 3, outer ring fixed, gamma' = Dw_j/d_m): rolling without slip
in the rolling direction at both contact centres gives

    w_m / w_i = (1 - g' cos ai) cos(ao - beta) / [(1 + g' cos ao) cos(ai - beta) + (1 - g' cos ai) cos(ao - beta)]
    w_R / w_i = -1 / { g' [cos(ai - beta)/(1 - g' cos ai) + cos(ao - beta)/(1 + g' cos ao)] }

(Harris' forms with cos(a - beta) = cos beta (cos a + tan beta sin a)), and race control fixes
the spin-axis angle beta: outer tan(beta) = sin(ao)/(cos(ao) + g'), inner
tan(beta) = sin(ai)/(cos(ai) - g') (zero spin at the controlling contact).

Inner ring: the sum of the ball forces on the ring (normal plus friction reactions, at the
contact centres p = b + (Dw_j/2 - delta/2) n, moments about O) balances the applied loads: Fa
along +x, Fr along +y, M_z = ``op.moment_load`` about z (and zero F_z, M_y). With
``tilt="fixed"`` the tilts are held at 0 and the reaction moment is an output.

Solution method: nested. For a given ring displacement every ball is put into equilibrium by
a vectorised Newton iteration (the balls are independent); the five (or three) ring
equations are solved by ``scipy.optimize.root`` (MINPACK hybrd) on scaled unknowns, started
from the static solution (zero speed), with continuation in speed if the direct step fails.
At zero speed (or with both inertia effects off) a ball that cannot touch both races
(groove-centre distance below A_j) is unloaded and parked on the line of centres.

Choices: the ball mass is rho pi Dw^3/6 with the assembly-temperature diameter (mass is
conserved on cooling; the density is a 20 C value), J = m Dw^2/10 with the operating one.
Each ball's Hertz constants use its own diameter (``ball_diameter_deviation``) against the
fixed groove radii f Dw. Reference case: with ``tilt="free"`` and no applied moment the single
ACBB pivots about its pressure centre (offset ~ (d_m/2) tan(alpha) ~ 9 mm from O), so Fr = 800 N
tilts the ring by 3.7 mrad; with ``tilt="fixed"`` the ring carries M_z ~ 6.9 N m instead.
Inner-race control fails at light load (the inner friction 2 M_g/Dw approaches Q_i).

Not modelled here: outer-ring imperfections (waviness, defects, misalignment), ball-race
traction beyond race control (the dynamic model has it), drag, gravity, the cage's mass.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from .hertz import ball_race_constants, effective_modulus
from .parameters import BearingSpec, OperatingPoint, check_range
from .thermal import at_operating_temperature

__all__ = [
    "QuasiStaticSolution",
    "BallResponse",
    "solve",
    "stiffness",
    "ring_response",
    "epicyclic_cage_speed",
]

_RACE_CONTROL = ("outer", "inner")
_TILT = ("free", "fixed")
_L_SCALE = 1.0e-5  # displacement scale of the ring unknowns [m]
_T_SCALE = 1.0e-4  # tilt scale of the ring unknowns [rad]


def _ring_attitude(theta_y: float, theta_z: float) -> np.ndarray:
    """R = Rz(theta_z) Ry(theta_y), the inner ring's attitude (same as kernels.ring_rotation)."""
    cy, sy, cz, sz = math.cos(theta_y), math.sin(theta_y), math.cos(theta_z), math.sin(theta_z)
    return np.array([[cz * cy, -sz, cz * sy], [sz * cy, cz, sz * sy], [-sy, 0.0, cy]])


# ---------------------------------------------------------------------------
# data
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class BallResponse:
    """Equilibrated balls at one imposed ring displacement (all arrays shape (Z,)).

    Attributes (SI): psi azimuth [rad]; x_b, r_b ball-centre axial and radial position,
    inertial [m]; Qi, Qo normal loads [N]; delta_i, delta_o approaches [m] (negative: gap);
    alpha_i, alpha_o contact angles [rad]; omega_m orbital speed [rad/s]; omega_R ball spin
    relative to the cage (signed, < 0 for a positive shaft speed) [rad/s]; beta spin-axis
    angle [rad]; centrifugal F_c [N]; gyroscopic moment M_g [N m]; cage_force tangential force
    of the cage on the ball (along e_t) [N]; force_on_ring (Z, 3) and moment_on_ring (Z, 3)
    (about the ring centre O) from each ball [N, N m]; ball_residual max in-plane force
    imbalance [N].
    """

    psi: np.ndarray
    x_b: np.ndarray
    r_b: np.ndarray
    Qi: np.ndarray
    Qo: np.ndarray
    delta_i: np.ndarray
    delta_o: np.ndarray
    alpha_i: np.ndarray
    alpha_o: np.ndarray
    omega_m: np.ndarray
    omega_R: np.ndarray
    beta: np.ndarray
    centrifugal: np.ndarray
    gyro_moment: np.ndarray
    friction_i: np.ndarray
    friction_o: np.ndarray
    cage_force: np.ndarray
    force_on_ring: np.ndarray
    moment_on_ring: np.ndarray
    ball_residual: float

    @property
    def reaction_force(self) -> np.ndarray:
        """Total force of the balls on the inner ring (3,) [N]."""
        return self.force_on_ring.sum(axis=0)

    @property
    def reaction_moment(self) -> np.ndarray:
        """Total moment of the balls on the inner ring about its centre O (3,) [N m]."""
        return self.moment_on_ring.sum(axis=0)


@dataclass(frozen=True)
class QuasiStaticSolution:
    """Jones-Harris equilibrium of the bearing (SI units; per-ball arrays of shape (Z,)).

    Attributes:
        spec: the spec actually used (after :func:`at_operating_temperature`).
        op: the operating point.
        race_control: 'outer' or 'inner'; tilt: 'free' or 'fixed'.
        displacement: inner-ring (dx, dy, dz [m], theta_y, theta_z [rad]) from the reference.
        psi: ball azimuths [rad].
        Qi, Qo: inner / outer normal loads [N].
        alpha_i, alpha_o: contact angles [rad].
        delta_i, delta_o: contact approaches [m].
        x_b, r_b: ball-centre axial and radial positions in the inertial frame [m].
        omega_m: orbital speed of each ball [rad/s].
        spin: absolute ball angular velocity in the ball's (axial, radial, tangential) axes,
            (Z, 3) [rad/s]: (w_m + w_R cos beta, -w_R sin beta, 0).
        omega_R: ball spin relative to the cage (signed) [rad/s]; beta: spin-axis angle [rad].
        centrifugal: F_c [N]; gyro_moment: M_g [N m].
        gyro_friction_coefficient: friction force needed at the controlling contact over its
            normal load, lambda M_g / (Dw Q) [-] (race control is plausible only if the
            available traction exceeds it).
        cage_force: tangential cage force on each ball [N].
        force_on_ring, moment_on_ring: per-ball force and moment (about O) on the inner ring,
            (Z, 3) [N, N m].
        reaction_force (3,) [N], reaction_moment (3,) [N m]: their sums.
        cage_speed: mean orbital speed, the cage speed estimate [rad/s].
        residual_norm: largest equation residual relative to the applied load scale (ring
            forces / (Fa + Fr), moments / ((Fa + Fr) d_m/2), ball forces / (Fa + Fr)) [-].
    """

    spec: BearingSpec
    op: OperatingPoint
    race_control: str
    tilt: str
    displacement: np.ndarray
    psi: np.ndarray
    Qi: np.ndarray
    Qo: np.ndarray
    alpha_i: np.ndarray
    alpha_o: np.ndarray
    delta_i: np.ndarray
    delta_o: np.ndarray
    x_b: np.ndarray
    r_b: np.ndarray
    omega_m: np.ndarray
    spin: np.ndarray
    omega_R: np.ndarray
    beta: np.ndarray
    centrifugal: np.ndarray
    gyro_moment: np.ndarray
    gyro_friction_coefficient: np.ndarray
    cage_force: np.ndarray
    force_on_ring: np.ndarray
    moment_on_ring: np.ndarray
    reaction_force: np.ndarray
    reaction_moment: np.ndarray
    cage_speed: float
    residual_norm: float

    @property
    def n_balls(self) -> int:
        """Number of balls Z."""
        return int(self.Qi.size)


# ---------------------------------------------------------------------------
# the bearing model used by the solver
# ---------------------------------------------------------------------------
class _Model:
    """Geometry, Hertz constants and options, vectorised over the balls."""

    def __init__(self, spec: BearingSpec, omega_i: float, race_control: str,
                 include_centrifugal: bool, include_gyroscopic: bool,
                 assembly_spec: BearingSpec | None = None):
        g = spec.geometry
        self.Z = Z = int(g.n_balls)
        Dw = g.ball_diameter
        dev = np.asarray(g.ball_diameter_deviation, float) if g.ball_diameter_deviation else np.zeros(Z)
        self.Dw = Dw + dev  # per-ball diameters [m]
        self.Rb = 0.5 * self.Dw
        self.dm = g.pitch_diameter
        self.alpha0 = g.free_contact_angle
        A = g.groove_center_distance
        self.A = A
        self.x_ci = A * math.sin(self.alpha0)
        self.R_co = 0.5 * g.outer_raceway_diameter - g.f_outer * Dw
        self.R_ci = 0.5 * g.inner_raceway_diameter + g.f_inner * Dw
        self.r_gi = g.f_inner * Dw  # groove radii [m]
        self.r_go = g.f_outer * Dw
        rings, balls = spec.materials.rings, spec.materials.balls
        E_star = effective_modulus(rings.elastic_modulus, rings.poisson_ratio,
                                   balls.elastic_modulus, balls.poisson_ratio)
        cache: dict[float, tuple[float, float]] = {}
        Ki = np.empty(Z)
        Ko = np.empty(Z)
        for j, d in enumerate(self.Dw):
            if d not in cache:
                gam = d * math.cos(self.alpha0) / self.dm
                mo = spec.model
                ci = ball_race_constants(d, self.r_gi / d, gam, "inner", E_star, mo.hertz_method,
                                         mo.inner_stiffness_scale)
                co = ball_race_constants(d, self.r_go / d, gam, "outer", E_star, mo.hertz_method,
                                         mo.outer_stiffness_scale)
                cache[d] = (ci.K, co.K)
            Ki[j], Ko[j] = cache[d]
        self.Ki, self.Ko = Ki, Ko
        # mass is conserved on cooling: from the assembly-temperature diameters (density is
        # given at 20 C); the inertia uses the actual diameter
        ga = (assembly_spec or spec).geometry
        dev_a = np.asarray(ga.ball_diameter_deviation, float) if ga.ball_diameter_deviation else np.zeros(Z)
        self.mass = balls.density * math.pi * (ga.ball_diameter + dev_a) ** 3 / 6.0
        self.J = self.mass * self.Dw ** 2 / 10.0
        self.gp = self.Dw / self.dm  # gamma' = Dw / d_m
        self.psi = 2.0 * math.pi * np.arange(Z) / Z
        self.c = np.cos(self.psi)
        self.s = np.sin(self.psi)
        self.omega_i = float(omega_i)
        self.lam_o, self.lam_i = (2.0, 0.0) if race_control == "outer" else (0.0, 2.0)
        self.race_control = race_control
        self.centrifugal = bool(include_centrifugal)
        self.gyroscopic = bool(include_gyroscopic)
        self.static = self.omega_i == 0.0 or not (self.centrifugal or self.gyroscopic)

    # -- geometry ------------------------------------------------------------------------
    def inner_groove_centre(self, b: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Nearest point of the displaced inner groove-centre circle to ball centres b (Z, 3)."""
        O = d[:3]
        R = _ring_attitude(d[3], d[4])
        u = b - O
        up = u @ R  # ring-frame coordinates R^T u (rows)
        rho = np.hypot(up[:, 1], up[:, 2])
        gp = np.stack([np.full(self.Z, self.x_ci), self.R_ci * up[:, 1] / rho,
                       self.R_ci * up[:, 2] / rho], axis=1)
        return O + gp @ R.T

    def ball_centres(self, X: np.ndarray) -> np.ndarray:
        """Inertial ball centres (Z, 3) from in-plane coordinates X (Z, 2) = (x_b, r_b)."""
        return np.stack([X[:, 0], X[:, 1] * self.c, X[:, 1] * self.s], axis=1)

    def collinear_start(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Static-like start: balls on the in-plane line of groove centres with the static
        split of the total approach (K_i delta_i^1.5 = K_o delta_o^1.5). Returns X (Z, 2) and
        the total approach s (Z,) [m] (s <= 0: the ball cannot touch both races)."""
        X = np.stack([np.full(self.Z, 0.5 * self.x_ci), np.full(self.Z, 0.5 * self.dm)], axis=1)
        for _ in range(3):  # the inner nearest point depends weakly on b
            gi3 = self.inner_groove_centre(self.ball_centres(X), d)
            gi = np.stack([gi3[:, 0], gi3[:, 1] * self.c + gi3[:, 2] * self.s], axis=1)
            go = np.stack([np.zeros(self.Z), np.full(self.Z, self.R_co)], axis=1)
            v = gi - go
            L = np.hypot(v[:, 0], v[:, 1])
            u = v / L[:, None]
            s = L - (self.r_gi + self.r_go - self.Dw)
            ratio = (self.Ko / self.Ki) ** (2.0 / 3.0)
            d_o = s / (1.0 + ratio)
            X = go + (self.r_go - self.Rb + d_o)[:, None] * u
        return X, s

    # -- forces --------------------------------------------------------------------------
    def evaluate(self, X: np.ndarray, d: np.ndarray, full: bool = False):
        """Ball in-plane residual (Z, 2) [N]; with ``full`` also every per-ball quantity."""
        Z = self.Z
        b = self.ball_centres(X)
        e_x = np.array([1.0, 0.0, 0.0])
        e_r = np.stack([np.zeros(Z), self.c, self.s], axis=1)
        e_t = np.stack([np.zeros(Z), -self.s, self.c], axis=1)
        gi = self.inner_groove_centre(b, d)
        go = np.stack([np.zeros(Z), self.R_co * self.c, self.R_co * self.s], axis=1)
        vi = b - gi
        vo = b - go
        li = np.linalg.norm(vi, axis=1)
        lo = np.linalg.norm(vo, axis=1)
        ni = vi / li[:, None]
        no = vo / lo[:, None]
        di = li + self.Rb - self.r_gi
        do = lo + self.Rb - self.r_go
        Qi = self.Ki * np.maximum(di, 0.0) ** 1.5
        Qo = self.Ko * np.maximum(do, 0.0) ** 1.5
        ai = np.arctan2(-ni[:, 0], -np.einsum("ij,ij->i", ni, e_r))
        ao = np.arctan2(no[:, 0], np.einsum("ij,ij->i", no, e_r))
        # kinematics (Harris Vol. 2 Ch. 3), gamma' = Dw/d_m
        gp = self.gp
        if self.race_control == "outer":
            beta = np.arctan2(np.sin(ao), np.cos(ao) + gp)
        else:
            beta = np.arctan2(np.sin(ai), np.cos(ai) - gp)
        co_ = np.cos(ao - beta)
        ci_ = np.cos(ai - beta)
        ki = 1.0 - gp * np.cos(ai)
        ko = 1.0 + gp * np.cos(ao)
        wm = self.omega_i * ki * co_ / (ko * ci_ + ki * co_)
        wR = -self.omega_i / (gp * (ci_ / ki + co_ / ko))
        Fc = self.mass * X[:, 1] * wm ** 2 if self.centrifugal else np.zeros(Z)
        Mg = -self.J * wR * wm * np.sin(beta) if self.gyroscopic else np.zeros(Z)
        fo = np.where(Qo > 0.0, self.lam_o * Mg / self.Dw, 0.0)  # friction magnitudes [N]
        fi = np.where(Qi > 0.0, self.lam_i * Mg / self.Dw, 0.0)
        # friction on the ball, in the meridian plane normal to the contact direction
        Ffo = fo[:, None] * (-np.cos(ao)[:, None] * e_x + np.sin(ao)[:, None] * e_r)
        Ffi = fi[:, None] * (np.cos(ai)[:, None] * e_x - np.sin(ai)[:, None] * e_r)
        F = -Qi[:, None] * ni - Qo[:, None] * no + Ffo + Ffi + Fc[:, None] * e_r
        res = np.stack([F[:, 0], np.einsum("ij,ij->i", F, e_r)], axis=1)
        if not full:
            return res
        O = d[:3]
        pi = b + (self.Rb - 0.5 * np.maximum(di, 0.0))[:, None] * ni
        F_ring = Qi[:, None] * ni - Ffi
        M_ring = np.cross(pi - O, F_ring)
        return dict(res=res, b=b, Qi=Qi, Qo=Qo, di=di, do=do, ai=ai, ao=ao, wm=wm, wR=wR,
                    beta=beta, Fc=Fc, Mg=Mg, fi=fi, fo=fo,
                    cage=-np.einsum("ij,ij->i", F, e_t), F_ring=F_ring, M_ring=M_ring)

    # -- ball equilibrium ----------------------------------------------------------------
    def equilibrate(self, d: np.ndarray, X0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Ball positions X (Z, 2) in equilibrium at ring displacement d; also the mask of
        balls parked unloaded (static case only)."""
        Xc, s = self.collinear_start(d)
        free = (s <= 0.0) if self.static else np.zeros(self.Z, bool)
        if X0 is None:
            X = Xc.copy()
            if not self.static:
                # at speed the ball rests at least on the outer race: start loaded there
                wm0 = 0.5 * self.omega_i * (1.0 - self.gp * math.cos(self.alpha0))
                Fc0 = self.mass * 0.5 * self.dm * wm0 ** 2 + 1e-3
                d_min = (Fc0 / self.Ko) ** (2.0 / 3.0)
                go = np.stack([np.zeros(self.Z), np.full(self.Z, self.R_co)], axis=1)
                v = Xc - go
                u = v / np.hypot(v[:, 0], v[:, 1])[:, None]
                lo = np.hypot(v[:, 0], v[:, 1])
                lo_min = self.r_go - self.Rb + d_min
                X = np.where((lo < lo_min)[:, None], go + lo_min[:, None] * u, Xc)
        else:
            X = X0.copy()
        X[free] = Xc[free]
        act = ~free
        scale = np.maximum(self.Ki * np.maximum(s, 1e-9) ** 1.5, 1.0)
        h = 1.0e-11
        r = self.evaluate(X, d)
        nr = np.hypot(r[:, 0], r[:, 1])
        small = np.zeros(self.Z, bool)  # last Newton step below the round-off level
        for _ in range(60):
            if not act.any():
                break
            conv = (nr <= 1e-13 * scale + 1e-13) | small | ~act
            if conv.all():
                break
            Jx = (self.evaluate(X + np.array([h, 0.0]), d) - r) / h
            Jr = (self.evaluate(X + np.array([0.0, h]), d) - r) / h
            a, bb, c, dd = Jx[:, 0], Jr[:, 0], Jx[:, 1], Jr[:, 1]
            det = a * dd - bb * c
            det = np.where(np.abs(det) > 0.0, det, 1.0)
            step = -np.stack([(dd * r[:, 0] - bb * r[:, 1]) / det,
                              (-c * r[:, 0] + a * r[:, 1]) / det], axis=1)
            # limit the step to a few microns (the contact law is stiff and one-sided)
            sn = np.hypot(step[:, 0], step[:, 1])
            lim = 5.0e-6
            step *= np.minimum(1.0, lim / np.maximum(sn, 1e-300))[:, None]
            step[~act | conv] = 0.0
            small = small | (sn < 1e-14)
            t = np.ones(self.Z)
            Xn = X + step
            rn = self.evaluate(Xn, d)
            nrn = np.hypot(rn[:, 0], rn[:, 1])
            for _ls in range(30):  # backtracking per ball
                bad = (nrn > nr) & (t > 1e-6) & act & ~conv
                if not bad.any():
                    break
                t = np.where(bad, 0.5 * t, t)
                Xn = X + t[:, None] * step
                rn = self.evaluate(Xn, d)
                nrn = np.hypot(rn[:, 0], rn[:, 1])
            X, r, nr = Xn, rn, nrn
        return X, free

    def response(self, d: np.ndarray, X0: np.ndarray | None = None) -> tuple[BallResponse, np.ndarray]:
        """Equilibrated balls at ring displacement d (5,); returns the response and X."""
        X, free = self.equilibrate(d, X0)
        q = self.evaluate(X, d, full=True)
        res = q["res"].copy()
        res[free] = 0.0
        br = BallResponse(
            psi=self.psi.copy(), x_b=X[:, 0].copy(), r_b=X[:, 1].copy(), Qi=q["Qi"], Qo=q["Qo"],
            delta_i=q["di"], delta_o=q["do"], alpha_i=q["ai"], alpha_o=q["ao"], omega_m=q["wm"],
            omega_R=q["wR"], beta=q["beta"], centrifugal=q["Fc"], gyro_moment=q["Mg"],
            friction_i=q["fi"], friction_o=q["fo"], cage_force=q["cage"],
            force_on_ring=q["F_ring"], moment_on_ring=q["M_ring"],
            ball_residual=float(np.max(np.abs(res))) if res.size else 0.0)
        return br, X


# ---------------------------------------------------------------------------
# input checks
# ---------------------------------------------------------------------------
def _check_inputs(spec, op, race_control, tilt):
    if not isinstance(spec, BearingSpec):
        raise ValueError(f"spec = {type(spec).__name__!r} is invalid; allowed: a BearingSpec")
    if not isinstance(op, OperatingPoint):
        raise ValueError(f"op = {type(op).__name__!r} is invalid; allowed: an OperatingPoint")
    if race_control not in _RACE_CONTROL:
        raise ValueError(f"race_control = {race_control!r} is invalid; allowed: 'outer' or 'inner'")
    if tilt is None:
        tilt = "free" if spec.model.free_tilt else "fixed"
    if tilt not in _TILT:
        raise ValueError(f"tilt = {tilt!r} is invalid; allowed: 'free', 'fixed' or None "
                         "(None: spec.model.free_tilt)")
    return tilt


def _model(spec, op, race_control, include_centrifugal, include_gyroscopic, omega=None, assembly_spec=None):
    return _Model(spec, op.shaft_speed if omega is None else omega, race_control,
                  include_centrifugal, include_gyroscopic, assembly_spec)


# ---------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------
def ring_response(spec: BearingSpec, op: OperatingPoint, displacement, race_control: str = "outer",
                  include_centrifugal: bool = True, include_gyroscopic: bool = True) -> BallResponse:
    """Balls in equilibrium at an imposed inner-ring displacement (displacement-driven).

    Parameters:
        spec: bearing (contracted to the operating temperature here).
        op: operating point; only ``shaft_speed`` [rad/s] is used (the loads are not).
        displacement: (dx, dy, dz [m], theta_y, theta_z [rad]) from the reference position,
            each |d| <= 1 mm and |theta| <= 0.05 rad.
        race_control, include_centrifugal, include_gyroscopic: as in :func:`solve`.

    Returns a :class:`BallResponse` (reaction_force / reaction_moment on the ring).
    """
    _check_inputs(spec, op, race_control, "fixed")
    d = np.asarray(displacement, float).reshape(-1)
    if d.size != 5:
        raise ValueError(f"displacement has {d.size} entries; expected 5 (dx, dy, dz, theta_y, theta_z)")
    for k, name in enumerate(("dx", "dy", "dz")):
        check_range(f"displacement.{name}", d[k], -1e-3, 1e-3, unit="m")
    for k, name in ((3, "theta_y"), (4, "theta_z")):
        check_range(f"displacement.{name}", d[k], -0.05, 0.05, unit="rad")
    m = _model(at_operating_temperature(spec), op, race_control, include_centrifugal, include_gyroscopic,
               assembly_spec=spec)
    return m.response(d)[0]


def _ring_unknowns(tilt: str) -> np.ndarray:
    return np.arange(5) if tilt == "free" else np.arange(3)


def _scales() -> np.ndarray:
    return np.array([_L_SCALE, _L_SCALE, _L_SCALE, _T_SCALE, _T_SCALE])


def _solve_ring(m: _Model, op: OperatingPoint, tilt: str, d0: np.ndarray):
    """Solve the ring equations at fixed model speed; returns (d, response, residual)."""
    idx = _ring_unknowns(tilt)
    sc = _scales()
    F0 = op.axial_load + op.radial_load
    M0 = F0 * 0.5 * m.dm
    applied = np.array([op.axial_load, op.radial_load, 0.0, 0.0, op.moment_load])
    rscale = np.array([F0, F0, F0, M0, M0])
    cache = {"X": None}

    def ring_res(d):
        br, X = m.response(d, cache["X"])
        cache["X"] = X
        R = np.concatenate([br.reaction_force, br.reaction_moment[1:]])
        return (R + applied) / rscale, br

    def fun(z):
        d = d0.copy()
        d[idx] = z * sc[idx]
        return ring_res(d)[0][idx]

    sol = root(fun, d0[idx] / sc[idx], method="hybr", options={"xtol": 1e-14, "maxfev": 2000})
    d = d0.copy()
    d[idx] = sol.x * sc[idx]
    cache["X"] = None
    r, br = ring_res(d)
    # polish with Newton steps on the central-difference Jacobian (hybrd stops at xtol)
    for _ in range(4):
        if not np.max(np.abs(r[idx])) > 1e-13:
            break
        X0 = np.stack([br.x_b, br.r_b], axis=1)
        Jm = -_jacobian(m, d, X0)[np.ix_(idx, idx)] / rscale[idx, None]
        try:
            step = -np.linalg.solve(Jm, r[idx])
        except np.linalg.LinAlgError:
            break
        dn = d.copy()
        dn[idx] += step
        rn, brn = ring_res(dn)
        if not np.max(np.abs(rn[idx])) < np.max(np.abs(r[idx])):
            break
        d, r, br = dn, rn, brn
    return d, br, float(np.max(np.abs(r[idx]))), sol


def _jacobian(m: _Model, d0: np.ndarray, X0: np.ndarray, step: float = 1.0e-8,
              tilt_step: float = 1.0e-6) -> np.ndarray:
    """-d(reaction)/d(displacement) (5, 5) by central differences, balls re-equilibrated."""
    hs = np.array([step, step, step, tilt_step, tilt_step])
    Kmat = np.empty((5, 5))
    for k in range(5):
        cols = []
        for sgn in (1.0, -1.0):
            d = d0.copy()
            d[k] += sgn * hs[k]
            br, _ = m.response(d, X0)
            cols.append(np.concatenate([br.reaction_force, br.reaction_moment[1:]]))
        Kmat[:, k] = -(cols[0] - cols[1]) / (2.0 * hs[k])
    return Kmat


def _static_start(m: _Model, op: OperatingPoint) -> np.ndarray:
    """Axial displacement from the pure-axial closed form (balls at the free contact angle)."""
    Kn = (m.Ki ** (-2.0 / 3.0) + m.Ko ** (-2.0 / 3.0)) ** -1.5
    Kn = float(np.mean(Kn))
    a0 = max(m.alpha0, 0.05)
    s = (op.axial_load / (m.Z * math.sin(a0) * Kn)) ** (2.0 / 3.0)
    d = np.zeros(5)
    d[0] = s / math.sin(a0)
    return d


def solve(spec: BearingSpec, op: OperatingPoint, race_control: str = "outer",
          include_centrifugal: bool = True, include_gyroscopic: bool = True,
          tilt: str | None = None, tol: float = 1e-9) -> QuasiStaticSolution:
    """Jones-Harris quasi-static equilibrium (Harris & Kotzalas Vol. 2 Ch. 3).

    Parameters:
        spec: the bearing; contracted to ``spec.environment.temperature`` first.
        op: shaft speed [rad/s], Fa along +x [N], Fr along +y [N], M_z about z [N m] on the
            inner ring.
        race_control: 'outer' (lambda_o = 2, lambda_i = 0) or 'inner' (0, 2).
        include_centrifugal, include_gyroscopic: switch F_c and M_g.
        tilt: 'free' (tilts solved with the applied moment (0, 0, M_z)), 'fixed' (tilts held
            at 0; the reaction moment is an output) or None (``spec.model.free_tilt``).
        tol: accepted ``residual_norm`` (relative, see :class:`QuasiStaticSolution`).

    Raises ``ValueError`` on bad input, ``RuntimeError`` if no equilibrium is found.
    """
    tilt = _check_inputs(spec, op, race_control, tilt)
    check_range("tol", tol, 0.0, 1e-3, lo_open=True)
    spec_t = at_operating_temperature(spec)
    # static solution first (zero speed), then the speed, with continuation if needed
    m0 = _model(spec_t, op, race_control, include_centrifugal, include_gyroscopic, omega=0.0,
               assembly_spec=spec)
    d, br, rn, _ = _solve_ring(m0, op, tilt, _static_start(m0, op))
    m = m0
    if op.shaft_speed > 0.0 and (include_centrifugal or include_gyroscopic):
        fractions = [1.0]
        for n_steps in (1, 4, 12):
            fractions = list(np.sqrt(np.linspace(0.0, 1.0, n_steps + 1)[1:]))  # even in w^2
            dd = d.copy()
            ok = True
            for fr in fractions:
                m = _model(spec_t, op, race_control, include_centrifugal, include_gyroscopic,
                           omega=op.shaft_speed * fr, assembly_spec=spec)
                dd, br, rn, _ = _solve_ring(m, op, tilt, dd)
                if not (rn < tol and np.all(np.isfinite(dd))):
                    ok = False
                    break
            if ok:
                d = dd
                break
    m = _model(spec_t, op, race_control, include_centrifugal, include_gyroscopic, assembly_spec=spec)
    F0 = op.axial_load + op.radial_load
    res = max(rn, br.ball_residual / F0)
    if not res < tol:
        hint = ""
        if race_control == "inner":
            hint = ("; with inner-race control at light load the friction the inner contact must carry, "
                    "2 M_g/Dw, approaches its normal load and no equilibrium may exist: try 'outer'")
        raise RuntimeError(f"quasistatic.solve: no equilibrium found (residual {res:.3g} > tol {tol:g}) "
                           f"at shaft speed {op.shaft_speed:g} rad/s, Fa {op.axial_load:g} N, "
                           f"Fr {op.radial_load:g} N{hint}")
    spin = np.stack([br.omega_m + br.omega_R * np.cos(br.beta), -br.omega_R * np.sin(br.beta),
                     np.zeros(m.Z)], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        if race_control == "outer":
            mu = np.where(br.Qo > 0, br.friction_o / br.Qo, np.inf * (br.friction_o > 0))
        else:
            mu = np.where(br.Qi > 0, br.friction_i / br.Qi, np.inf * (br.friction_i > 0))
    mu = np.nan_to_num(mu, nan=0.0)
    return QuasiStaticSolution(
        spec=spec_t, op=op, race_control=race_control, tilt=tilt, displacement=d.copy(),
        psi=br.psi, Qi=br.Qi, Qo=br.Qo, alpha_i=br.alpha_i, alpha_o=br.alpha_o,
        delta_i=br.delta_i, delta_o=br.delta_o, x_b=br.x_b, r_b=br.r_b, omega_m=br.omega_m,
        spin=spin, omega_R=br.omega_R, beta=br.beta, centrifugal=br.centrifugal,
        gyro_moment=br.gyro_moment, gyro_friction_coefficient=mu, cage_force=br.cage_force,
        force_on_ring=br.force_on_ring, moment_on_ring=br.moment_on_ring,
        reaction_force=br.reaction_force, reaction_moment=br.reaction_moment,
        cage_speed=float(np.mean(br.omega_m)), residual_norm=float(res))


def stiffness(spec: BearingSpec, op: OperatingPoint, race_control: str = "outer",
              include_centrifugal: bool = True, include_gyroscopic: bool = True,
              tilt: str | None = None, solution: QuasiStaticSolution | None = None,
              step: float = 1.0e-8, tilt_step: float = 1.0e-6) -> np.ndarray:
    """5x5 stiffness -d(reaction on the inner ring)/d(ring displacement) [SI].

    Rows (F_x, F_y, F_z [N], M_y, M_z [N m] about the ring centre), columns (dx, dy, dz [m],
    theta_y, theta_z [rad]): N/m, N/rad, N m/m, N m/rad. Central differences about the
    equilibrium (``solution`` if given, else :func:`solve` with the same arguments) with the
    balls re-equilibrated (positions, contact angles, kinematics, F_c, M_g) at each
    perturbed displacement; the shaft speed is held. ``step`` [m] in (0, 1e-6],
    ``tilt_step`` [rad] in (0, 1e-4].
    """
    tilt = _check_inputs(spec, op, race_control, tilt)
    check_range("step", step, 0.0, 1e-6, lo_open=True, unit="m")
    check_range("tilt_step", tilt_step, 0.0, 1e-4, lo_open=True, unit="rad")
    if solution is None:
        solution = solve(spec, op, race_control, include_centrifugal, include_gyroscopic, tilt)
    m = _model(solution.spec, op, race_control, include_centrifugal, include_gyroscopic, assembly_spec=spec)
    X0 = np.stack([solution.x_b, solution.r_b], axis=1)
    return _jacobian(m, solution.displacement, X0, step, tilt_step)


def epicyclic_cage_speed(spec: BearingSpec, omega_i: float, alpha: float | None = None) -> float:
    """Pure-rolling cage speed with the outer ring fixed: (omega_i/2)(1 - gamma) [rad/s].

    gamma = Dw cos(alpha)/d_m with the dimensions at the operating temperature; ``alpha``
    [rad] in [0, pi/2) defaults to the free contact angle (physics.md Sec. 4: 0.3926 x shaft
    for the 7204AC). ``omega_i`` [rad/s], |omega_i| <= 60,000 r/min.
    """
    if not isinstance(spec, BearingSpec):
        raise ValueError(f"spec = {type(spec).__name__!r} is invalid; allowed: a BearingSpec")
    check_range("omega_i", omega_i, -2 * math.pi * 1000.0, 2 * math.pi * 1000.0, unit="rad/s")
    g = at_operating_temperature(spec).geometry
    if alpha is None:
        alpha = g.free_contact_angle
    check_range("alpha", alpha, 0.0, 0.5 * math.pi, hi_open=True, unit="rad")
    gamma = g.ball_diameter * math.cos(alpha) / g.pitch_diameter
    return 0.5 * omega_i * (1.0 - gamma)
