"""Simulation on top of the model: the Engine, the DABLib blocks, the Step I scenarios, the
process components and the Example IV plant (interface.md §2, blocks.md §13, §15).

Imports the model only.
"""
