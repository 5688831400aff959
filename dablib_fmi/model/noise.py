"""ADist artificial disturbances: 50 Hz mains sine plus band-limited white noise.

Spec: blocks.md §2 (ADist), §3 (generator).  The white noise is Simulink's legacy
"Random Number" generator (Park-Miller minimal standard LCG, Marsaglia polar method,
seed scrambling), which reproduces recorded DABLib noise bit for bit (blocks.md §3.3).
"""

from __future__ import annotations

import math

from . import fdlibm
from ._jit import njit

__all__ = [
    "NOISE_GAIN",
    "GEN_STATE_MIN",
    "GEN_STATE_MAX",
    "SINE_AMPLITUDE",
    "SINE_OMEGA",
    "seed_state",
    "draw_uniform",
    "accept_pair",
    "polar_normal",
    "draw_normal",
    "mains_sine",
]

#: ADist noise power Cov = 0.0025*2/1e6 = 5e-9 (blocks.md §2), normalised units^2 * s.
NOISE_COV = 0.0025 * 2 / 1000000
#: Band-limited white-noise sample time Ts [s] (hard-wired 0.0025 in every Tranducer).
NOISE_TS = 0.0025
#: BLWN gain sqrt(Cov)/sqrt(Ts) on the unit normal (blocks.md §3.3 step 4); sigma ~ 1.414e-3.
NOISE_GAIN = math.sqrt(NOISE_COV) / math.sqrt(NOISE_TS)
#: Mains sine amplitude [1] and angular frequency (2*pi)*50 [rad/s] (blocks.md §2).
SINE_AMPLITUDE = 0.0025
SINE_OMEGA = 2.0 * math.pi * 50.0

_MODULUS = 2147483647
#: The generator's states: 1 .. 2^31 - 2 (its full cycle, blocks.md §3.3; :func:`seed_state`
#: clamps into it).  0 and 2^31 - 1 are fixed points, from which no pair is ever accepted.
GEN_STATE_MIN = 1
GEN_STATE_MAX = _MODULUS - 1
_UNIT = 4.6566128752457969e-10  # the double nearest 1/(2^31 - 1)


def seed_state(seed: int) -> int:
    """Initial generator state of a seed (blocks.md §3.3 step 1).

    Seeds are reduced modulo 2**32 (negative values wrap in two's complement).
    """
    s = int(math.floor(seed)) % (1 << 32)
    hi = s >> 16
    lo = s & 0xFFFF
    b = s & 32768
    state = ((lo + b) * 65536 + b + hi) % (1 << 32)
    if state < 1:
        state = 1144108930
    elif state > 2147483646:
        state = 2147483646
    return state


@njit
def draw_uniform(state: int) -> tuple[float, int]:
    """One uniform in (0, 1) and the new state (blocks.md §3.3 step 2)."""
    # p mod (2^31 - 1) by folding the high bits (exact: 0 < p < 2^46, a Mersenne modulus)
    p = 16807 * state
    state = (p & _MODULUS) + (p >> 31)
    if state >= _MODULUS:
        state -= _MODULUS
    return state * _UNIT, state


@njit
def accept_pair(state: int) -> tuple[float, float, int]:
    """Advance to the next accepted polar pair: (v1, w = v1^2 + v2^2, state) (§3.3 step 3).

    Rejected pairs (w > 1) consume their two uniforms.
    """
    while True:
        u, state = draw_uniform(state)
        v1 = 2.0 * u - 1.0
        u, state = draw_uniform(state)
        v2 = 2.0 * u - 1.0
        w = v1 * v1 + v2 * v2
        if w <= 1.0:
            return v1, w, state


@njit
def polar_normal(v1: float, w: float) -> float:
    """The standard normal z = v1*sqrt(-2*ln(w)/w) of an accepted pair (fdlibm's log)."""
    return v1 * math.sqrt((-2.0 * fdlibm.log(w)) / w)


@njit
def draw_normal(state: int) -> tuple[float, int]:
    """One standard normal by the polar method and the new state (blocks.md §3.3 step 3)."""
    v1, w, state = accept_pair(state)
    return polar_normal(v1, w), state


#: The solver grid on which :func:`fdlibm.sin_cw` is verified equal to fdlibm's sin: stage
#: times of the ode4/ode5 steps with h = 0.0025 s, up to 86 400 s (tests/test_sine_reduction.py).
GRID_STEP = 0.0025
GRID_T_MAX = 86400.0


@njit
def mains_sine(t: float, grid: bool = False) -> float:
    """The 50 Hz disturbance 0.0025*sin((2*pi*50)*t) at time t [s] (blocks.md §2).

    ``grid`` says that t is a stage time of the default solver grid (h = :data:`GRID_STEP`,
    formed as the kernel forms it); then, up to :data:`GRID_T_MAX`, the sine is computed by
    the faster, there bit-identical :func:`fdlibm.sin_cw`.  Otherwise by fdlibm's sin.
    """
    if grid and t <= GRID_T_MAX:
        return SINE_AMPLITUDE * fdlibm.sin_cw(SINE_OMEGA * t)
    return SINE_AMPLITUDE * fdlibm.sin(SINE_OMEGA * t)
