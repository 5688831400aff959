"""Electro-pneumatic positioner: set-point filter, feedback, P-controller, E/P transducer.

Spec: core-actuator.md §4.1 (filter), §4.3 (rod sensor, f13), §4.4 (feedback, f15),
§4.5 (P-controller), §4.6 (E/P transducer, f12).  All functions are pure; the ZOH and the
feedback backlash state live in the solver (core-actuator.md §6).
"""

from __future__ import annotations

from dablib_fmi.model import fdlibm
from dablib_fmi.model._jit import njit
from dablib_fmi.model.blockmath import clip, lookup, table
from dablib_fmi.model.servomotor import INV_STROKE, STROKE

__all__ = [
    "FILTER_A",
    "FILTER_C",
    "ZOH_STEPS",
    "rod_sensor",
    "feedback_angle",
    "angle_to_pv",
    "feedback_backlash_f15",
    "controller",
    "ep_transducer",
]

#: Set-point filter 1/(0.30 s + 1), Simulink state-space realisation x' = A x + u, y = C x (§3.1).
FILTER_A = -1.0 / 0.30
FILTER_C = 1.0 / 0.30
#: The P-controller's ZOH (sample time 0.035 s) hits at the major steps k = 0 (mod ZOH_STEPS)
#: of the 0.0025 s solver step (core-actuator.md §4.5, §6.5: an integer step count).
ZOH_STEPS = 14
_SENSOR_LO = -0.25 * STROKE
_SENSOR_HI = 1.25 * STROKE
_PI_DABLIB = 3.1415926  # the constant of the feedback angle block (not pi)
_IDENTITY = table([-2.0, 2.0], [-2.0, 2.0])
_EP = table([-1.00, -0.94, -0.54, 0.46, 0.86, 1.00], [-0.55, -0.55, -0.02, 0.02, 1.00, 1.00])


@njit(inline="always")
def rod_sensor(X: float, f13: float) -> tuple[float, float]:
    """Rod displacement sensor with f13: (X' [1], feedback position Xfb [m]) (§4.3)."""
    Xs = clip(X, _SENSOR_LO, _SENSOR_HI)
    Xf = Xs * (1.0 + 1.25 * clip(f13, -1.0, 1.0))
    Xfb = clip(Xf, _SENSOR_LO, _SENSOR_HI)
    Xm = clip(Xf, 0.0, STROKE) * INV_STROKE
    return Xm, Xfb


@njit(inline="always")
def feedback_angle(yp: float) -> float:
    """Potentiometer angle phi [deg] = asin((1/0.0381)*(yp - 0.01905))*180/3.1415926 (§4.4)."""
    a = INV_STROKE * (yp - 0.01905)
    return fdlibm.asin(a) * 180.0 / _PI_DABLIB


@njit(inline="always")
def angle_to_pv(phi: float) -> float:
    """PV [1] from the angle phi [deg]: the 1/60 gain, +0.5, the identity table, clips (§4.4)."""
    u = clip(phi * (1.0 / 60.0) + 0.5, -2.0, 2.0)
    return clip(lookup(u, _IDENTITY) * 1.0, -128.0, 127.0)


@njit(inline="always")
def feedback_backlash_f15(f15: float) -> float:
    """Positioner feedback fault f15: width [m] of the feedback backlash, STROKE*clamp(f15, 0, 1)
    (§4.4); 0 without the fault."""
    return STROKE * 1.0 * clip(f15, 0.0, 1.0)


@njit(inline="always")
def controller(SP: float, PV: float) -> float:
    """P-controller output c in [-1, 1] before the 35 ms ZOH (Kp = 100) (§4.5)."""
    return clip(1.0 * clip(100.0 * (SP - PV), -128.0, 127.0), -1.0, 1.0)


@njit(inline="always")
def ep_transducer(CVI: float, f12: float) -> float:
    """E/P transducer: pneumatic control signal CVP in [-0.55, 1] with f12 (§4.6)."""
    Lep = lookup(clip(CVI, -1.0, 1.0), _EP)
    return clip(clip(Lep * (1.0 - 1.0 * clip(f12, -1.0, 1.0)), -1.0, 1.0), -1.0, 1.0)
