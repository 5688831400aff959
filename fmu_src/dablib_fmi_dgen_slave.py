"""Slave of DGen.fmu: the DABLib DGen block (benchmark data generator, no inputs).

A thin adapter: the variables and the model are in the dablib_fmi copy the FMU carries in
resources/ (loaded by dablib_fmi_boot.slave_base; interface.md §2.1).  Build with
`dablib-fmi build`.
"""

from dablib_fmi_boot import pin_module, slave_base

pin_module(globals())  # works around pythonfmu 0.7.0's exit crash, see pin_module


class DGen(slave_base(__file__, "DGenSlave")):
    """FMI 2.0 co-simulation slave DGen (interface.md §2)."""

    model = "DGen"
