"""Slave of the FMI 3.0 ACT.fmu (interface.md §2.2; docs/fmu.md, "FMI 3.0").

A thin adapter: the variables and the model live in the installed dablib_fmi package
(dablib_fmi.fmi.variables.FMUS, dablib_fmi.fmi.slave3), which the FMU imports from the host's
Python.  Build with `dablib-fmi build --fmi 3`.
"""

from pythonfmu3 import Fmi3Slave

from dablib_fmi.fmi.slave3 import Fmu3Slave


class ACT(Fmu3Slave, Fmi3Slave):  # pythonfmu3 finds the class by "Fmi3Slave" in this line
    """FMI 3.0 co-simulation slave ACT."""

    model = "ACT"
