"""Co-simulation master on fmpy's FMU2Slave: the rigid rotor on two bearing FMU instances.

Fixed communication step H. Per macro step [t_k, t_k + H]:

1. each bearing gets the rotor motion at t_k (displacement and velocity; the FMU holds it
   linear over the step) and steps to t_k + H, returning its reaction F_k+1;
2. the rotor integrates over the step with RK4 sub-steps, the bearing forces being
   * ``coupling="plain"``: F_k+1 held constant (explicit coupling), or
   * ``coupling="stiffness"``: F_k+1 - K (q(t) - q_lin(t)), where q_lin is the motion the
     bearing was given and K the bearing stiffness in the rotor frame: the rotor feels the
     bearing's restoring force when it leaves the imposed path. With ``predict`` (default)
     the bearings are not given the rotor's current velocity but the straight path to where
     the rotor goes over the step on the bearings linearised by K (a predictor step of the
     rotor alone): the imposed path and the rotor's then nearly coincide, which keeps the
     loop stable at communication steps where the explicit coupling diverges.

K is the FMU's exported ``stiffness.*`` (the contact stiffness about the current state, balls
held) when it is finite and non-zero; otherwise (``use_exported_stiffness=False``, or an FMU
without it) the master measures it once at the start through the FMU itself: get the FMU
state, impose a displacement, step 0.1 us, read the reaction, restore the state (a central
difference per axis: the same stiffness by a second method). The quasi-static stiffness
(``static_stiffness.*``, balls re-equilibrated, about half) is too soft for this: the loop
diverges with it at 100 us steps.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from test_harness.fmi_host import OK, WARNING, Model, Slave
from test_harness.rotor import Rotor

__all__ = ["CoSimResult", "run", "probe_stiffness", "FmuBearing", "LibraryBearing"]

_REACT = ["reaction.Fx", "reaction.Fy", "reaction.Fz"]
_K = {"stiffness.axial": (0, 0), "stiffness.radial_y": (1, 1), "stiffness.radial_z": (2, 2),
      "stiffness.radial_yz": (1, 2)}
_CAGE = ["cage.speed", "cage.slip", "stability.sigma_v", "stability.max_pocket_force", "stability.max_land_force"]


@dataclass
class CoSimResult:
    """Time series of a co-simulation run [SI]; ``ok`` False if a step failed or diverged."""

    t: np.ndarray
    q: np.ndarray  # rotor centre (n, 3)
    f_a: np.ndarray  # bearing A force on the shaft (n, 3)
    f_b: np.ndarray
    ok: bool
    message: str
    cage_a: dict = field(default_factory=dict)
    wall: float = 0.0  # whole run, initialization included [s]
    stiffness: np.ndarray | None = None
    wall_steps: float = 0.0  # the stepping loop only [s]
    cage_a_series: np.ndarray | None = None  # bearing A's (cage.speed [rad/s], cage.slip) per step (record_cage)


def probe_stiffness(s: Slave, t: float, inputs: dict, d: float = 1e-7, dt: float = 1e-7) -> np.ndarray:
    """3 x 3 stiffness -dF/dq of one bearing FMU in its own frame, through get/set FMU state."""
    st = s.fmu.getFMUstate()
    names = ["inner_ring.x", "inner_ring.y", "inner_ring.z"]
    K = np.zeros((3, 3))
    try:
        for j, n in enumerate(names):
            f = []
            for sgn in (1.0, -1.0):
                s.fmu.setFMUstate(st)
                s.set_real({**inputs, n: inputs[n] + sgn * d})
                if s.do_step(t, dt) > WARNING:
                    raise RuntimeError(f"stiffness probe step failed: {s.errors()[-1:]}")
                f.append(np.array(s.get_real(_REACT)))
            K[:, j] = -(f[0] - f[1]) / (2.0 * d)
    finally:
        s.fmu.setFMUstate(st)
        s.set_real(inputs)
        s.fmu.freeFMUstate(st)
    return K


def _rk4(rotor: Rotor, t: float, s_vec: np.ndarray, f_bearings, span: float, max_h: float) -> np.ndarray:
    """Rotor state after ``span`` [s] of RK4 sub-steps no longer than ``max_h``."""
    m = max(1, math.ceil(span / max_h - 1e-9))
    h = span / m
    for i in range(m):
        tt = t + i * h
        k1 = rotor.rhs(tt, s_vec, f_bearings)
        k2 = rotor.rhs(tt + h / 2, s_vec + h / 2 * k1, f_bearings)
        k3 = rotor.rhs(tt + h / 2, s_vec + h / 2 * k2, f_bearings)
        k4 = rotor.rhs(tt + h, s_vec + h * k3, f_bearings)
        s_vec = s_vec + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s_vec


def _exported_stiffness(s: Slave) -> np.ndarray | None:
    vals = s.get_real(list(_K))
    if not all(math.isfinite(v) for v in vals) or not any(vals):
        return None
    K = np.zeros((3, 3))
    for (name, (i, j)), v in zip(_K.items(), vals):
        K[i, j] = v
        if i != j:
            K[j, i] = v
    return K


class FmuBearing:
    """A bearing FMU instance (mode 0) behind the master's small bearing interface."""

    def __init__(self, model: Model, name: str, rotor: Rotor, window: float | None = None):
        self.name = name
        self.s = Slave(model, f"bearing_{name}")
        extra = {} if window is None else {"stability.window": window}
        st = self.s.initialize(real={**rotor.bearing_static_loads(), "inner_ring.speed": rotor.speed, **extra},
                               integer={"coupling.mode": 0})
        if st > WARNING:
            raise RuntimeError(f"bearing {name} initialization failed: {self.s.errors()}")
        self._in_vrs = None
        self._react_vrs = [self.s.vr(n) for n in _REACT]

    def stiffness(self, use_exported: bool) -> np.ndarray:
        K = _exported_stiffness(self.s) if use_exported else None
        return K if K is not None else probe_stiffness(self.s, 0.0, Rotor.ring_inputs(np.zeros(3), np.zeros(3),
                                                                                       self.name))

    def force(self) -> np.ndarray:
        return np.array(self.s.fmu.getReal(self._react_vrs))

    def step(self, t: float, h: float, inputs: dict) -> str | None:
        if self._in_vrs is None:
            self._in_vrs = [self.s.vr(n) for n in inputs]
        self.s.call("setReal", self._in_vrs, list(inputs.values()))
        st = self.s.do_step(t, h)
        return None if st == OK else f"status {st}: {self.s.errors()[-1:]}"

    def cage(self) -> dict:
        out = dict(zip(_CAGE, self.s.get_real(_CAGE)))
        out["stability.orbit_class"] = self.s.get_integer(["stability.orbit_class"])[0]
        return out

    def cage_now(self) -> list[float]:
        return self.s.get_real(["cage.speed", "cage.slip"])

    def close(self) -> None:
        self.s.call("terminate")
        self.s.free()


