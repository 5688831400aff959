"""Control valve (DN50 equal-percentage, fail-open) and bypass valve; water properties.

Spec: core-actuator.md §4.8 (control valve, faults f2, f3, f6), §4.9 (f5), blocks.md §6
(ByVal).  Floating-point order as in core-actuator.md §6.8.
"""

from __future__ import annotations

import math

import numpy as np

from . import fdlibm
from ._jit import njit
from .blockmath import clip, lookup, memo_hit, memo_store, table
from .servomotor import INV_STROKE

__all__ = [
    "LN10", "vapour_pressure", "water_density", "valve_travel", "recovery_coefficient",
    "flow_coefficient", "valve_opening", "effective_inlet", "valve_inlet", "plug_force",
    "valve_flow_rate", "valve_flow", "control_valve", "bypass_flow", "bypass_valve",
]

#: ln(10) with fdlibm's log, as the vapour-pressure block forms it (§6.8 rule 1); the literal
#: is fdlibm.log(10.0) (tests/test_components.py checks it), kept literal to keep imports fast.
LN10 = 2.302585092994046
#: exp(5) = fdlibm.exp(5.0): the denominator of the equal-percentage characteristic.
_EXP5 = 148.4131591025766
#: Plug force (u1-u2)*pi*D*D/4e6 with D = 50 mm, left to right as the Fcn block writes it (§4.8).
_PI = math.pi

# Recovery coefficient Km over 100*X (§4.8 'Km').
_KM = table([0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 99.0, 100.0],
            [1.00, 0.95, 0.90, 0.85, 0.785, 0.725, 0.67, 0.61, 0.555, 0.5, 0.45, 0.40])
# Critical pressure ratio rc over P1e [Pa] (0..3000 psi breakpoints).
_RC = table([0.0, 1723763.0, 3447527.0, 6895055.0, 13790111.0, 17237639.0, 20685166.0],
            [0.94, 0.87, 0.84, 0.79, 0.75, 0.725, 0.685])
# Water compressibility C [1/Pa] over temperature [degC].
_COMPRESSIBILITY = table([0.0, 10.0, 20.0, 50.0, 110.0],
                        [5.26e-10, 5.02e-10, 4.81e-10, 4.69e-10, 4.42e-10])
# ByVal tables over 100*Xb (blocks.md §6).
_BV_X = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]
_BV_KM = table(_BV_X, [0.45, 0.5, 0.555, 0.61, 0.67, 0.725, 0.785, 0.85, 0.90, 0.95, 1.00])
_BV_KVR = table(_BV_X, [1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0])


@njit
def vapour_pressure(T1: float) -> float:
    """Water vapour pressure pv [Pa] at T1 [degC]: exp(ln10*(-2141/(T1+273.15) + 10.7167))."""
    return fdlibm.exp(LN10 * (-2141.0 / (T1 + 273.15) + 10.7167))


@njit
def density_coefficients(T1: float) -> tuple[float, float]:
    """rho(T) [kg/m^3] and compressibility C(T) [1/Pa] at T1 [degC] (§4.8 'specific gravity')."""
    Tc = clip(T1, 0.0, 110.0)
    d = Tc - 4.0
    if Tc >= 30.0:
        rhoT = 1000.0 - d * d / 466700.0 * (Tc + 273.0) * 1000.0 * (350.0 - Tc) / (
            (Tc + 67.0) * (365.0 - Tc)
        )
    else:
        rhoT = 1000.0 - d * d / 503570.0 * (Tc + 283.0) * 1000.0 / (Tc + 67.2)
    return rhoT, lookup(Tc, _COMPRESSIBILITY)


@njit
def water_density(T1: float, P: float) -> float:
    """Water density rho [kg/m^3] = rho(T)/(1 - C(T)*P) at T1 [degC], pressure P [Pa] (§4.8)."""
    rhoT, C = density_coefficients(T1)
    return rhoT / (1.0 - C * P)


#: Slots of the memo array of :func:`valve_flow` (exact-argument caches of exp()).
CACHE_SIZE = 12
_C_T1, _C_PV, _C_XE, _C_KEQ, _C_RHOT, _C_COMP = 0, 1, 2, 3, 4, 5
# valve_opening: keys X, f2, f3, f6 at 6..9 (compared bit for bit) -> Kv, Km
_C_KX, _C_KV, _C_KM = 6, 10, 11


