"""The bearing as an FMI 2.0 co-simulation slave: a thin adapter over ``bearing_model``.

No physics here: every number comes from :class:`bearing_model.simulate.Simulator`. The
adapter maps the variable table (:data:`variables.BEARING_VARIABLES`) to a
:class:`~bearing_model.parameters.BearingSpec`, an
:class:`~bearing_model.parameters.OperatingPoint` and
:class:`~bearing_model.simulate.SimulationSettings`, and the FMI calls to the stepping API:

* ``fmi2ExitInitializationMode``: build the Simulator (JIT warm-up at first use in the
  process) and its static-equilibrium start. Parameter sets that ``bearing_model`` refuses
  (its ``ValueError`` names the parameter) are logged and every later step is refused.
* Mode 0 (displacement-driven): the ring inputs are displacements from the ring's static
  equilibrium under ``load.*`` (computed at initialization), so zero inputs mean "the
  bearing carries the static load" and a rotor master passes its deflections.
* ``fmi2DoStep(t, h)``: push the inputs (shaft speed; loads in mode 1, ring motion held
  linear over the step in mode 0), ``Simulator.advance(t + h)``; the engine sub-steps with
  its own error control under ``solver.max_step``, so any communication step works.
* Outputs are computed from the engine when a master first reads them after a step
  (reactions, instantaneous cage outputs, window metrics, stiffnesses: each group at most
  once per communication point), so a master pays only for what it reads. ``stiffness.*``
  is the contact stiffness about the current state with the balls held
  (``Simulator.contact_stiffness``, ten kernel evaluations, ~0.2 ms): what the shaft feels
  within a communication step, the one a master couples with. ``static_stiffness.*``
  (balls re-equilibrated, ``Simulator.stiffness``, roughly half as stiff) is opt-in
  (``static_stiffness.enabled``, else NaN): importers that record every output at every
  step (fmpy's simulate_fmu does) would otherwise pay ~0.7 s per communication point.
* State: the engine's ``get_state`` array plus the variable values; restoring into an
  instance whose fixed parameters differ rebuilds its Simulator from the state's parameters.

Requires ``bearing_model`` (this project) importable in the host's Python environment.
"""
from __future__ import annotations

import math

import numpy as np

from bearing7204ac_fmu_support import plumbing, variables

_RING_POS = ("inner_ring.x", "inner_ring.y", "inner_ring.z", "inner_ring.theta_y", "inner_ring.theta_z")
_RING_VEL = ("inner_ring.vx", "inner_ring.vy", "inner_ring.vz", "inner_ring.omega_y", "inner_ring.omega_z")
_LOADS = ("load.axial", "load.radial", "load.moment")
_SPEC_GROUPS = ("geometry.", "materials.", "cage.", "traction.", "environment.")
_REACTIONS = ("reaction.Fx", "reaction.Fy", "reaction.Fz", "reaction.My", "reaction.Mz")
_STIFFNESS = {"stiffness.axial": (0, 0), "stiffness.radial_y": (1, 1), "stiffness.radial_z": (2, 2),
              "stiffness.radial_yz": (1, 2), "stiffness.tilt_y": (3, 3), "stiffness.tilt_z": (4, 4)}
_STATIC_STIFFNESS = {"static_" + k: ij for k, ij in _STIFFNESS.items()}
_WINDOW = {"stability.sigma_v": "sigma_v", "stability.orbit_class": "orbit_class_code",
           "stability.max_pocket_force": "max_pocket_force", "stability.max_land_force": "max_land_force"}
_INSTANT = {"cage.speed": "cage_speed", "cage.slip": "cage_slip", "cage.y": "cage_y", "cage.z": "cage_z",
            "cage.whirl_speed": "cage_whirl_speed", "cage.land_force": "land_force",
            "cage.max_pocket_force": "max_pocket_force", "friction.torque": "friction_torque",
            "friction.drive_torque": "drive_torque"}


