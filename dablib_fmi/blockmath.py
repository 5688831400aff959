"""Simulink block semantics used everywhere in the model (spec core-actuator.md §6.3, §6.8).

Each function reproduces the arithmetic of one Simulink block exactly (including the
signed zero it returns), so that the model is bit-identical to DABLib.
"""

from __future__ import annotations

from dablib_fmi._jit import njit

__all__ = ["clip", "sgn", "lookup", "gate"]


@njit(inline="always")
def clip(u: float, lo: float, hi: float) -> float:
    """Saturate block: ``hi`` if u >= hi, ``u`` if u > lo, else ``lo`` (NaN -> lo)."""
    if u >= hi:
        return hi
    if u > lo:
        return u
    return lo


@njit(inline="always")
def sgn(u: float) -> float:
    """Sign block: -1, 0 or +1 (sgn(0) = 0)."""
    if u > 0.0:
        return 1.0
    if u < 0.0:
        return -1.0
    return 0.0


@njit(inline="always")
def lookup(u: float, xs, ys) -> float:
    """1-D Look-Up Table block with linear interpolation and extrapolation.

    Segment choice and arithmetic of core-actuator.md §6.8 rule 6: segment i with
    x_i < u <= x_{i+1} for u >= 0 and x_i <= u < x_{i+1} for u < 0, the first or last
    segment at and beyond the ends; y = y_i + m*(u - x_i), m = (y_{i+1}-y_i)/(x_{i+1}-x_i).
    """
    last = xs.shape[0] - 2
    i = 0
    if u >= 0.0:
        while i < last and u > xs[i + 1]:
            i += 1
    else:
        while i < last and u >= xs[i + 1]:
            i += 1
    m = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
    return ys[i] + m * (u - xs[i])


@njit(inline="always")
def gate(s: float, u: float, lo: float, hi: float) -> float:
    """Derivative of a limited integrator at (clamped) state ``s`` (core-actuator.md §4.14)."""
    if lo < s < hi:
        return u
    if s <= lo and u > 0.0:
        return u
    if s >= hi and u < 0.0:
        return u
    return 0.0
