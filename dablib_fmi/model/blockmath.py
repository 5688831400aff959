"""Simulink block semantics used everywhere in the model (spec core-actuator.md §6.3, §6.8).

Each function reproduces the arithmetic of one Simulink block exactly (including the
signed zero it returns), so that the model is bit-identical to DABLib.
"""

from __future__ import annotations

import numpy as np

from ._jit import f2i, njit

__all__ = ["clip", "sgn", "table", "lookup", "gate", "memo_hit", "memo_store"]


@njit
def clip(u: float, lo: float, hi: float) -> float:
    """Saturate block: ``hi`` if u >= hi, ``u`` if u > lo, else ``lo`` (NaN -> lo)."""
    if u >= hi:
        return hi
    if u > lo:
        return u
    return lo


@njit
def sgn(u: float) -> float:
    """Sign block: -1, 0 or +1 (sgn(0) = 0)."""
    if u > 0.0:
        return 1.0
    if u < 0.0:
        return -1.0
    return 0.0


def table(xs, ys) -> np.ndarray:
    """A Look-Up Table as a (3, n) array: breakpoints, values and segment slopes.

    The slopes m_i = (y_{i+1} - y_i)/(x_{i+1} - x_i) are computed here once, with the same
    IEEE operations the block performs, so :func:`lookup` gives the same bits without a
    division per call.
    """
    x = np.asarray(xs, dtype=np.float64)
    y = np.asarray(ys, dtype=np.float64)
    if x.ndim != 1 or x.shape != y.shape or x.size < 2 or np.any(np.diff(x) <= 0):
        raise ValueError("a lookup table needs >= 2 strictly increasing breakpoints")
    m = np.zeros_like(x)
    m[:-1] = (y[1:] - y[:-1]) / (x[1:] - x[:-1])
    return np.ascontiguousarray(np.stack([x, y, m]))


@njit(_nrt=False)
def lookup(u: float, tab) -> float:
    """1-D Look-Up Table block with linear interpolation and extrapolation.

    Segment choice and arithmetic of core-actuator.md §6.8 rule 6: segment i with
    x_i < u <= x_{i+1} for u >= 0 and x_i <= u < x_{i+1} for u < 0, the first or last
    segment at and beyond the ends; y = y_i + m*(u - x_i), m = (y_{i+1}-y_i)/(x_{i+1}-x_i).
    ``tab`` is made by :func:`table`.  The segment is the last inner breakpoint below u (the
    breakpoints increase, so the tests below hold for a prefix of them), found by selects
    without a branch or an indexed load, so that a loop over lanes vectorises.
    """
    last = tab.shape[1] - 2
    neg = u < 0.0
    xi = tab[0, 0]
    yi = tab[1, 0]
    mi = tab[2, 0]
    for j in range(1, last + 1):
        xj = tab[0, j]
        below = (u > xj) | (neg & (u == xj))
        xi = xj if below else xi
        yi = tab[1, j] if below else yi
        mi = tab[2, j] if below else mi
    return yi + mi * (u - xi)


@njit
def gate(s: float, u: float, lo: float, hi: float) -> float:
    """Derivative of a limited integrator at (clamped) state ``s`` (core-actuator.md §4.14)."""
    keep = ((lo < s) & (s < hi)) | ((s <= lo) & (u > 0.0)) | ((s >= hi) & (u < 0.0))
    return u if keep else 0.0


@njit(_nrt=False)
def memo_hit(memo: np.ndarray, base: int, keys: tuple) -> bool:
    """True if ``memo[base:base+len(keys)]`` holds ``keys``, compared bit for bit.

    The exact-argument memos of the kernel: a hit returns stored results that are the same
    bits a recomputation would give (-0.0 and 0.0 are different keys).
    """
    for i in range(len(keys)):
        if f2i(keys[i]) != f2i(memo[base + i]):
            return False
    return True


@njit(_nrt=False)
def memo_store(memo: np.ndarray, base: int, keys: tuple) -> None:
    """Store ``keys`` at ``memo[base:]`` (see :func:`memo_hit`); results follow the keys."""
    for i in range(len(keys)):
        memo[base + i] = keys[i]
