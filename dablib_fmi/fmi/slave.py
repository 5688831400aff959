"""The pythonfmu slave runtime of the FMI 2.0 dablib-fmi FMUs (interface.md §2).

:class:`FmuSlave` is :class:`~dablib_fmi.fmi.logic.SlaveLogic` (every model, parameter-check,
state and error-handling method, shared with the FMI 3.0 slaves) on pythonfmu's
``Fmi2Slave``, with pythonfmu's variable classes and the fmi2 get/set callbacks.  The slave
modules in ``fmu_src/`` bind a subclass per instantiation (``dablib_fmi_boot.bind_slave``, no
class statement); the plant FMUs' slave is :mod:`dablib_fmi.fmi.plant`.

Inside an FMU this module is part of the FMU's own dablib_fmi copy, imported under the
private name ``_dablib_fmi_<digest>`` (fmu_src/dablib_fmi_boot.py, interface.md §2.1).
"""

from __future__ import annotations

# inside an FMU this is the pythonfmu bundled in its resources/, at build time the installed one
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from .logic import (
    INTERPRETED_SLOWDOWN,
    MAX_STEPS,
    REFUSED,
    STATE_FORMAT,
    DGenLogic,
    SlaveLogic,
    accessors,
)

__all__ = ["FmuSlave", "DGenSlave", "INTERPRETED_SLOWDOWN", "MAX_STEPS", "REFUSED",
           "STATE_FORMAT"]


class FmuSlave(SlaveLogic, Fmi2Slave):
    """pythonfmu slave of one FMI 2.0 dablib-fmi FMU; subclasses set :attr:`model`."""

    VARIABLES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
    CAUSALITY = Fmi2Causality
    VARIABILITY = Fmi2Variability
    STATUS = Fmi2Status

    get_real, set_real = accessors(Real, float)
    get_integer, set_integer = accessors(Integer, int)
    get_boolean, set_boolean = accessors(Boolean, bool)
    get_string, set_string = accessors(String, str)


class DGenSlave(DGenLogic, FmuSlave):
    """pythonfmu slave of DGen.fmu (FMI 2.0): DGen's 1 s hold and scenario check."""
