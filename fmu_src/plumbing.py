"""FMI plumbing shared by the project's pythonfmu slaves (no physics here).

:class:`TableSlave` registers the variables of a :mod:`variables` table and puts a
defensive layer between the host and the model code:

* **Never an exception to the host.** pythonfmu 0.7.0's export library turns any Python
  exception into fmi2Fatal (instance unusable), ignores the return value of the setters and
  maps only a ``do_step`` returning False to a status (fmi2Discard). So every callback here
  catches everything. A refused ``fmi2Set*`` (unknown value reference, wrong type, non-finite
  or out-of-range value, a fixed parameter after initialization, an input of the other
  coupling mode) keeps the old value and logs an fmi2Error message naming the variable; the
  library still returns fmi2OK for that call, so the refusal is *latched* and the next
  ``fmi2DoStep`` returns fmi2Discard with the message again: a master never integrates
  silently with a value it did not mean. ``fmi2Reset`` or restoring an earlier FMU state
  clears the latch.
* **Time continuity.** ``do_step`` refuses (fmi2Discard) a communication point that is not
  the end of the previous step, and a non-positive or non-finite step.
* **State.** All mutable data are the value dict, the clock, the mode and what the model's
  ``_model_state`` returns (a float64 array): get/set FMU state are deep copies, the
  serialized form is JSON (floats written with ``repr``, which round-trips exactly) with
  arrays as base64 of their float64 bytes. No pickle: deserialized bytes come from the host.
* **Exit.** :func:`install_exit_guard` (called from every ``__init__``) is the project's way
  out of the pythonfmu 0.6.4-0.7.0 exit crash; see its docstring.

The module ships inside every FMU as ``bearing7204ac_fmu_support.plumbing`` (a name unlikely
to clash with another FMU's modules in the same process; see build_fmu.py).
"""
from __future__ import annotations

import atexit
import base64
import ctypes
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

from .variables import Var

__all__ = ["TableSlave", "install_exit_guard", "STATE_FORMAT"]

STATE_FORMAT = "bearing7204ac-fmu-state/1"

_PY_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}

# --------------------------------------------------------------------------------------
# The exit crash (pythonfmu 0.6.4-0.7.0, upstream issue #228)
# --------------------------------------------------------------------------------------
_EXIT_GUARDED: dict[str, Any] = {}


def _finalize_export_libraries() -> None:
    for fn in list(_EXIT_GUARDED.values()):
        try:
            fn()
        except Exception:  # pragma: no cover - nothing sensible to do at exit
            pass
    _EXIT_GUARDED.clear()


def install_exit_guard(resources: str | None) -> bool:
    """Release the export library's interpreter handle before C++ static destruction.

    pythonfmu 0.6.4-0.7.0 keeps a static ``std::shared_ptr<PyState>`` in its export library
    and resets it again from a library destructor (``finalizePythonInterpreter``) that runs
    *after* static destruction already freed it: a read of freed memory at every process
    exit, which aborts the host in a fraction of runs. Calling the exported
    ``finalizePythonInterpreter`` once, from a Python ``atexit`` handler (which runs inside
    ``Py_Finalize``, before the C exit handlers), empties the pointer while it is alive; the
    later destructor calls then see an empty pointer and read no freed memory.

    Chosen over the other known ways out (fmi.md) because it lives inside the FMU (the user's
    host needs nothing), keeps pythonfmu 0.7.0 (0.6.0-0.6.3 lack the non-Python-host and
    inheritance fixes), and needs no rebuilt C++ library (its source is not in the sdist).
    Costs: it relies on an undocumented exported symbol, so build_fmu.py checks the symbol is
    there, and the compliance suite checks exit codes and valgrind.

    Only done when the host is a Python process (``sys.orig_argv`` non-empty). When the
    export library started the interpreter itself (a C/C++ host), ``Py_Finalize`` runs
    from inside ``finalizePythonInterpreter``; calling it again from atexit would re-enter it.

    The library is opened with ctypes by path, which returns the handle the host already
    holds (and keeps the library mapped until exit). Returns True if a guard is installed.
    """
    if resources is None or not getattr(sys, "orig_argv", None):
        return False
    try:
        root = Path(resources).resolve().parent / "binaries"
        sub, pattern = ("win64", "*.dll") if sys.platform == "win32" else ("linux64", "*.so")
        for lib in sorted((root / sub).glob(pattern)):
            key = str(lib)
            if key in _EXIT_GUARDED:
                continue
            try:
                fn = ctypes.CDLL(key).finalizePythonInterpreter
            except (OSError, AttributeError):
                continue
            fn.restype = None
            fn.argtypes = []
            if not _EXIT_GUARDED:
                atexit.register(_finalize_export_libraries)
            _EXIT_GUARDED[key] = fn
        return bool(_EXIT_GUARDED)
    except Exception:  # never let the guard break instantiation
        return False


