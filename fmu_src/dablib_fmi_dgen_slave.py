"""Slave of DGen.fmu: the DABLib DGen block (benchmark data generator, no inputs).

A thin adapter: the variables and the model live in the installed dablib_fmi package
(dablib_fmi.fmi.variables, dablib_fmi.sim.engine.Engine), which the FMU imports from the host's
Python.  Build with `dablib-fmi build`.
"""

from dablib_fmi.fmi.slave import DGenSlave, pin_module

pin_module(globals())  # works around pythonfmu 0.7.0's exit crash, see pin_module


class DGen(DGenSlave):
    """FMI 2.0 co-simulation slave DGen (interface.md §2)."""

    model = "DGen"
