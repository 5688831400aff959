"""The "WUT Backlash" block (play of total width w) with its Hit-Crossing direction decoder.

Spec: core-actuator.md §4.11.  Used twice in CoreAct: on the servo-motor rod position
(width Dbf, faults f4/f8) and in the positioner feedback (width Df, fault f15).

State of one instance, a float64 array slice of length ``BACKLASH_STATE``:
``[hist, sprev, q, (sigma, prev_event, mode, y) of the rising detector, (...) of the falling one]``.
``sigma`` is the previous sign (-1, 0, +1; 2 = unknown), ``prev_event`` codes the accepted
event of the previous major step (0 none, 1 "-->0", 2 "+->0", 3 other).
"""

from __future__ import annotations

import numpy as np

from ._jit import njit
from .blockmath import sgn

__all__ = [
    "BACKLASH_STATE", "BACKLASH_HIST", "BACKLASH_Q", "backlash_init", "backlash_major",
    "backlash_output", "backlash_play",
]

BACKLASH_STATE = 11
_HIST, _SPREV, _Q, _RISE, _FALL = 0, 1, 2, 3, 7
_UNKNOWN = 2.0
#: Offsets of the history (held output) and of the flip-flop q in a backlash state.
BACKLASH_HIST, BACKLASH_Q = _HIST, _Q


def backlash_init() -> np.ndarray:
    """A fresh backlash state: history, previous input and flip-flop at 0, signs unknown."""
    st = np.zeros(BACKLASH_STATE)
    st[_RISE] = _UNKNOWN
    st[_FALL] = _UNKNOWN
    return st


@njit(_nrt=False)
def _hitcross(st, o: int, d: float, rising: bool) -> float:
    """One Hit-Crossing detector (offset 0) at a major step; returns its output 0/1."""
    sigma = st[o]
    s = sgn(d)
    event = 0.0
    if sigma != _UNKNOWN and s != sigma:
        if rising:
            if sigma == -1.0 and s == 1.0:
                event = 3.0
            elif sigma == -1.0 and s == 0.0:
                event = 1.0
            elif sigma == 0.0 and s == 1.0 and st[o + 1] != 1.0:
                event = 3.0
        else:
            if sigma == 1.0 and s == -1.0:
                event = 3.0
            elif sigma == 1.0 and s == 0.0:
                event = 2.0
            elif sigma == 0.0 and s == -1.0 and st[o + 1] != 2.0:
                event = 3.0
    st[o] = s
    st[o + 1] = event
    y = st[o + 3]
    if st[o + 2] == 0.0:
        if event != 0.0:
            y = 1.0 - y
            st[o + 2] = 1.0
        elif y == 1.0 and d != 0.0:
            y = 0.0
    else:
        if d != 0.0:
            y = 0.0
        st[o + 2] = 0.0
    st[o + 3] = y
    return y


@njit(_nrt=False)
def backlash_major(st, o: int, s: float) -> None:
    """Major-step update of the direction flip-flop from the input ``s`` (§4.11 steps 1-3)."""
    d = s - st[o + _SPREV]
    S = _hitcross(st, o + _RISE, d, True)
    R = _hitcross(st, o + _FALL, d, False)
    if S == 1.0 and R == 0.0:
        st[o + _Q] = 1.0
    elif R == 1.0:
        st[o + _Q] = 0.0


@njit
def backlash_play(q: float, h: float, s: float, w: float) -> float:
    """Backlash output for input ``s`` [m], width ``w`` [m], flip-flop ``q`` and history ``h``
    [m] (§4.11 step 4).  Both sides are computed and one is selected (no branch on q, so that a
    loop over lanes vectorises)."""
    up = s - 0.5 * w
    dn = s + 0.5 * w
    yu = up if up >= h else h
    yd = dn if dn <= h else h
    return yu if q >= 0.5 else yd


@njit(_nrt=False)
def backlash_output(st, o: int, s: float, w: float) -> float:
    """Backlash output for input ``s`` [m], width ``w`` [m], held q and hist (§4.11 step 4)."""
    return backlash_play(st[o + _Q], st[o + _HIST], s, w)