# --------------------------------------------------------------------------------------
class _Refused(Exception):
    """A value the adapter refuses (message names the variable)."""


def _encode(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj, dtype="<f8")
        return {"__f8__": base64.b64encode(a.tobytes()).decode("ascii"), "shape": list(a.shape)}
    if isinstance(obj, dict):
        return {k: _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v) for v in obj]
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


def _decode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if "__f8__" in obj:
            raw = base64.b64decode(obj["__f8__"].encode("ascii"), validate=True)
            return np.frombuffer(raw, dtype="<f8").reshape(obj["shape"]).astype(np.float64)
        return {k: _decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    return obj


class TableSlave(Fmi2Slave):
    """A pythonfmu slave whose variables come from a table of :class:`Var`.

    Subclasses set ``VARIABLES`` and implement the hooks:

    * ``_initialize_model() -> None`` (heavy work; raise ``ValueError`` naming the variable
      to refuse the parameter set),
    * ``_advance(t_end) -> tuple[bool, str]`` (advance the model to ``t_end`` [s] and write
      outputs into ``self.values``),
    * ``_model_state() -> np.ndarray | None`` and ``_restore_model_state(arr)``,
    * optionally ``_check_set(var, value)`` raising ``ValueError`` for model-specific
      refusals (e.g. an input of the other coupling mode).

    ``self.values`` maps variable names to current values; ``self.time`` is the clock [s].
    """

    VARIABLES: tuple[Var, ...] = ()

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        install_exit_guard(self.resources)
        self.values: dict[str, Any] = {}
        self.time = 0.0
        self.mode = "instantiated"  # -> initialization -> stepping -> terminated
        self.refusal: str | None = None  # latched refusal (see module docstring)
        self.failed: str | None = None  # set when the model itself failed; steps are refused
        self._by_vr: dict[int, Var] = {}
        self._fast: dict[int, tuple[str, float, float]] = {}
        for v in self.VARIABLES:
            self.values[v.name] = self._default(v)
            self._register(v)

    # -- registration ---------------------------------------------------------------
    @staticmethod
    def _default(v: Var) -> Any:
        if v.start is not None:
            return v.start
        return {"Real": 0.0, "Integer": 0, "Boolean": False}[v.type]

    def _register(self, v: Var) -> None:
        cls = _PY_TYPES[v.type]
        kwargs = dict(causality=Fmi2Causality[v.causality], variability=Fmi2Variability[v.variability],
                      description=v.description, getter=lambda n=v.name: self.values[n])
        if v.causality in ("parameter", "input"):
            kwargs["setter"] = lambda value, n=v.name: self.values.__setitem__(n, value)
        sv = cls(v.name, **kwargs)
        self.register_variable(sv, nested=False)
        self._by_vr[sv.value_reference] = v

    # -- logging ----------------------------------------------------------------------
    def _error(self, msg: str, latch: bool = True) -> None:
        self.log(msg, Fmi2Status.error)
        if latch and self.refusal is None:
            self.refusal = msg

    # -- setters and getters (never raise) ---------------------------------------------
    def _settable(self, v: Var) -> None:
        if v.causality == "parameter":
            if v.variability == "fixed" and self.mode not in ("instantiated", "initialization"):
                raise _Refused(f"{v.name} is a fixed parameter: it can be set only before "
                               f"fmi2ExitInitializationMode (instance is in {self.mode} mode)")
        elif v.causality == "input":
            if self.mode == "terminated":
                raise _Refused(f"{v.name}: instance is terminated")
        else:
            raise _Refused(f"{v.name} is an {v.causality}; only parameters and inputs can be set")

    def _check_value(self, v: Var, value: Any) -> Any:
        if v.type == "Real":
            x = float(value)
            if not math.isfinite(x):
                raise _Refused(f"{v.name} = {value!r} is not finite")
        elif v.type == "Integer":
            x = int(value)
        else:
            return bool(value)
        lo = -math.inf if v.min is None else v.min
        hi = math.inf if v.max is None else v.max
        if not lo <= x <= hi:
            u = f" {v.unit}" if v.unit and v.unit != "1" else ""
            raise _Refused(f"{v.name} = {x!r}{u} is out of range [{lo:g}, {hi:g}]{u}")
        try:
            self._check_set(v, x)
        except ValueError as e:
            raise _Refused(str(e)) from None
        return x

    def _check_set(self, v: Var, value: Any) -> None:
        """Model-specific refusals; raise ValueError naming the variable."""

    def _free_input(self, v: Var) -> bool:
        """True if ``_check_set`` can never refuse a value of input ``v`` in the current
        configuration (such inputs take the fast path of the setters while stepping)."""
        return True

    def _update_fast_path(self) -> None:
        self._fast = {}
        if self.mode != "stepping":
            return
        for vr, v in self._by_vr.items():
            if v.causality == "input" and v.type == "Real" and self._free_input(v):
                big = sys.float_info.max  # finite bounds: inf and NaN fail the fast check
                self._fast[vr] = (v.name, -big if v.min is None else max(v.min, -big),
                                  big if v.max is None else min(v.max, big))

    def _set(self, vrs, values, type_name: str, fn: str) -> None:
        fast = self._fast if type_name == "Real" else {}
        try:
            for vr, value in zip(vrs, values):
                f = fast.get(vr)
                if f is not None:  # a Real input while stepping: range check only (NaN fails it)
                    x = float(value)
                    if f[1] <= x <= f[2]:
                        self.values[f[0]] = x
                        continue
                v = self._by_vr.get(int(vr))
                try:
                    if v is None:
                        raise _Refused(f"{fn}: illegal value reference {vr} (this FMU has 0..{len(self._by_vr) - 1})")
                    if v.type != type_name:
                        raise _Refused(f"{fn}: {v.name} (value reference {vr}) is a {v.type}, not a {type_name}")
                    self._settable(v)
                    self.values[v.name] = self._check_value(v, value)
                except _Refused as e:
                    self._error(f"{fn} refused: {e}")
        except Exception as e:  # defensive: never reach the host
            self._error(f"{fn}: internal error {e!r}")

    def _get(self, vrs, type_name: str, fn: str, bad: Any) -> list:
        out = []
        for vr in vrs:
            try:
                v = self._by_vr.get(int(vr))
                if v is None:
                    self._error(f"{fn}: illegal value reference {vr} (this FMU has 0..{len(self._by_vr) - 1})",
                                latch=False)
                    out.append(bad)
                elif v.type != type_name:
                    self._error(f"{fn}: {v.name} (value reference {vr}) is a {v.type}, not a {type_name}",
                                latch=False)
                    out.append(bad)
                else:
                    out.append({"Real": float, "Integer": int, "Boolean": bool}[type_name](self.values[v.name]))
            except Exception as e:  # defensive
                self._error(f"{fn}: internal error {e!r}", latch=False)
                out.append(bad)
        return out

    def set_real(self, vrs, values):
        self._set(vrs, values, "Real", "fmi2SetReal")

    def set_integer(self, vrs, values):
        self._set(vrs, values, "Integer", "fmi2SetInteger")

    def set_boolean(self, vrs, values):
        self._set(vrs, values, "Boolean", "fmi2SetBoolean")

    def set_string(self, vrs, values):
        for vr in vrs:
            self._error(f"fmi2SetString refused: illegal value reference {vr} (this FMU has no String variables)")

    def get_real(self, vrs):
        return self._get(vrs, "Real", "fmi2GetReal", math.nan)

    def get_integer(self, vrs):
        return self._get(vrs, "Integer", "fmi2GetInteger", 0)

    def get_boolean(self, vrs):
        return self._get(vrs, "Boolean", "fmi2GetBoolean", False)

    def get_string(self, vrs):
        for vr in vrs:
            self._error(f"fmi2GetString: illegal value reference {vr} (this FMU has no String variables)", latch=False)
        return ["" for _ in vrs]

    # -- life cycle --------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        try:
            t0 = float(start_time)
            if not math.isfinite(t0):
                self._error(f"fmi2SetupExperiment refused: startTime = {start_time!r} is not finite")
            else:
                self.time = t0
        except Exception as e:
            self._error(f"fmi2SetupExperiment: internal error {e!r}")

    def enter_initialization_mode(self):
        self.mode = "initialization"

    def exit_initialization_mode(self):
        self.mode = "stepping"
        if self.refusal is not None:
            return
        try:
            self._initialize_model()
        except ValueError as e:
            self.failed = f"initialization refused: {e}"
            self._error(self.failed, latch=False)
        except Exception as e:
            self.failed = f"initialization failed: {type(e).__name__}: {e}"
            self._error(self.failed, latch=False)
        self._update_fast_path()

    def do_step(self, current_time, step_size, no_set_fmu_state_prior=False):
        try:
            if self.refusal is not None:
                self.log(f"fmi2DoStep refused (fmi2Discard) after an earlier refused call: {self.refusal}",
                         Fmi2Status.error)
                return False
            if self.failed is not None:
                self.log(f"fmi2DoStep refused (fmi2Discard): {self.failed}", Fmi2Status.error)
                return False
            if self.mode != "stepping":
                self.log(f"fmi2DoStep refused: instance is in {self.mode} mode", Fmi2Status.error)
                return False
            t, h = float(current_time), float(step_size)
            if not (math.isfinite(t) and math.isfinite(h)) or h <= 0.0:
                self.log(f"fmi2DoStep refused: communicationStepSize = {step_size!r} must be finite and > 0 "
                         f"(currentCommunicationPoint = {current_time!r})", Fmi2Status.error)
                return False
            if abs(t - self.time) > 1e-12 * max(1.0, abs(self.time)) + 1e-15:
                self.log(f"fmi2DoStep refused: currentCommunicationPoint = {t!r} s does not continue from the "
                         f"last one (expected {self.time!r} s)", Fmi2Status.error)
                return False
            ok, msg = self._advance(t + h)
            if not ok:
                self.failed = f"model step to t = {t + h!r} s failed: {msg}"
                self.log(f"fmi2DoStep: {self.failed}; state kept at t = {self.time!r} s", Fmi2Status.error)
                return False
            self.time = t + h
            return True
        except Exception as e:
            self.failed = f"internal error in fmi2DoStep: {type(e).__name__}: {e}"
            self.log(self.failed, Fmi2Status.error)
            return False

    def terminate(self):
        self.mode = "terminated"
        self._fast = {}

    # -- state -------------------------------------------------------------------------
    def _get_fmu_state(self):
        try:
            arr = self._model_state()
            return {"format": STATE_FORMAT, "model": type(self).__name__, "time": self.time, "mode": self.mode,
                    "values": dict(self.values), "refusal": self.refusal, "failed": self.failed,
                    "engine": None if arr is None else np.array(arr, dtype=np.float64, copy=True)}
        except Exception as e:
            self._error(f"fmi2GetFMUstate failed: {type(e).__name__}: {e}", latch=False)
            return {"format": "invalid", "reason": f"fmi2GetFMUstate failed: {e}"}

    def _set_fmu_state(self, state):
        try:
            if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
                reason = state.get("reason") if isinstance(state, dict) else None
                self._error(f"fmi2SetFMUstate refused: not a state of this FMU ({reason or 'unknown format'})")
                return
            if state.get("model") != type(self).__name__:
                self._error(f"fmi2SetFMUstate refused: state of model {state.get('model')!r}, "
                            f"this is {type(self).__name__}")
                return
            values = state["values"]
            if set(values) != set(self.values):
                self._error("fmi2SetFMUstate refused: the state's variables differ from this FMU's")
                return
            engine = state.get("engine")
            saved = (self.values, self.time, self.mode, self.refusal, self.failed)
            self.values = dict(values)
            self.time = float(state["time"])
            self.mode = state["mode"]
            self.refusal = state.get("refusal")
            self.failed = state.get("failed")
            try:
                self._restore_model_state(None if engine is None else np.array(engine, dtype=np.float64, copy=True))
            except Exception:
                self.values, self.time, self.mode, self.refusal, self.failed = saved
                raise
            finally:
                self._update_fast_path()
        except Exception as e:
            self._error(f"fmi2SetFMUstate refused: {type(e).__name__}: {e}")

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        try:
            return json.dumps(_encode(state)).encode("utf-8")
        except Exception as e:
            return json.dumps({"format": "invalid", "reason": f"serialization failed: {e}"}).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data) -> dict:
        try:
            return _decode(json.loads(bytes(data).decode("utf-8")))
        except Exception as e:
            return {"format": "invalid", "reason": f"deserialization failed: {type(e).__name__}: {e}"}

    # -- hooks -------------------------------------------------------------------------
    def _initialize_model(self) -> None:  # pragma: no cover - overridden
        pass

    def _advance(self, t_end: float) -> tuple[bool, str]:  # pragma: no cover - overridden
        return True, ""

    def _model_state(self):
        return None

    def _restore_model_state(self, arr) -> None:
        """Restore what ``_model_state`` returned (None: the model had no state yet)."""
