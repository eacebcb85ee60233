"""The rigid rotor of ``test_harness/rotor.py`` as an FMU, for engines that couple FMUs only.

Connect, per bearing FMU (coupling.mode 0): its ``reaction.Fx/Fy/Fz`` to this FMU's
``bearing_<a|b>.Fx/Fy/Fz`` and this FMU's ``bearing_<a|b>.x/y/z/vx/vy/vz`` to its
``inner_ring.*``. Each communication step integrates the rotor (RK4 sub-steps) with the
bearing forces held at their values at the start of the step (explicit coupling).
"""
from __future__ import annotations

import math

import numpy as np

from bearing7204ac_fmu_support import plumbing, variables
from bearing7204ac_fmu_support.rotor import Rotor


class RigidRotorPair(plumbing.TableSlave):
    """Rigid rotor, translations x, y (down), z [m]; bearing A as built, bearing B mirrored."""

    VARIABLES = variables.ROTOR_VARIABLES
    description = "Rigid rotor on a back-to-back 7204AC pair (bearing7204ac project)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.state = np.zeros(6)
        self.rotor = None

    def _initialize_model(self) -> None:
        v = self.values
        self.rotor = Rotor(mass=v["rotor.mass"], unbalance=v["rotor.unbalance"], gravity=v["rotor.gravity"],
                           speed=v["rotor.speed"], damping=v["rotor.damping"], side_load=v["rotor.side_load"])
        self.state = np.zeros(6)
        self._outputs()

    def _bearing_force(self) -> np.ndarray:
        v = self.values
        fa = Rotor.shaft_force([v["bearing_a.Fx"], v["bearing_a.Fy"], v["bearing_a.Fz"]], "A")
        fb = Rotor.shaft_force([v["bearing_b.Fx"], v["bearing_b.Fy"], v["bearing_b.Fz"]], "B")
        return fa + fb

    def _advance(self, t_end: float) -> tuple[bool, str]:
        if self.rotor is None:
            self.rotor = Rotor()
        f_b = self._bearing_force()
        span = t_end - self.time
        m = max(1, math.ceil(span / self.values["solver.max_step"] - 1e-9))
        h = span / m
        s, t = self.state.copy(), self.time

        def fb(tt, q, v):
            return f_b

        for i in range(m):
            tt = t + i * h
            k1 = self.rotor.rhs(tt, s, fb)
            k2 = self.rotor.rhs(tt + h / 2, s + h / 2 * k1, fb)
            k3 = self.rotor.rhs(tt + h / 2, s + h / 2 * k2, fb)
            k4 = self.rotor.rhs(tt + h, s + h * k3, fb)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(s)):
            return False, "rotor state became non-finite"
        self.state = s
        self._outputs()
        return True, ""

    def _outputs(self) -> None:
        q, v = self.state[:3], self.state[3:]
        for b in ("a", "b"):
            for name, x in Rotor.ring_inputs(q, v, b.upper()).items():
                self.values[f"bearing_{b}.{name.split('.')[1]}"] = float(x)
        for k, c in enumerate("xyz"):
            self.values[f"rotor.{c}"] = float(q[k])

    def _model_state(self):
        return self.state

    def _restore_model_state(self, arr) -> None:
        if arr is None:
            self.state = np.zeros(6)
            return
        self.state = arr.copy()
        if self.rotor is None:
            self._initialize_model_from_values()

    def _initialize_model_from_values(self) -> None:
        v = self.values
        self.rotor = Rotor(mass=v["rotor.mass"], unbalance=v["rotor.unbalance"], gravity=v["rotor.gravity"],
                           speed=v["rotor.speed"], damping=v["rotor.damping"], side_load=v["rotor.side_load"])
