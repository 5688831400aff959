"""The pythonfmu3 slave runtime of the FMI 3.0 FMUs ACT, ExtAct, ProcAct, DGen (interface.md §2.2).

The FMI 3.0 slaves are the FMI 2.0 ones (:mod:`dablib_fmi.fmi.slave`) on pythonfmu3's base
class: :class:`Fmu3Slave` and :class:`DGen3Slave` take every model, parameter-check, state and
error-handling method from :class:`~dablib_fmi.fmi.slave.FmuSlave` and
:class:`~dablib_fmi.fmi.slave.DGenSlave` unchanged (the same functions, so the same numbers and
messages) and add only what the FMI 3.0 API names differently:

* variables: the table :data:`dablib_fmi.fmi.variables.FMUS` in the same order (value
  references as in the FMI 2.0 FMU); Real -> Float64, Integer -> Int32, Boolean -> Boolean;
  the fault vector stays the 19 scalars ``f[1]`` ... ``f[19]`` (docs/fmu.md, "FMI 3.0");
* ``get_float64``/``set_float64``, ``get_int32``/``set_int32``, ``get_boolean``/``set_boolean``
  that never raise (an unknown value reference or a write to an output is logged as an error);
* ``do_step`` returns pythonfmu3's step result with status fmi3Error after any error, because
  pythonfmu3's wrapper passes that status on (it cannot for the other calls: they return
  fmi3OK unless Python raised, and a raise gives fmi3Fatal and frees the instance twice).

Errors are logged with status fmi3Error and remembered; every later fmi3DoStep returns
fmi3Error, and the FMU's native shim (``fmu_src/dablib_fmi_shim3.c``) returns fmi3Error for
the other calls that logged one.  The slave modules in ``fmu_src/fmi3/`` are one-line subclasses.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

# inside an FMU this is the pythonfmu3 bundled in its resources/, at build time the installed one
from pythonfmu3 import Boolean, Float64, Fmi3Slave, Int32
from pythonfmu3.enums import Fmi3Causality, Fmi3Status, Fmi3Variability
from pythonfmu3.fmi3slave import Fmi3StepResult

from ..model.faults import N_FAULTS
from .slave import DGenSlave, FmuSlave
from .variables import FMUS, TIME_DESCRIPTION, Var

__all__ = ["Fmu3Slave", "DGen3Slave"]

_CLASSES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean}  # variables.FMI3_TYPES


def _pythonfmu3_var(v: Var, getter, setter):
    return _CLASSES[v.type](v.name, causality=getattr(Fmi3Causality, v.causality),
                            variability=getattr(Fmi3Variability, v.fmi_variability),
                            description=v.description, getter=getter, setter=setter)


class Fmu3Slave(Fmi3Slave):
    """pythonfmu3 slave of one dablib-fmi FMU: the FMI 2.0 slave's logic on FMI 3.0 names.

    Subclasses set :attr:`model` (the FMU name).  pythonfmu3 finds the slave class by the
    text ``Fmi3Slave`` in its ``class`` line, so the slave modules name it among the bases.
    """

    model: ClassVar[str] = ""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.spec = FMUS[self.model]
        self.modelName = self.model  # pythonfmu3 names the binaries after it
        self._error: str | None = None
        self._engine = None
        self._running = False
        self._v: dict[str, Any] = {v.name: (0.0 if v.start is None else v.start)
                                   for v in self.spec.variables}
        for v in self.spec.variables:
            setter = None if v.causality == "output" else self._setter(v)
            self.register_variable(_pythonfmu3_var(v, self._getter(v.name), setter))
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       description=TIME_DESCRIPTION, getter=self._time))
        self._outs = [(v.name, v.out) for v in self.spec.variables if v.out is not None]
        self._inputs = [v.name for v in self.spec.variables
                        if v.causality == "input" and not v.name.startswith("f[")]
        self._faults = [f"f[{i}]" for i in range(1, N_FAULTS + 1)]
        self._build_error = self._check_build(kwargs.get("resources"))
        # the state header names the FMU (fmi2DeSerializeFMUstate's check, FmuSlave)
        self._guid = FmuSlave._read_guid(kwargs.get("resources"), "instantiationToken")

    def _time(self) -> float:
        """The independent variable: the simulation time [s] (0 before initialisation)."""
        clock = self._clock()
        return 0.0 if clock is None else clock[1]

    def _fail(self, message: str) -> None:
        """Log ``message`` with fmi3Error and remember it (the FMU refuses to step on)."""
        if self._error is None:
            self._error = message
        self.log(f"{self.model}: {message}", Fmi3Status.error)

    # the FMI 2.0 slave's methods, unchanged
    _getter = FmuSlave._getter
    _setter = FmuSlave._setter
    _check_build = FmuSlave._check_build
    _solver = FmuSlave._solver
    _make_engine = FmuSlave._make_engine
    _set_engine_inputs = FmuSlave._set_engine_inputs
    _publish = FmuSlave._publish
    _create = FmuSlave._create
    _clock = FmuSlave._clock
    _start = FmuSlave._start
    _advance = FmuSlave._advance
    setup_experiment = FmuSlave.setup_experiment
    exit_initialization_mode = FmuSlave.exit_initialization_mode
    _get = FmuSlave._get
    _set = FmuSlave._set
    _get_fmu_state = FmuSlave._get_fmu_state
    _set_fmu_state = FmuSlave._set_fmu_state
    _simulation_state = FmuSlave._simulation_state
    _restore_simulation = FmuSlave._restore_simulation
    _state_mismatch = FmuSlave._state_mismatch
    _shape_mismatch = FmuSlave._shape_mismatch
    _fmu_state_to_bytes = staticmethod(FmuSlave._fmu_state_to_bytes)
    _fmu_state_from_bytes = staticmethod(FmuSlave._fmu_state_from_bytes)

    def do_step(self, current_time: float, step_size: float) -> Fmi3StepResult:
        """fmi3DoStep: FmuSlave.do_step; status fmi3Error if it or an earlier call failed."""
        ok = FmuSlave.do_step(self, current_time, step_size)
        status = Fmi3Status.ok if ok and self._error is None else Fmi3Status.error
        return Fmi3StepResult(status=status)

    def get_float64(self, vrs: list[int]) -> list[float]:
        return [float(x) for x in self._get(Float64, vrs)]

    def get_int32(self, vrs: list[int]) -> list[int]:
        return [int(x) for x in self._get(Int32, vrs)]

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return [bool(x) for x in self._get(Boolean, vrs)]

    def set_float64(self, vrs: list[int], values: list[float]) -> None:
        self._set(Float64, vrs, values)

    def set_int32(self, vrs: list[int], values: list[int]) -> None:
        self._set(Int32, vrs, values)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set(Boolean, vrs, values)


class DGen3Slave(Fmu3Slave):
    """pythonfmu3 slave of DGen.fmu (FMI 3.0): DGenSlave's 1 s hold and scenario check."""

    _make_engine = DGenSlave._make_engine
    _publish_held = DGenSlave._publish_held
    _start = DGenSlave._start
    _advance = DGenSlave._advance

    def _simulation_state(self) -> dict:
        """The engine state and the held sample (DGenSlave's format)."""
        state = FmuSlave._simulation_state(self)
        if state:
            state["held"] = self._held.tolist()
        return state

    def _restore_simulation(self, state: dict) -> None:
        FmuSlave._restore_simulation(self, state)
        if "engine" in state:
            self._held = np.array(state["held"], dtype=np.float64)