class LibraryBearing:
    """The same bearing stepped through bearing_model directly (the benchmark's reference path)."""

    def __init__(self, model, name: str, rotor: Rotor, window: float | None = None):
        from bearing_model import BearingSpec, OperatingPoint
        from bearing_model.simulate import SimulationSettings, Simulator

        loads = rotor.bearing_static_loads()
        self.name = name
        settings = SimulationSettings() if window is None else SimulationSettings(metric_window=window)
        self.sim = Simulator(BearingSpec(), OperatingPoint(rotor.speed, loads["load.axial"], loads["load.radial"]),
                             "displacement", settings, keep_history=False)
        self.ref = np.asarray(self.sim.equilibrium_ring_position(), dtype=float)
        self.sim.set_ring_motion(self.ref, np.zeros(5))
        self.sim.initialize(ring_pos=self.ref)

    def stiffness(self, use_exported: bool, d: float = 1e-7, dt: float = 1e-7) -> np.ndarray:
        """The same probe as :func:`probe_stiffness`, through the Simulator's get/set_state."""
        st = self.sim.get_state()
        K = np.zeros((3, 3))
        for j in range(3):
            f = []
            for sgn in (1.0, -1.0):
                self.sim.set_state(st)
                pos = self.ref.copy()
                pos[j] += sgn * d
                self.sim.set_ring_motion(pos, np.zeros(5))
                if not self.sim.advance(self.sim.t + dt).ok:
                    raise RuntimeError("stiffness probe step failed")
                f.append(self.force())
            K[:, j] = -(f[0] - f[1]) / (2.0 * d)
        self.sim.set_state(st)
        return K

    def force(self) -> np.ndarray:
        return self.sim.reactions()[:3]

    def step(self, t: float, h: float, inputs: dict) -> str | None:
        names = ("x", "y", "z")
        pos = self.ref + np.array([inputs.get(f"inner_ring.{n}", 0.0) for n in names] + [0.0, 0.0])
        vel = np.array([inputs.get(f"inner_ring.v{n}", 0.0) for n in names] + [0.0, 0.0])
        self.sim.set_ring_motion(pos, vel)
        st = self.sim.advance(t + h)
        return None if st.ok else st.message

    def cage(self) -> dict:
        o, w = self.sim.outputs(), self.sim.window_metrics(None)
        return {"cage.speed": o["cage_speed"], "cage.slip": o["cage_slip"], "stability.sigma_v": w["sigma_v"],
                "stability.max_pocket_force": w["max_pocket_force"], "stability.max_land_force": w["max_land_force"],
                "stability.orbit_class": w["orbit_class_code"]}

    def cage_now(self) -> list[float]:
        o = self.sim.outputs()
        return [float(o["cage_speed"]), float(o["cage_slip"])]

    def close(self) -> None:
        pass


