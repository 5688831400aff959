"""``model._jit.njit`` (issue 14): helpers are compiled as subroutines of their callers.

A function called only from compiled code gets no dispatcher, no wrappers and no machine code
of its own; a function called from Python gets a ``numba.njit`` dispatcher on that first call.
The results are those of the interpreted source (hand-derived values below).
"""

from __future__ import annotations

import math

import pytest

from dablib_fmi.model import _jit

if not _jit.JIT:  # pragma: no cover - numba absent or DABLIB_FMI_JIT=0
    pytest.skip("numba absent or DABLIB_FMI_JIT=0", allow_module_level=True)


@_jit.njit(cache=False)
def _leaf(x: float) -> float:
    return x * x + 1.0


@_jit.njit(cache=False)
def _middle(x: float, flag: bool) -> float:
    return _leaf(x) if flag else -_leaf(x)


@_jit.njit(cache=False, specialise=True)
def _literal(x: float, flag: bool) -> float:
    return x + 1.0 if flag else x - 1.0


@_jit.njit(cache=False)
def _entry(x: float) -> float:
    return _middle(x, True) + _middle(x, False) * 0.5 + _literal(x, True) + _literal(x, False)


def test_entry_links_its_helpers_without_compiling_them() -> None:
    """3.0 -> (9+1) + 0.5*(-(9+1)) + 4 + 2 = 11; the helpers get no dispatcher."""
    assert _entry(3.0) == 11.0
    assert _entry.signatures  # compiled from Python: a dispatcher
    assert _leaf._dispatcher is None and _middle._dispatcher is None
    assert _literal._dispatcher is None


def test_helper_called_from_python_is_compiled_too() -> None:
    """A helper called from Python (as the component tests do) gets its own dispatcher."""
    assert _middle(0.5, False) == -1.25
    assert _middle.signatures and _middle.py_func(0.5, False) == -1.25
    assert math.isnan(_leaf(math.nan))


def test_bitcasts() -> None:
    """f2i/i2f: the IEEE-754 bits of 1.0 are 0x3FF0000000000000, of -0.0 the sign bit."""
    assert _jit.f2i(1.0) == 0x3FF0000000000000
    assert _jit.f2i(-0.0) == -(2**63)
    assert _jit.i2f(0x4000000000000000) == 2.0
