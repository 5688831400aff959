"""Pneumatic diaphragm servo-motor: travel bounds, dead band, chamber, forces.

Spec: core-actuator.md §4.2 (travel bound f1/f2/f3, dead band f4/f8), §4.7 (f10 area),
§4.10 (chamber, leaks f9/f10, supply), §4.12 (forces, spring f11), §4.13 (Pz', Ps', f14).
"""

from __future__ import annotations

import math

from ._jit import njit
from .blockmath import clip, sgn

__all__ = [
    "STROKE",
    "INV_STROKE",
    "P_ATM",
    "V0",
    "M0",
    "X_LO",
    "X_HI",
    "travel_bound",
    "dead_band",
    "diaphragm_area",
    "chamber_mass_rate",
    "chamber_pressure_rate",
    "net_force",
    "supply_measurement",
    "chamber_measurement",
]

#: Rated stroke of the rod [m] ('Scalling factor 1=0.0381m') and its reciprocal gain
#: (core-actuator.md §3.1, §6.8 rule 3).  The one home of this number.
STROKE = 0.0381
INV_STROKE = 1.0 / STROKE
#: Atmospheric pressure [Pa] and chamber dead volume [m^3].
P_ATM = 101325.0
V0 = 0.0055
#: Initial air mass [kg] = ((1/287)/293)*0.0055*101325 (§3.1, order of §6.8 rule 4).
M0 = 1.0 / 287.0 / 293.0 * 0.0055 * 101325.0
#: Limits of the position integrator x [m] (§3.1).
X_LO = -0.05 * STROKE
X_HI = 1.25 * STROKE
#: Limits of the chamber pressure p [Pa] and air mass m [kg] integrators.
P_HI = 700000.0
M_HI = 0.1


@njit
def travel_bound(f1: float, f2: float, f3: float) -> float:
    """Upper travel bound Hb [m] after f2, f1, f3 (§4.2)."""
    Ha = clip(STROKE * (1.0 - 0.2 * clip(f2, -1.0, 1.0)), 0.0, STROKE)
    Hc = clip(Ha * (1.0 - clip(f1, 0.0, 1.0)), 0.0, STROKE)
    Hb = Hc * (1.0 + 0.1 * clip(f3, -1.0, 1.0))
    return Hb if Hb > 0.0 else 0.0


@njit
def dead_band(f4: float, f8: float, X_mem: float) -> float:
    """Total backlash width Dbf [m] on the rod with f4, f8; X_mem [m] the held position (§4.2)."""
    Db = clip(STROKE * (0.01 + clip(f4, -1.0, 1.0)), 0.0, STROKE)
    Xr = INV_STROKE * X_mem
    return clip(Db * (1.0 + 0.5 * clip(f8, 0.0, 1.0) * (1.0 - Xr)), 0.0, STROKE)


@njit
def diaphragm_area(f10: float) -> float:
    """Effective diaphragm area Aef [m^2] with f10 (§4.7)."""
    return 0.0290 * (1.0 - 1.0 * clip(f10, 0.0, 1.0))


@njit
def chamber_mass_rate(Pz: float, CVP: float, Ps_mem: float, f9: float, f10: float) -> float:
    """Chamber air-mass rate dm/dt [kg/s] with the leaks f9, f10 (§4.10)."""
    Psrc = Pz if (CVP > 0.0) & (Pz >= 120000.0) else 0.0
    dps = Psrc - Ps_mem
    mdot_in = sgn(dps) * math.sqrt(abs(dps)) * (abs(CVP) * 2.5e-6)
    mdot_lk = (0.1 * clip(f9, 0.0, 1.0) + 0.1 * clip(f10, 0.0, 1.0)) * 2e-6 * math.sqrt(
        abs(Ps_mem)
    )
    return mdot_in - mdot_lk


@njit
def chamber_pressure_rate(
    p: float, m: float, mdot: float, Aef: float, X: float, v_out: float
) -> float:
    """Chamber pressure rate dp/dt [Pa/s] for the mass rate ``mdot`` (§4.10, §6.8 rule 4)."""
    V = V0 + Aef * X
    return p * (mdot / m * V - Aef * v_out) * 1.0 / V


@njit
def net_force(
    Ps: float, Aef: float, Fvc: float, X_mem: float, v: float, f11: float, lb: float, hb: float
) -> float:
    """Net force on the rod [N] after the travel-bound logic (§4.12)."""
    Fs = 60892.0 * (X_mem + 0.009525) * (1.0 - 1.0 * clip(f11, 0.0, 1.0))
    Fd = 2.0 * 9.81 + Ps * Aef - Fvc - Fs - 1500.0 * v
    cn = 1.0 if Fd <= 0.0 else 0.0
    return Fd * (1.0 - cn * lb) * (1.0 - (1.0 - cn) * hb)


@njit
def supply_measurement(Pz: float) -> float:
    """Pz' = clip(Pz*(1/1e6), 0, 1) (§4.13)."""
    return clip(Pz * (1.0 / 1000000.0), 0.0, 1.0)


@njit
def chamber_measurement(Ps: float, f14: float) -> float:
    """Ps' with the f14 pressure-sensor fault (§4.13)."""
    return clip(
        clip(Ps * (1.0 / 1000000.0), 0.0, 1.0) * (1.0 - 1.0 * clip(f14, -1.0, 1.0)), 0.0, 1.0
    )
