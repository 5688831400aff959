"""dablib-fmi: the DAMADICS Actuator Benchmark Library (DABLib v1.22) in Python.

Bit-exact re-implementation of the DABLib blocks (Act, ExtAct, ProcAct, DGen, CorDGen and
their components), a performance-index calculator (PICalc) and FMI 2.0 co-simulation FMUs.

Quick use::

    from dablib_fmi import dgen
    res = dgen(13, "incipient")          # Step I scenario f13 incipient, 0..2400 s
    res["X_meas"]                          # numpy array, one value per second
"""

from importlib import import_module as _import_module

from .version import __version__

#: The public names and their modules, imported on first use (PEP 562): ``import dablib_fmi``
#: and the command line start without numpy and numba, so that Ctrl-C at once after starting
#: ``dablib-fmi`` is an orderly exit 130 (issue 19, class 8), and ``--help`` stays fast.
_LAZY = {
    "FaultSchedule": ".model.faults",
    "Inputs": ".sim.blocks", "act": ".sim.blocks", "cordgen": ".sim.blocks",
    "dgen": ".sim.blocks", "extact": ".sim.blocks", "procact": ".sim.blocks",
    "Engine": ".sim.engine", "Result": ".sim.engine",
    "MODES": ".sim.scenarios", "all_scenarios": ".sim.scenarios",
    "scenario": ".sim.scenarios", "valid_modes": ".sim.scenarios",
}
_SUBPACKAGES = ("model", "sim", "fmi", "workbench")


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(_import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    if name in _SUBPACKAGES:
        return _import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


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
