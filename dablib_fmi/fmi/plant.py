"""Models and slave base class of the Example IV plant FMUs (docs/example4.md).

:data:`dablib_fmi.fmi.variables.PLANT_FMUS` holds their variables; :class:`PlantSlave` (an
:class:`~dablib_fmi.fmi.slave.FmuSlave`, so with the same never-raise error handling, build
check and fixed-parameter rules) runs one :class:`PlantModel` from :data:`MODELS`.  The models
are thin wrappers of :mod:`dablib_fmi.sim.example4` and :mod:`dablib_fmi.sim.process`, the
code of the single-process loop.

Every output is computed in fmi2DoStep (and at fmi2ExitInitializationMode) from the inputs held
over the step, and declared without direct feed-through: a Jacobi master (fmpy.ssp, libcosim's
fixed-step algorithm) therefore sees each FMU as a delay of one communication step, which also
breaks the flow/pressure algebraic loop (the role of Example IV's Memory block).
"""

from __future__ import annotations

import math
from operator import attrgetter
from typing import Any

from ..model.faults import N_FAULTS, FaultSchedule
from ..model.noise import GEN_STATE_MAX, GEN_STATE_MIN
from ..sim.engine import check_step
from ..sim.example4 import PController, Tank, pipes
from ..sim.process import ProcTran, fsel, nfsel, proc_bv, proc_f7, proc_f16, proc_f18
from .slave import FmuSlave

__all__ = ["PlantModel", "MODELS", "PlantSlave"]

_F = tuple(f"f[{i}]" for i in range(1, N_FAULTS + 1))


class PlantModel:
    """One plant block: ``outputs(v)`` at the current time, ``step(v, n, h)`` advances n·h s.

    ``v`` maps variable names to values (inputs held over the step, parameters).  ``state`` /
    ``set_state`` give a JSON-able copy of the internal state: the step counter ``k``, then the
    attributes named in :attr:`STATE`.
    """

    #: The internal state after ``k``: (attribute, type) pairs; a dotted attribute reaches into
    #: the wrapped block (``"tank.h"`` is ``self.tank.h``).
    STATE: tuple[tuple[str, type], ...] = ()

    def __init__(self, v: dict[str, Any]) -> None:
        self.k = 0

    def outputs(self, v: dict[str, Any]) -> dict[str, float]:
        raise NotImplementedError

    def step(self, v: dict[str, Any], n: int, h: float) -> None:
        self.k += n

    def state(self) -> list:
        return [self.k] + [attrgetter(name)(self) for name, _ in self.STATE]

    def set_state(self, s: list) -> None:
        self.k = int(s[0])
        for (name, kind), value in zip(self.STATE, s[1:], strict=True):
            owner, _, attr = name.rpartition(".")
            setattr(attrgetter(owner)(self) if owner else self, attr, kind(value))


class _ProcBV(PlantModel):
    def outputs(self, v):
        return {"Fv3": proc_bv(v["Xb"], v["P1"], v["P2"], v["T1"])}


class _ProcFaults(PlantModel):
    def outputs(self, v):
        f = [v[n] for n in _F]
        return {"T1f": proc_f7(v["T1"], f), "Pzf": proc_f16(v["Pz"], f), "Xb": proc_f18(f)}


class _Pipes(PlantModel):
    def outputs(self, v):
        P1, P2 = pipes(v["F"], v["h"], v["P0"])
        return {"P1": P1, "P2": P2}


class _ProcTran(PlantModel):
    """Samples every h (draws one noise value per sample); output = the last sample."""

    STATE = (("tran._state", int), ("y", float))

    def __init__(self, v):
        super().__init__(v)
        self.tran = ProcTran(v["scale"], v["seed"], bool(v["EN"]), v["fault"])
        self.h = v["step_size"]
        self.y = self.tran.sample(self.k * self.h, v["x"], self._held_fault(v))

    def _held_fault(self, v) -> float:
        """NFSel of the fault inputs, which are held over a step: selected once per step
        (NO FAULT, the selector 0, selects 0 without reading the inputs)."""
        if not self.tran.fault:
            return 0.0
        return nfsel([v[name] for name in _F], self.tran.fault)

    def outputs(self, v):
        return {"y": self.y}

    def step(self, v, n, h):
        fs, tran, x, dt = self._held_fault(v), self.tran, v["x"], self.h
        for _ in range(n):
            self.k += 1
            self.y = tran.sample(self.k * dt, x, fs)