@njit(_nrt=False, forceinline=True)
def cached_vapour_pressure(T1: float, cache) -> float:
    """:func:`vapour_pressure` memoised on the exact value of T1 (same bits, fewer exp calls)."""
    if T1 != cache[_C_T1]:
        cache[_C_T1] = T1
        cache[_C_PV] = vapour_pressure(T1)
        cache[_C_RHOT], cache[_C_COMP] = density_coefficients(T1)
    return cache[_C_PV]


@njit
def valve_travel(X: float, f2: float, f3: float) -> tuple[float, float, float, float]:
    """Relative valve travel Xb [1] after f2, f3 at rod position X [m], and the clipped fault
    strengths f2c, f3c and the upper part Xl2 = clip(Xb, 0.975, 1) [1] (§4.8)."""
    Xv = X * INV_STROKE
    f2c = clip(f2, 0.0, 1.0)
    f3c = clip(f3, 0.0, 1.0)
    Xa = clip(Xv + 0.20 * f2c, 0.0, 1.0)
    Xb = clip(Xa - 0.10 * f3c, 0.0, 1.0)
    return Xb, f2c, f3c, clip(clip(Xb, 0.0, 1.0), 0.975, 1.0)


@njit
def recovery_coefficient(Xb: float) -> float:
    """Recovery coefficient Km [1] at the relative travel Xb [1] (§4.8 'Km')."""
    return lookup(100.0 * Xb, _KM)


@njit
def flow_coefficient(Keq: float, Xl2: float, f2c: float, f3c: float, f6: float) -> float:
    """Flow coefficient Kv [m^3/h] of the equal-percentage value ``Keq`` [1] with f2, f3, f6
    (clipped f2c, f3c; f6 clipped here) and Xl2 of :func:`valve_travel` (§4.8)."""
    # Kvr0 = Keq - above*(Xl2-0.975)*(Keq/(1-0.975)); below 0.975 (above = 0) the product is
    # +0 for the finite Keq > 0, so Kvr0 is Keq exactly and the division is skipped
    Kvr0 = Keq
    if Xl2 > 0.975:
        Kvr0 = Keq - 1.0 * (Xl2 - 0.975) * (Keq / (1.0 - 0.975))
    K1 = clip(Kvr0 * (1.0 - 0.20 * f2c), 0.0, 1.0)
    K2 = clip(K1 * (1.0 + 0.10 * f3c), 0.0, 1.0)
    Kvrf = K2 + 0.10 * clip(f6, 0.0, 1.0)
    return 120.0 * Kvrf


@njit(_nrt=False)
def valve_opening(X: float, f2: float, f3: float, f6: float, cache) -> tuple[float, float]:
    """Flow coefficient Kv [m^3/h] and recovery coefficient Km [1] at rod position X [m] (§4.8).

    f2, f3, f6 are the fault strengths (clipped here).  Memoised in ``cache`` on the exact
    bits of its arguments (and exp() on its exact argument), which changes no bit.
    """
    keys = (X, f2, f3, f6)
    if memo_hit(cache, _C_KX, keys):
        return cache[_C_KV], cache[_C_KM]
    Xb, f2c, f3c, Xl2 = valve_travel(X, f2, f3)
    Xe = clip(clip(Xb, 0.0, 1.0), 0.0, 0.975)
    if Xe != cache[_C_XE]:
        cache[_C_XE] = Xe
        cache[_C_KEQ] = fdlibm.exp(5.0 * (1.0 - Xe)) / _EXP5
    Kv = flow_coefficient(cache[_C_KEQ], Xl2, f2c, f3c, f6)
    Km = recovery_coefficient(Xb)
    memo_store(cache, _C_KX, keys)
    cache[_C_KV] = Kv
    cache[_C_KM] = Km
    return Kv, Km


@njit
def effective_inlet(P1: float, pv: float) -> float:
    """Effective inlet pressure P1e = max(P1, pv) [Pa] for the vapour pressure pv [Pa] (§4.8)."""
    return P1 if P1 >= pv else pv


