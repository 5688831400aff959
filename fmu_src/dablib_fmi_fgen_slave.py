"""Slave of FGen.fmu, an Example IV plant FMU (docs/example4.md).

A thin adapter: the variables and the model live in the installed dablib_fmi package
(dablib_fmi.fmi.variables.PLANT_FMUS, dablib_fmi.fmi.plant), which the FMU imports from the host's
Python.  Build with `dablib-fmi build`.
"""

from dablib_fmi.fmi.plant import PlantSlave
from dablib_fmi.fmi.slave import pin_module

pin_module(globals())  # works around pythonfmu 0.7.0's exit crash, see pin_module


class FGen(PlantSlave):
    """FMI 2.0 co-simulation slave FGen (docs/example4.md)."""

    model = "FGen"
