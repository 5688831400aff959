"""The FMI side: FMU variable tables (no pythonfmu), the slave runtime (pythonfmu for FMI 2.0,
pythonfmu3 for FMI 3.0), the Example IV plant slaves, the FMU builds (FMI 2.0 and 3.0), the SSP
system and the FMPy host (interface.md §2, docs/fmu.md, docs/example4.md).

Imports the model and the simulation; pythonfmu and fmpy only where an FMU is built or run.
"""
