"""DABLib's process components (``DABLib/ProcessBlk``) and the fault-vector blocks.

Spec: blocks.md §5.5 (NFSel), §12 (FSel), §15 (ProcAct, ProcBV, ProcTran, Proc_f16,
Proc_f18, Proc_f7).  ProcAct itself is :func:`dablib_fmi.sim.blocks.procact` /
``Engine("ProcAct")``; the functions here are the algebraic blocks around it and the
stateful ProcTran transducer, for building process models (Example IV).
"""

from __future__ import annotations

import math

import numpy as np

from ..model._jit import direct
from ..model.faults import N_FAULTS, bypass_opening_f18, evaporation_f7, supply_drop_f16
from ..model.noise import NOISE_GAIN, draw_normal, mains_sine, seed_state
from ..model.transducer import tranducer
from ..model.valve import bypass_valve

__all__ = ["fsel", "nfsel", "proc_bv", "proc_f7", "proc_f16", "proc_f18", "ProcTran"]

#: Default seed of the ProcTran and Tranducer masks (blocks.md §3.2).
DEFAULT_SEED = 546547567568


def _check_selector(selector: int) -> int:
    if isinstance(selector, bool) or int(selector) != selector or not 0 <= selector <= N_FAULTS:
        raise ValueError(f"fault selector must be 1..19 or 0 (NO FAULT), got {selector!r}")
    return int(selector)


def _vector(f) -> np.ndarray:
    fa = np.asarray(f, dtype=np.float64)
    if fa.shape != (N_FAULTS,):
        raise ValueError(f"fault vector f must have 19 elements f1..f19, got shape {fa.shape}")
    return fa


def fsel(value: float, selector: int) -> np.ndarray:
    """FSel: the 19-vector with ``value`` at fault ``selector`` (0 = NO FAULT -> zeros) (§12)."""
    out = np.zeros(N_FAULTS)
    s = _check_selector(selector)
    if s:
        out[s - 1] = value
    return out


def nfsel(f, selector: int) -> float:
    """NFSel: element ``selector`` (1..19) of the fault vector, 0 for NO FAULT (§5.5)."""
    s = _check_selector(selector)
    return float(_vector(f)[s - 1]) if s else 0.0


def proc_f16(Pz: float, f) -> float:
    """Proc_f16: supply pressure after the f16 drop, Pzf = Pz*(1 - clamp(f16, 0, 1)) [Pa]."""
    return supply_drop_f16(float(Pz), nfsel(f, 16))


def proc_f18(f) -> float:
    """Proc_f18: relative bypass closing Xb = 1 - clamp(f18, 0, 1) (1 = closed)."""
    return bypass_opening_f18(nfsel(f, 18))


def proc_f7(T1: float, f) -> float:
    """Proc_f7: medium temperature after the f7 evaporation block [degC] (§5.1)."""
    return evaporation_f7(float(T1), nfsel(f, 7))


def proc_bv(Xb: float, P1: float, P2: float, T1: float) -> float:
    """ProcBV (= ByVal): bypass flow Fv3 [m^3/h] for closing Xb, P1, P2 [Pa], T1 [degC]."""
    return bypass_valve(float(Xb), float(P1), float(P2), float(T1))


class ProcTran:
    """ProcTran: a Tranducer whose sensor fault is element ``fault`` of the fault vector.

    Parameters
    ----------
    scale : float
        ScFact, the span in physical units (output 1 = ``scale``), > 0.
    seed : int
        Noise seed (blocks.md §3.2; reduced modulo 2**32).
    enabled : bool
        Disturbances on (50 Hz sine + band-limited white noise, Ts = 0.0025 s).
    fault : int
        Fault selector 1..19, 0 = NO FAULT.

    Call :meth:`measure` once per 0.0025 s sample, in time order, with the sample time t
    [s]: a new white-noise value is drawn per call, as the Simulink block draws per sample.
    """

    #: (draw_normal, mains_sine, tranducer) as :func:`dablib_fmi.model._jit.direct` callables,
    #: resolved at the first instance (a sample calls them from Python)
    _kernels: tuple | None = None

    def __init__(self, scale: float = 1.0, seed: int = DEFAULT_SEED, enabled: bool = True,
                 fault: int = 0) -> None:
        s = float(scale)
        if not (math.isfinite(s) and s > 0.0):
            raise ValueError(f"scale (ScFact) must be a finite number > 0, got {scale!r}")
        self.inv_scale = 1.0 / s
        self.fault = _check_selector(fault)
        self.enabled = bool(enabled)
        self._state = seed_state(seed)
        if ProcTran._kernels is None:
            ProcTran._kernels = (direct(draw_normal), direct(mains_sine), direct(tranducer))

    def measure(self, t: float, x: float, f=None) -> float:
        """Measurement in [0, 1] of the physical value ``x`` at time ``t`` [s]."""
        return self.sample(t, x, nfsel(f, self.fault) if f is not None else 0.0)

    def sample(self, t: float, x: float, fs: float) -> float:
        """:meth:`measure` with the selected fault value ``fs`` = NFSel(f, fault) given: a
        host that holds f over several samples selects it once."""
        draw, sine, tran = self._kernels
        if not self.enabled:
            return tran(float(x), self.inv_scale, fs, False, 0.0, 0.0)
        z, self._state = draw(self._state)
        return tran(float(x), self.inv_scale, fs, True, sine(float(t)), z * NOISE_GAIN)

    def sample_sine(self, sine: float, x: float, fs: float) -> float:
        """:meth:`sample` with the 50 Hz disturbance at the sample time given, ``sine`` =
        ``mains_sine(t)`` (unused if disabled): a host that samples several transducers at
        one time computes it once (:func:`dablib_fmi.sim.example4.run_example4`)."""
        if not self.enabled:
            return self._kernels[2](float(x), self.inv_scale, fs, False, 0.0, 0.0)
        z, self._state = self._kernels[0](self._state)
        return self._kernels[2](float(x), self.inv_scale, fs, True, sine, z * NOISE_GAIN)
