"""The DABLib "Tranducer" measurement transducer (blocks.md §4).

Physical value -> span normalisation -> clamp -> multiplicative sensor fault -> clamp ->
ADist disturbances ((v + sine) + noise, blocks.md §2) -> clamp.
"""

from __future__ import annotations

from dablib_fmi.model._jit import njit
from dablib_fmi.model.blockmath import clip

__all__ = ["tranducer", "flow_measurement_f19"]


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


@njit(inline="always")
def flow_measurement_f19(F: float, f19: float, en: bool, sine: float, noise: float) -> float:
    """Flow rate sensor fault f19: the measured flow F' [1] of F [t/h] (span 40 t/h) through a
    Tranducer whose sensor fault is f19: F' = F'(1 - f19) (blocks.md §4.2, §9.3)."""
    return tranducer(F, 1.0 / 40.0, f19, en, sine, noise)
