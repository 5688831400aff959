"""dablib-fmi: the DAMADICS Actuator Benchmark Library (DABLib v1.22) in Python.

Bit-exact re-implementation of the DABLib blocks (Act, ExtAct, ProcAct, DGen, CorDGen and
their components), a performance-index calculator (PICalc) and FMI 2.0 and FMI 3.0
co-simulation FMUs.

Quick use::

    from dablib_fmi import dgen
    res = dgen(13, "incipient")          # Step I scenario f13 incipient, 0..2400 s
    res["X_meas"]                          # numpy array, one value per second
"""

from .model.faults import FaultSchedule
from .sim.blocks import Inputs, act, cordgen, dgen, extact, procact
from .sim.engine import Engine, Result
from .sim.scenarios import MODES, all_scenarios, scenario, valid_modes
from .version import __version__

__all__ = [
    "Engine",
    "FaultSchedule",
    "Inputs",
    "MODES",
    "Result",
    "act",
    "all_scenarios",
    "cordgen",
    "dgen",
    "extact",
    "procact",
    "scenario",
    "valid_modes",
    "__version__",
]
