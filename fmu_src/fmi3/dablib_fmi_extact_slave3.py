"""Slave of the FMI 3.0 ExtAct.fmu (interface.md §2.2; docs/fmu.md, "FMI 3.0").

A thin adapter: the variables and the model are in the dablib_fmi copy the FMU carries in
resources/ (loaded by dablib_fmi_boot.slave_base; interface.md §2.1).  Build with
`dablib-fmi build --fmi 3`.
"""

from dablib_fmi_boot import slave_base
from pythonfmu3 import Fmi3Slave

_Base = slave_base(__file__, "Fmu3Slave")


class ExtAct(_Base, Fmi3Slave):  # pythonfmu3 finds the class by "Fmi3Slave" in this line
    """FMI 3.0 co-simulation slave ExtAct."""

    model = "ExtAct"