def run(model: Model, rotor: Rotor = Rotor(), step: float = 2e-5, duration: float = 5e-3,
        coupling: str = "stiffness", rotor_substep: float = 2e-6, divergence: float = 2e-4,
        use_exported_stiffness: bool = True, backend: type = FmuBearing,
        order: str = "gauss-seidel", predict: bool = True, window: float | None = None,
        record_cage: bool = False) -> CoSimResult:
    """Run the coupled rotor-bearing system; returns a :class:`CoSimResult`.

    ``divergence``: a rotor excursion above this [m] stops the run as diverged.
    ``backend``: :class:`FmuBearing` (the FMUs) or :class:`LibraryBearing` (bearing_model directly).
    ``order``: "gauss-seidel" (bearings first, the rotor uses their end-of-step forces) or
    "jacobi" (all step from the same communication point; the rotor uses the forces at the
    start of the step: what libcosim's fixed-step algorithm does; plain coupling only).
    ``window``: the bearings' ``stability.window`` [s] (None: the FMU default).
    ``record_cage``: also read bearing A's ``cage.speed`` and ``cage.slip`` at every
    communication point (``CoSimResult.cage_a_series``).
    """
    if order not in ("gauss-seidel", "jacobi") or (order == "jacobi" and coupling != "plain"):
        raise ValueError(f"order = {order!r} with coupling = {coupling!r}; allowed 'gauss-seidel', or 'jacobi' "
                         f"with the plain coupling")
    if coupling not in ("plain", "stiffness"):
        raise ValueError(f"coupling = {coupling!r}; allowed 'plain' or 'stiffness'")
    t_wall = time.perf_counter()
    bearings = {name: backend(model, name, rotor, window) for name in ("A", "B")}

    q, v = np.zeros(3), np.zeros(3)
    Ks = {}
    if coupling == "stiffness":
        for name, bearing in bearings.items():
            K = bearing.stiffness(use_exported_stiffness)
            if name == "B":  # mirror x -> -x: K_xy, K_xz change sign, K_xx does not
                M = np.diag([-1.0, 1.0, 1.0])
                K = M @ K @ M
            Ks[name] = K
    K_tot = sum(Ks.values()) if Ks else np.zeros((3, 3))

    n = int(round(duration / step))
    t_loop = time.perf_counter()
    T, Q, FA, FB, SLIP = [0.0], [q.copy()], [], [], []
    f_prev = {nm: Rotor.shaft_force(bearings[nm].force(), nm) for nm in bearings}
    FA.append(f_prev["A"])
    FB.append(f_prev["B"])
    ok, msg, t = True, "ok", 0.0
    for k in range(n):
        t = k * step
        f_new = {}
        v_path = v
        if coupling == "stiffness" and predict:
            # predictor: the rotor over the step on the bearings linearised about the last state;
            # the bearings then follow the straight path to the predicted end point
            f_k = f_prev["A"] + f_prev["B"]
            sp = _rk4(rotor, t, np.concatenate([q, v]), lambda tt, qq, vv: f_k - K_tot @ (qq - q), step,
                      rotor_substep)
            v_path = (sp[:3] - q) / step
        for nm, bearing in bearings.items():
            err = bearing.step(t, step, Rotor.ring_inputs(q, v_path, nm))
            if err is not None:
                ok, msg = False, f"bearing {nm} step at t = {t:.6g} s: {err}"
                break
            f_new[nm] = Rotor.shaft_force(bearing.force(), nm)
        if not ok:
            break
        f_b = f_new["A"] + f_new["B"] if order == "gauss-seidel" else f_prev["A"] + f_prev["B"]
        f_prev = f_new
        q0, v0 = q.copy(), v_path.copy()

        def f_bearings(tt, qq, vv, f_b=f_b, q0=q0, v0=v0, t0=t):
            return f_b - K_tot @ (qq - (q0 + v0 * (tt - t0)))

        s_vec = _rk4(rotor, t, np.concatenate([q, v]), f_bearings, step, rotor_substep)
        q, v = s_vec[:3], s_vec[3:]
        T.append(t + step)
        Q.append(q.copy())
        if record_cage:
            SLIP.append(bearings["A"].cage_now())
        FA.append(f_new["A"])
        FB.append(f_new["B"])
        if not np.all(np.isfinite(q)) or np.max(np.abs(q)) > divergence:
            ok, msg = False, f"rotor diverged at t = {t + step:.6g} s (|q| = {np.max(np.abs(q)):.3g} m)"
            break
    cage = bearings["A"].cage() if ok else {}
    for bearing in bearings.values():
        bearing.close()
    t_end = time.perf_counter()
    return CoSimResult(np.array(T), np.array(Q), np.array(FA), np.array(FB), ok, msg, cage,
                       t_end - t_wall, K_tot if Ks else None, t_end - t_loop,
                       np.array(SLIP) if record_cage else None)
