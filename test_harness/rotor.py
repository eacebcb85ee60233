"""A rigid rotor on a back-to-back pair of 7204AC bearings (translational model).

The shaft is rigid and symmetric with a disc at mid-span, so with a static unbalance in
the disc plane the tilts stay zero and the rotor has three degrees of freedom: axial x and
radial y, z of its centre [m]. Frame: x along the shaft (bearing A's contact-load
direction), **y downward** (gravity +y, so that the bearings carry it with the FMU's
non-negative ``load.radial``), z completing the right-handed frame.

Back-to-back pair: bearing A is the FMU as built (axial load along +x on its inner ring);
bearing B is mounted mirrored, its x axis along -x. Through the mirror x -> -x the axial
displacement and force change sign, y and z do not.

Static state: each bearing FMU runs in coupling mode 0 with ``load.axial`` = the preload
and ``load.radial`` = half the rotor weight plus half the side load, so at zero rotor displacement both carry
their share of the static load and the rotor is in equilibrium (the FMU's ring inputs are
displacements from that equilibrium).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Rotor"]


@dataclass(frozen=True)
class Rotor:
    """Rigid rotor [SI].

    Attributes:
        mass: rotor mass including the disc [kg].
        unbalance: static unbalance m_u e of the disc [kg m].
        gravity: gravitational acceleration along +y [m/s^2].
        preload: axial preload of the back-to-back pair [N].
        speed: shaft speed [rad/s].
        damping: external viscous damping of the rotor centre (seals, housing) [N s/m].
        side_load: steady radial force on the disc along +y, e.g. a belt pull or a gear
            mesh force [N]; the pair shares it with the weight.
    """

    mass: float = 1.5
    unbalance: float = 2.0e-6
    gravity: float = 9.81
    preload: float = 2000.0
    speed: float = 2.0 * math.pi * 20000.0 / 60.0
    damping: float = 0.0
    side_load: float = 0.0

    def __post_init__(self):
        for name in ("mass", "preload"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"Rotor.{name} = {getattr(self, name)!r}; allowed > 0")
        for name in ("unbalance", "gravity", "damping", "side_load"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"Rotor.{name} = {getattr(self, name)!r}; allowed finite and >= 0")

    def static_radial_load(self) -> float:
        """Steady radial load on the pair, weight plus side load [N] (along +y)."""
        return self.mass * self.gravity + self.side_load

    def bearing_static_loads(self) -> dict[str, float]:
        """``load.*`` of each bearing FMU: preload and half the steady radial load [N]."""
        return {"load.axial": self.preload, "load.radial": 0.5 * self.static_radial_load(), "load.moment": 0.0}

    def external_force(self, t: float) -> np.ndarray:
        """Gravity, side load and the rotating unbalance force on the rotor centre [N] (x, y, z)."""
        w = self.speed
        f_u = self.unbalance * w * w
        return np.array([0.0, self.static_radial_load() + f_u * math.cos(w * t), f_u * math.sin(w * t)])

    @staticmethod
    def ring_inputs(q: np.ndarray, v: np.ndarray, bearing: str) -> dict[str, float]:
        """FMU ring inputs of bearing "A" or "B" (mirrored) for rotor position q and velocity v."""
        sx = 1.0 if bearing == "A" else -1.0
        return {"inner_ring.x": sx * q[0], "inner_ring.y": q[1], "inner_ring.z": q[2],
                "inner_ring.vx": sx * v[0], "inner_ring.vy": v[1], "inner_ring.vz": v[2]}

    @staticmethod
    def shaft_force(reaction_xyz: np.ndarray, bearing: str) -> np.ndarray:
        """Force of a bearing on the shaft (rotor frame) from its FMU reaction (Fx, Fy, Fz)."""
        f = np.asarray(reaction_xyz, dtype=float).copy()
        if bearing == "B":
            f[0] = -f[0]
        return f

    def rhs(self, t: float, s: np.ndarray, f_bearings) -> np.ndarray:
        """d/dt of (q, v) with bearing forces ``f_bearings(t, q, v)`` on the shaft [N]."""
        q, v = s[:3], s[3:]
        a = (self.external_force(t) + f_bearings(t, q, v) - self.damping * v) / self.mass
        return np.concatenate([v, a])
