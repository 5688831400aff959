"""Slave of ExtAct.fmu: the DABLib ExtAct block (Act plus Pz', CVI', Ps').

A thin adapter: the variables and the model live in the installed dablib_fmi package
(dablib_fmi.fmi.variables, dablib_fmi.sim.engine.Engine), which the FMU imports from the host's
Python.  Build with `dablib-fmi build`.
"""

from dablib_fmi.fmi.slave import FmuSlave, pin_module

pin_module(globals())  # works around pythonfmu 0.7.0's exit crash, see pin_module


class ExtAct(FmuSlave):
    """FMI 2.0 co-simulation slave ExtAct (interface.md §2)."""

    model = "ExtAct"
