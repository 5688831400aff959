"""Slave of Controller.fmu, an Example IV plant FMU (docs/example4.md).

A thin adapter: the variables and the model are in the dablib_fmi copy the FMU carries in
resources/ (loaded by dablib_fmi_boot.bind_slave; interface.md §2.1).  Build with
`dablib-fmi build`.
"""

import dablib_fmi_boot as boot

boot.pin_module(globals())  # works around pythonfmu 0.7.0's exit crash, see pin_module
# No class statement: pythonfmu runs this text again at every fmi2Instantiate and keeps
# every class it defines.  bind_slave binds Controller (and "") to a new slave class of the
# FMU being instantiated, released with its instance; see dablib_fmi_boot.bind_slave.
if hasattr(boot, "bind_slave"):
    boot.bind_slave(globals(), __file__, "Controller",
                    "FMI 2.0 co-simulation slave Controller (docs/example4.md).", "PlantSlave")
else:  # the loader of an FMU by an older dablib-fmi came first in this process
    base = boot.slave_base(__file__, "PlantSlave")
    ns = {"model": "Controller", "__module__": __name__}
    globals()["Controller"] = globals()[""] = type("Controller", (base,), ns)
    del base, ns  # no class may stay in this text's namespace (see above)
