"""A thin, status-preserving layer over fmpy's ``FMU2Slave`` for tests and masters.

fmpy raises ``FMICallException`` for any status above fmi2Warning; the compliance suite
needs the status itself and the log messages. :class:`Slave` returns statuses, collects
every log message of its instance, and addresses variables by name.
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

__all__ = ["Slave", "Model", "STATUS", "OK", "WARNING", "DISCARD", "ERROR", "FATAL"]

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
STATUS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]


@dataclass
class Model:
    """An FMU on disk: its model description and one extraction directory."""

    path: str
    md: object = None
    unzip: str = ""
    variables: dict = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | Path) -> "Model":
        path = str(path)
        md = read_model_description(path)
        return cls(path, md, extract(path), {v.name: v for v in md.modelVariables})

    @property
    def step_size(self) -> float:
        de = self.md.defaultExperiment
        return float(de.stepSize) if de is not None and de.stepSize else 1e-3

    def cleanup(self) -> None:
        shutil.rmtree(self.unzip, ignore_errors=True)


class Slave:
    """One FMU instance. ``call(name, *args)`` returns the FMI status instead of raising."""

    def __init__(self, model: Model, name: str = "instance", logging_on: bool = True):
        self.model = model
        self.messages: list[tuple[int, str, str]] = []  # (status, category, message)
        self._fmu = FMU2Slave(guid=model.md.guid, unzipDirectory=model.unzip,
                              modelIdentifier=model.md.coSimulation.modelIdentifier, instanceName=name)
        cb = fmi2CallbackFunctions()
        # pythonfmu passes the message as a finished string (no printf arguments).
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        cb.logger = self._logger
        from fmpy import calloc, free
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb
        self._fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        self.freed = False

    def _log(self, env, instance, status, category, message):
        self.messages.append((int(status), (category or b"").decode("utf-8", "replace"),
                              (message or b"").decode("utf-8", "replace")))

    # -- raw calls -------------------------------------------------------------------------
    def call(self, fn: str, *args) -> int:
        try:
            res = getattr(self._fmu, fn)(*args)
            return int(res) if isinstance(res, int) else OK
        except FMICallException as e:
            return int(e.status)

    def vr(self, name: str) -> int:
        return self.model.variables[name].valueReference

    def set_real(self, values: dict[str, float]) -> int:
        return self.call("setReal", [self.vr(n) for n in values], list(values.values()))

    def set_integer(self, values: dict[str, int]) -> int:
        return self.call("setInteger", [self.vr(n) for n in values], list(values.values()))

    def set_boolean(self, values: dict[str, bool]) -> int:
        return self.call("setBoolean", [self.vr(n) for n in values], list(values.values()))

    def get_real(self, names) -> list[float]:
        return self._fmu.getReal([self.vr(n) for n in names])

    def get_integer(self, names) -> list[int]:
        return self._fmu.getInteger([self.vr(n) for n in names])

    def initialize(self, start: float = 0.0, real: dict | None = None, integer: dict | None = None,
                   boolean: dict | None = None) -> int:
        """setupExperiment, enterInitializationMode, the given values, exitInitializationMode."""
        s = max(self.call("setupExperiment", None, start), self.call("enterInitializationMode"))
        if boolean:
            s = max(s, self.set_boolean(boolean))
        if integer:
            s = max(s, self.set_integer(integer))
        if real:
            s = max(s, self.set_real(real))
        return max(s, self.call("exitInitializationMode"))

    def do_step(self, t: float, h: float) -> int:
        return self.call("doStep", t, h)

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s >= ERROR]

    def free(self) -> None:
        if not self.freed:
            self._fmu.freeInstance()
            self.freed = True

    @property
    def fmu(self) -> FMU2Slave:
        return self._fmu