class _Tank(PlantModel):
    STATE = (("tank.h", float), ("F", float))

    def __init__(self, v):
        super().__init__(v)
        self.tank = Tank(v["area"], v["h0"], v["outflow_coefficient"], v["h_max"])
        self.F = v["Fv"] + v["Fv3"]

    def outputs(self, v):
        return {"h": self.tank.h, "F": self.F}

    def step(self, v, n, h):
        self.F = v["Fv"] + v["Fv3"]
        for _ in range(n):
            self.tank.step(self.F, h)
        self.k += n


class _Controller(PlantModel):
    STATE = (("ctl.y", float),)

    def __init__(self, v):
        super().__init__(v)
        self.ctl = PController(v["SP"], v["gain"], v["time_constant"])

    def outputs(self, v):
        return {"CV": self.ctl.output()}

    def step(self, v, n, h):
        for _ in range(n):
            self.ctl.step(v["PV"], h)
        self.k += n


class _FGen(PlantModel):
    """FGen + FSel: f[fault] = FGen(t) at the communication point t = k*h, other elements 0."""

    def __init__(self, v):
        super().__init__(v)
        self.schedule = FaultSchedule(v["fault"], v["fault_strength"], v["fault_start"],
                                      v["fault_end"], v["fault_development_time"],
                                      v["fault_direction"])
        self.h = v["step_size"]

    def outputs(self, v):
        f = fsel(self.schedule.value(self.k * self.h), self.schedule.fault)
        return dict(zip(_F, (float(x) for x in f)))


MODELS: dict[str, type[PlantModel]] = {
    "ProcBV": _ProcBV, "ProcTran": _ProcTran, "ProcFaults": _ProcFaults, "Tank": _Tank,
    "Pipes": _Pipes, "Controller": _Controller, "FGen": _FGen,
}


class PlantSlave(FmuSlave):
    """pythonfmu slave of one plant FMU (:data:`dablib_fmi.fmi.variables.PLANT_FMUS`)."""

    uses_kernel = False

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._model: PlantModel | None = None
        self._outnames = [v.name for v in self.spec.variables if v.causality == "output"]

    def _publish_model(self) -> None:
        self._v.update(self._model.outputs(self._v))

    # the callbacks are FmuSlave's; these hooks run the plant model instead of an Engine
    def _create(self) -> None:
        check_step(self._v["step_size"])
        self._model = MODELS[self.model](self._v)

    def _clock(self) -> tuple[float, float] | None:
        if self._model is None:
            return None
        h = self._v["step_size"]
        return h, self._model.k * h

    def _start(self) -> None:
        self._publish_model()

    def _advance(self, n: int) -> None:
        self._model.step(self._v, n, self._v["step_size"])
        self._publish_model()

    def _simulation_state(self) -> dict:
        """The plant model's state; empty before initialisation."""
        return {} if self._model is None else {"model": self._model.state()}

    _SIMULATION_FIELDS = frozenset({"model"})

    def _simulation_mismatch(self, state: dict) -> str | None:
        """Why ``state["model"]`` is not a state of this plant model: [k, then each attribute
        of :attr:`PlantModel.STATE`]; k an integer 0 .. 2^53, floats finite, a noise
        generator state (``int``) in the generator's cycle."""
        s = state["model"]
        kinds = MODELS[self.model].STATE
        if not isinstance(s, list) or len(s) != 1 + len(kinds):
            return f"the plant model state is not a list of {1 + len(kinds)} values"
        if type(s[0]) is not int or not 0 <= s[0] <= 2**53:
            return f"the step counter k = {s[0]!r} is not an integer in 0..2^53"
        for (name, kind), value in zip(kinds, s[1:]):
            if kind is int and not (type(value) is int
                                    and GEN_STATE_MIN <= value <= GEN_STATE_MAX):
                return (f"{name} = {value!r} is not a noise generator state "
                        f"{GEN_STATE_MIN}..{GEN_STATE_MAX}")
            if kind is float and not (type(value) in (float, int) and math.isfinite(value)):
                return f"{name} = {value!r} is not a finite number"
        return None

    def _restore_simulation(self, state: dict) -> None:
        """Rebuild the plant model from :meth:`_simulation_state`."""
        if "model" in state:
            self._model = MODELS[self.model](self._v)
            self._model.set_state(state["model"])
        else:
            self._model = None
