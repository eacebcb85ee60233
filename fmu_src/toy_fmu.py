"""A damped oscillator slave: exercises the plumbing and the compliance suite without the engine.

m x'' + c x' + k x = F, integrated with classical RK4 on sub-steps of at most
``solver.max_step``; the communication step need not be a multiple of it.
Used only by the tests (``build_fmu.py --model toy``).
"""
from __future__ import annotations

import math

import numpy as np

from bearing7204ac_fmu_support import plumbing, variables


class DampedOscillatorToy(plumbing.TableSlave):
    """Mass-spring-damper [SI]: x [m], v [m/s], F [N]."""

    VARIABLES = variables.TOY_VARIABLES
    description = "Damped oscillator (test FMU of the bearing7204ac project)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.state = np.zeros(2)

    def _initialize_model(self) -> None:
        v = self.values
        if v["mass"] <= 0.0:
            raise ValueError(f"mass = {v['mass']!r} kg must be > 0")
        self.state = np.array([v["x0"], 0.0])
        self._outputs()

    def _rhs(self, s: np.ndarray, f: float) -> np.ndarray:
        v = self.values
        return np.array([s[1], (f - v["damping"] * s[1] - v["stiffness"] * s[0]) / v["mass"]])

    def _advance(self, t_end: float) -> tuple[bool, str]:
        span = t_end - self.time
        n = max(1, math.ceil(span / self.values["solver.max_step"] - 1e-9))
        h = span / n
        f = self.values["force"]
        s = self.state.copy()
        for _ in range(n):
            k1 = self._rhs(s, f)
            k2 = self._rhs(s + 0.5 * h * k1, f)
            k3 = self._rhs(s + 0.5 * h * k2, f)
            k4 = self._rhs(s + h * k3, f)
            s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(s)):
            return False, "state became non-finite"
        self.state = s
        self._outputs()
        return True, ""

    def _outputs(self) -> None:
        v, (x, xd) = self.values, self.state
        v["x"], v["v"] = float(x), float(xd)
        v["spring_force"] = float(-v["stiffness"] * x - v["damping"] * xd)
        v["energy"] = float(0.5 * v["mass"] * xd * xd + 0.5 * v["stiffness"] * x * x)

    def _model_state(self):
        return self.state

    def _restore_model_state(self, arr) -> None:
        if arr is None:
            self.state = np.zeros(2)
            return
        if arr.shape != (2,):
            raise ValueError(f"engine state has shape {arr.shape}, expected (2,)")
        self.state = arr.copy()