@njit(_nrt=False)
def valve_inlet(P1: float, T1: float, cache) -> tuple[float, float]:
    """Effective inlet pressure P1e = max(P1, pv) [Pa] and vapour pressure pv [Pa] (§4.8)."""
    pv = cached_vapour_pressure(T1, cache)
    return effective_inlet(P1, pv), pv


@njit
def plug_force(P1e: float, P2: float, Km: float) -> float:
    """Plug force Fvc [N] = (P1e - pvc)*pi*D*D/4e6 with pvc = P1e - (P1e-P2)/Km (§4.8)."""
    dp = P1e - P2
    pvc = P1e - dp / Km
    return (P1e - pvc) * _PI * 50.0 * 50.0 / 4000000.0


@njit(_nrt=False)
def valve_flow_rate(
    P1e: float, P2: float, pv: float, Kv: float, Km: float, f5: float, cache
) -> float:
    """Flow Fv [t/h] with choked flow and the f5 leakage fault (§4.8, §4.9)."""
    dp = P1e - P2
    rc = lookup(P1e, _RC)
    dpal = Km * (P1e - rc * pv)
    if not dpal > 0.0:
        dpal = 0.0
    rho = cache[_C_RHOT] / (1.0 - cache[_C_COMP] * P1e)
    dpe = dp if dpal > dp else dpal
    Q = Kv * 100.0 * math.sqrt(abs(dpe * 1e-6 / rho))
    Fv0 = Q * (rho * (1.0 / 1000.0))
    return Fv0 * (1.0 - 0.05 * clip(f5, 0.0, 1.0))


@njit
def valve_flow(
    X: float, P1: float, P2: float, T1: float, f2: float, f3: float, f5: float, f6: float, cache
) -> tuple[float, float]:
    """Control valve: plug force Fvc [N] and flow Fv [t/h] (§4.8, §4.9).

    X is the true rod position [m] (0 = fully open); P1, P2 [Pa] absolute; T1 [degC];
    f2, f3, f5, f6 the fault strengths (clipped here).  ``cache`` (CACHE_SIZE NaNs at first)
    memoises exp() and the temperature terms on their exact arguments, which changes no bit
    of the result.  The parts (:func:`valve_opening`, :func:`valve_inlet`,
    :func:`plug_force`, :func:`valve_flow_rate`) let the solver skip the flow where only
    the force is needed.
    """
    Kv, Km = valve_opening(X, f2, f3, f6, cache)
    P1e, pv = valve_inlet(P1, T1, cache)
    return plug_force(P1e, P2, Km), valve_flow_rate(P1e, P2, pv, Kv, Km, f5, cache)


@njit
def control_valve(
    X: float, P1: float, P2: float, T1: float, f2: float, f3: float, f5: float, f6: float
) -> tuple[float, float]:
    """:func:`valve_flow` without a memo: plug force Fvc [N] and flow Fv [t/h]."""
    return valve_flow(X, P1, P2, T1, f2, f3, f5, f6, np.full(CACHE_SIZE, np.nan))


@njit(_nrt=False)
def bypass_flow(Xb: float, P1: float, P2: float, T1: float, cache) -> float:
    """ByVal: bypass flow Fv3 [m^3/h] for relative closing Xb (1 = closed) (blocks.md §6).

    ``cache`` is the memo array shared with :func:`valve_flow` (vapour pressure).
    """
    x = 100.0 * Xb
    Km = lookup(x, _BV_KM)
    Kv = 19.75 * lookup(x, _BV_KVR)
    pv = cached_vapour_pressure(T1, cache)
    rc = lookup(P1, _RC)
    dPc = Km * (P1 - rc * pv)
    if not dPc > 0.0:
        dPc = 0.0
    dP = P1 - P2
    s = 1.0 if dPc > dP else 0.0
    dPeff = s * dP + (1.0 - s) * dPc
    return Kv * 100.0 * math.sqrt(abs(dPeff * 1e-6 / 1000.0))


@njit
def bypass_valve(Xb: float, P1: float, P2: float, T1: float) -> float:
    """ByVal: bypass flow Fv3 [m^3/h] for relative closing Xb (1 = closed) (blocks.md §6)."""
    return bypass_flow(Xb, P1, P2, T1, np.full(CACHE_SIZE, np.nan))
