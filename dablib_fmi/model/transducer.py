"""The DABLib "Tranducer" measurement transducer (blocks.md §4).

Physical value -> span normalisation -> clamp -> multiplicative sensor fault -> clamp ->
ADist disturbances ((v + sine) + noise, blocks.md §2) -> clamp.
"""

from __future__ import annotations

from ._jit import njit
from .blockmath import clip

__all__ = ["tranducer"]


@njit(inline="always")
def tranducer(x: float, inv_span: float, fs: float, en: bool, sine: float, noise: float) -> float:
    """Measurement in [0, 1] of ``x`` (physical units).

    Parameters: ``inv_span`` = 1/ScFact [1/unit], ``fs`` sensor fault strength (clamped to
    [-1, 1]; y = x(1 - fs)), ``en`` disturbances on, ``sine`` the 50 Hz value and ``noise``
    the held white-noise value [1] at this time.
    """
    u1 = clip(x * inv_span, 0.0, 1.0)
    v = clip(u1 * (1.0 - 1.00 * clip(fs, -1.0, 1.0)), 0.0, 1.0)
    if en:
        return clip((v + sine) + noise, 0.0, 1.0)
    return clip(v, 0.0, 1.0)