class Bearing7204AC(plumbing.TableSlave):
    """7204AC angular contact ball bearing, MoS2 coated, nylon 66 cage (bearing_model)."""

    VARIABLES = variables.BEARING_VARIABLES
    description = ("MoS2-coated 7204AC angular contact ball bearing: ball, cage and ring dynamics with Gupta "
                   "traction; reactions, stiffness and cage stability outputs")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.sim = None
        self.ring_ref = np.zeros(5)  # mode 0: equilibrium ring position the inputs are relative to
        self.t0 = 0.0  # FMU time of the engine's t = 0 [s]
        self._dirty = {"reactions": True, "instant": True, "stiffness": True, "static_stiffness": True,
                       "window": True}
        self._sig = None  # fixed-parameter signature the Simulator was built for
        self._pushed_speed = None

    # -- parameters -> bearing_model -------------------------------------------------------
    def _fixed_signature(self) -> tuple:
        return tuple((v.name, self.values[v.name]) for v in self.VARIABLES if v.causality == "parameter")

    def _build(self, initialize: bool):
        from bearing_model import BearingSpec, OperatingPoint
        from bearing_model.simulate import SimulationSettings, Simulator

        v = self.values
        changes = {p.name: v[p.name] for p in self.VARIABLES
                   if p.causality == "parameter" and p.name.startswith(_SPEC_GROUPS)}
        spec = BearingSpec().replace(**changes)
        op = OperatingPoint(shaft_speed=v["inner_ring.speed"], axial_load=v["load.axial"],
                            radial_load=v["load.radial"], moment_load=v["load.moment"])
        settings = SimulationSettings(max_step=v["solver.max_step"], metric_window=v["stability.window"])
        mode = "displacement" if v["coupling.mode"] == 0 else "load"
        sim = Simulator(spec, op, mode, settings, keep_history=False)
        if initialize:
            self.ring_ref = np.zeros(5)
            if mode == "displacement":
                # reference position: the ring's static equilibrium under load.* (the engine's
                # own start convention for a displacement-mode run)
                self.ring_ref = np.asarray(sim.equilibrium_ring_position(), dtype=float)
                pos, vel = self._ring_motion()
                sim.set_ring_motion(pos, vel)
                info = sim.initialize(ring_pos=pos)
            else:
                info = sim.initialize()
            if not info.get("success", True):
                self.log(f"static start residual {info.get('residual_N', math.nan):.3g} N (not converged); "
                         f"the run starts from it anyway", plumbing.Fmi2Status.warning)
        self.sim, self._sig = sim, self._fixed_signature()
        self._pushed_speed = None  # shaft speed last given to the Simulator [rad/s]
        return sim

    def _ring_motion(self) -> tuple[np.ndarray, np.ndarray]:
        """Absolute imposed ring position (reference + inputs) and rates (mode 0)."""
        v = self.values
        return (self.ring_ref + np.array([v[n] for n in _RING_POS]), np.array([v[n] for n in _RING_VEL]))

    def _initialize_model(self) -> None:
        v = self.values
        if v["coupling.mode"] == 1:
            for n in _RING_POS + _RING_VEL:
                if v[n] != 0.0:
                    raise ValueError(f"{n} = {v[n]!r} is an input of coupling.mode 0 (displacement-driven); "
                                     f"this instance has coupling.mode = 1 (load-driven)")
        self.t0 = self.time
        self._build(initialize=True)
        self._refresh()

    def _check_set(self, var, value) -> None:
        if self.mode != "stepping":
            return  # consistency with coupling.mode is checked at initialization
        m = self.values["coupling.mode"]
        if m == 1 and var.name in _RING_POS + _RING_VEL and value != 0.0:
            raise ValueError(f"{var.name} is an input of coupling.mode 0 (displacement-driven); "
                             f"this instance has coupling.mode = 1 (load-driven)")
        if m == 0 and var.name in _LOADS and value != self.values[var.name]:
            raise ValueError(f"{var.name} is an input of coupling.mode 1 (load-driven); this instance has "
                             f"coupling.mode = 0 (displacement-driven): the ring motion is imposed")

    def _free_input(self, var) -> bool:
        mode0 = self.values["coupling.mode"] == 0
        return var.name == "inner_ring.speed" or (var.name in _RING_POS + _RING_VEL if mode0 else var.name in _LOADS)

    # -- stepping ----------------------------------------------------------------------------
    def _advance(self, t_end: float) -> tuple[bool, str]:
        sim, v = self.sim, self.values
        if sim is None:
            return False, "the bearing was not initialized"
        try:
            if v["inner_ring.speed"] != self._pushed_speed:
                sim.set_shaft_speed(v["inner_ring.speed"])
                self._pushed_speed = v["inner_ring.speed"]
            if sim.mode == "load":
                sim.set_loads(v["load.axial"], v["load.radial"], v["load.moment"])
            else:
                sim.set_ring_motion(*self._ring_motion())
        except ValueError as e:
            return False, f"input refused by bearing_model: {e}"
        st = sim.advance(t_end - self.t0)
        self._refresh()
        return st.ok, st.message

    def _refresh(self) -> None:
        """After a step or a restore: every output is recomputed from the engine when first read."""
        self._dirty = {"reactions": True, "instant": True, "stiffness": True, "static_stiffness": True,
                       "window": True}
        if not self.values["static_stiffness.enabled"]:
            for name in _STATIC_STIFFNESS:
                self.values[name] = math.nan

    def _ensure(self, names) -> None:
        """Compute the output groups that ``names`` need and that are stale (lazy outputs)."""
        if self.sim is None or self.mode != "stepping" or self.failed is not None:
            return
        v, d, sim = self.values, self._dirty, self.sim
        if d["reactions"] and any(n in _REACTIONS for n in names):
            for name, x in zip(_REACTIONS, sim.reactions()):
                v[name] = float(x)
            d["reactions"] = False
        if d["instant"] and any(n in _INSTANT for n in names):
            out = sim.outputs()
            for name, key in _INSTANT.items():
                v[name] = float(out[key])
            d["instant"] = False
        if d["window"] and any(n in _WINDOW for n in names):
            w = sim.window_metrics(None)
            for name, key in _WINDOW.items():
                v[name] = int(w[key]) if name == "stability.orbit_class" else float(w[key])
            d["window"] = False
        if d["stiffness"] and any(n in _STIFFNESS for n in names):
            K = sim.contact_stiffness()
            for name, (i, j) in _STIFFNESS.items():
                v[name] = float(K[i, j])
            d["stiffness"] = False
        if d["static_stiffness"] and v["static_stiffness.enabled"] and any(n in _STATIC_STIFFNESS for n in names):
            K = sim.stiffness()
            for name, (i, j) in _STATIC_STIFFNESS.items():
                v[name] = float(K[i, j])
            d["static_stiffness"] = False

    def _names(self, vrs) -> list[str]:
        out = []
        for vr in vrs:
            var = self._by_vr.get(int(vr)) if isinstance(vr, (int, np.integer)) else None
            if var is not None:
                out.append(var.name)
        return out

    def get_real(self, vrs):
        try:
            self._ensure(self._names(vrs))
        except Exception as e:
            self._error(f"fmi2GetReal: computing outputs failed: {type(e).__name__}: {e}", latch=False)
        return super().get_real(vrs)

    def get_integer(self, vrs):
        try:
            self._ensure(self._names(vrs))
        except Exception as e:
            self._error(f"fmi2GetInteger: computing outputs failed: {type(e).__name__}: {e}", latch=False)
        return super().get_integer(vrs)

    # -- state --------------------------------------------------------------------------------
    def _model_state(self):
        if self.sim is None:
            return None
        return np.concatenate([[self.t0], self.ring_ref, self.sim.get_state()])

    def _restore_model_state(self, arr) -> None:
        if arr is None:
            self.sim, self._sig = None, None
            return
        if self.sim is None or self._sig != self._fixed_signature():
            self._build(initialize=False)
        self.t0 = float(arr[0])
        self.ring_ref = arr[1:6].copy()
        self.sim.set_state(arr[6:])
        self._pushed_speed = None
        self._refresh()
