"""The model: the DABLib actuator components and the compiled kernel (numpy + numba only).

Components (core-actuator.md, blocks.md): :mod:`.positioner`, :mod:`.servomotor`,
:mod:`.valve`, :mod:`.backlash`, :mod:`.transducer`, the fault functions :mod:`.faults`, the
noise sources :mod:`.noise`, the fdlibm port :mod:`.fdlibm` and the kernel with the fixed-step
solvers :mod:`.kernel`; :mod:`._jit` compiles them.  Imports nothing else of dablib_fmi.
"""

from ._jit import COLD_START_S, kernel_cache_cold

__all__ = ["COLD_START_S", "kernel_cache_cold"]
