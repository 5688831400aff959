"""The pythonfmu3 slave runtime of the FMI 3.0 FMUs ACT, ExtAct, ProcAct, DGen (interface.md §2.2).

:class:`Fmu3Slave` and :class:`DGen3Slave` are :class:`~dablib_fmi.fmi.logic.SlaveLogic` and
:class:`~dablib_fmi.fmi.logic.DGenLogic`, the same code as the FMI 2.0 slaves (so the same
numbers and messages), on pythonfmu3's ``Fmi3Slave``; only what the FMI 3.0 API names
differently is here:

* variables: the table :data:`dablib_fmi.fmi.variables.FMUS` in the same order (value
  references as in the FMI 2.0 FMU); Real -> Float64, Integer -> Int32, Boolean -> Boolean;
  the fault vector stays the 19 scalars ``f[1]`` ... ``f[19]`` (docs/fmu.md, "FMI 3.0"); the
  independent variable ``time`` after them (FMI 3.0 requires one);
* ``get_float64``/``set_float64``, ``get_int32``/``set_int32``, ``get_boolean``/``set_boolean``
  that never raise (an unknown value reference or a write to an output is logged as an error);
* ``do_step`` returns pythonfmu3's step result with status fmi3Error after any error, because
  pythonfmu3's wrapper passes that status on (it cannot for the other calls: they return
  fmi3OK unless Python raised, and a raise gives fmi3Fatal and frees the instance twice).

The FMU's native shim (``fmu_src/dablib_fmi_shim3.c``) returns fmi3Error for the other calls
that logged one.  Inside an FMU this module is part of the FMU's own dablib_fmi copy
(``_dablib_fmi_<digest>``, fmu_src/dablib_fmi_boot.py) and pythonfmu3 is the copy the FMU
carries in resources/; the slave modules in ``fmu_src/fmi3/`` are one-line subclasses.
"""

from __future__ import annotations

from typing import Any

from pythonfmu3 import Boolean, Float64, Fmi3Slave, Int32
from pythonfmu3.enums import Fmi3Causality, Fmi3Status, Fmi3Variability
from pythonfmu3.fmi3slave import Fmi3StepResult

from .logic import FMI3_CALLS, DGenLogic, SlaveLogic, accessors
from .variables import TIME_DESCRIPTION

__all__ = ["Fmu3Slave", "DGen3Slave"]


class Fmu3Slave(SlaveLogic, Fmi3Slave):
    """pythonfmu3 slave of one FMI 3.0 dablib-fmi FMU; subclasses set :attr:`model`.

    pythonfmu3 finds the slave class by the text ``Fmi3Slave`` in its ``class`` line, so the
    slave modules name it among the bases.
    """

    VARIABLES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean}  # variables.FMI3_TYPES
    CAUSALITY = Fmi3Causality
    VARIABILITY = Fmi3Variability
    STATUS = Fmi3Status
    CALLS = FMI3_CALLS
    GUID_ATTRIBUTE = "instantiationToken"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       description=TIME_DESCRIPTION, getter=self._time))

    def _time(self) -> float:
        """The independent variable: the simulation time [s] (0 before initialisation)."""
        clock = self._clock()
        return 0.0 if clock is None else clock[1]

    def do_step(self, current_time: float, step_size: float) -> Fmi3StepResult:
        """fmi3DoStep: SlaveLogic.do_step; status fmi3Error if it or an earlier call failed."""
        ok = super().do_step(current_time, step_size)
        status = Fmi3Status.ok if ok and self._error is None else Fmi3Status.error
        return Fmi3StepResult(status=status)

    get_float64, set_float64 = accessors(Float64, float)
    get_int32, set_int32 = accessors(Int32, int)
    get_boolean, set_boolean = accessors(Boolean, bool)


class DGen3Slave(DGenLogic, Fmu3Slave):
    """pythonfmu3 slave of DGen.fmu (FMI 3.0): DGen's 1 s hold and scenario check."""
