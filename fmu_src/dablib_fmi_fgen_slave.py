"""Slave of FGen.fmu, an Example IV plant FMU (docs/example4.md).

A thin adapter: the variables and the model are in the dablib_fmi copy the FMU carries in
resources/ (loaded by dablib_fmi_boot.slave_base; interface.md §2.1).  Build with
`dablib-fmi build`.
"""

from dablib_fmi_boot import pin_module, slave_base

pin_module(globals())  # works around pythonfmu 0.7.0's exit crash, see pin_module


class FGen(slave_base(__file__, "PlantSlave")):
    """FMI 2.0 co-simulation slave FGen (docs/example4.md)."""

    model = "FGen"


# pythonfmu runs this body again at every fmi2Instantiate, with the class statement's name
# bound apart from the module, and then takes the module's attribute: make it this run's class
# (the model of the FMU being instantiated, dablib_fmi_boot.slave_base).
globals()["FGen"] = FGen
