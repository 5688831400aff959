"""The FMI 2.0 side: FMU variable tables (no pythonfmu), the pythonfmu slave runtime, the
Example IV plant slaves, the FMU build, the SSP system and the FMPy host (interface.md §2,
docs/fmu.md, docs/example4.md).

Imports the model and the simulation; pythonfmu and fmpy only where an FMU is built or run.
"""
