"""Fault generation and the external fault-entry blocks.

Spec: blocks.md §5 (f7, f16, f17, f18 blocks, NFSel), §11 (FGen), §12 (FSel).
The faults acting inside CoreAct are in the component modules (positioner, servomotor, valve).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..parsers import (
    parse_direction,
    parse_fault,
    parse_strength,
    parse_time,
)
from ._jit import njit
from .blockmath import clip

__all__ = [
    "N_FAULTS",
    "F1", "F2", "F3", "F4", "F5", "F6", "F7", "F8", "F9", "F10",
    "F11", "F12", "F13", "F14", "F15", "F16", "F17", "F18", "F19",
    "FAULT_NAMES", "PROCACT_DISCARDS", "PROCACT_FAULTS",
    "NEVER", "NEVER_TEXT", "NEVER_KERNEL", "NEVER_FMU", "end_to_kernel", "end_to_fmu",
    "end_to_json", "end_from_json",
    "FaultSchedule",
    "fgen",
    "evaporation_f7",
    "supply_drop_f16",
    "pressure_change_f17",
    "bypass_opening_f18",
]

N_FAULTS = 19
#: Index of fault fi in a fault vector ``f``/``fv`` (0-based: ``fv[F13]`` is f13).
(F1, F2, F3, F4, F5, F6, F7, F8, F9, F10,
 F11, F12, F13, F14, F15, F16, F17, F18, F19) = range(N_FAULTS)
#: Fault names of the DABLib fault selector (blocks.md §0), index i-1 for fault fi.
FAULT_NAMES = (
    "Valve clogging",
    "Valve plug or valve seat sedimentation",
    "Valve plug or valve seat erosion",
    "Increased of valve or bushing friction",
    "External leakage",
    "Internal leakage",
    "Medium evaporation or critical flow",
    "Twisted servo-motor's piston rod",
    "Servo-motor's housing or terminals tightness",
    "Servo-motor's diaphragm perforation",
    "Servo-motor's spring fault",
    "Electro-pneumatic transducer fault",
    "Rod displacement sensor fault",
    "Pressure sensor fault",
    "Positioner feedback fault",
    "Positioner supply pressure drop",
    "Unexpected pressure change across the valve",
    "Fully or partly opened bypass valves",
    "Flow rate sensor fault",
)
#: The faults ProcAct discards from its fault vector (blocks.md §15.1): in a process model
#: they act outside the actuator (Proc_f7, Proc_f16, Proc_f18, ProcTran's f19; no process
#: block has f17).  The one home of this fact: the Engine refuses them as ProcAct's scheduled
#: fault, the kernel's ProcAct branch leaves them out, the Example IV SSP wires the others.
PROCACT_DISCARDS = (7, 16, 17, 18, 19)
#: The faults ProcAct takes (CoreAct's fault inputs f1-f6, f8-f15; blocks.md §7, §15.1).
PROCACT_FAULTS = tuple(i for i in range(1, N_FAULTS + 1) if i not in PROCACT_DISCARDS)
#: FGen's slope for an abrupt fault (FDT = 0): the mask literal 1e26 (blocks.md §11).
_ABRUPT_SLOPE = 99999999999999999999999999.0

# "Never": a fault end time To that never comes.  One meaning, four encodings, converted
# only here (docs/model-notes.md, "Never"):
#: in the Python API (FaultSchedule.end) and the scenario files (the words NEVER_TEXT): inf;
NEVER = math.inf
#: the words a scenario file may write for never (any case, blanks around them).
NEVER_TEXT = ("inf", "never")
#: in the kernel: DABLib's mask value (blocks.md §11, "To = 10^26 if To = inf"); every To at
#: or above it is never (the kernel's time never gets there);
NEVER_KERNEL = 1e26
#: in the FMUs: the default of the parameter fault_end (interface.md §2; an FMI Real start
#: value cannot be infinite), any value >= NEVER_KERNEL means never;
NEVER_FMU = 1e30
#: in JSON (manifests, answer keys, records; JSON has no infinity): null (:func:`end_to_json`).


def end_to_kernel(end: float) -> float:
    """The kernel's To [s] of a fault end time ``end`` [s]: :data:`NEVER_KERNEL` for never."""
    return NEVER_KERNEL if math.isinf(end) or end >= NEVER_KERNEL else float(end)


def end_to_fmu(end: float) -> float:
    """The FMU parameter ``fault_end`` [s] of ``end`` [s]: :data:`NEVER_FMU` for inf."""
    return NEVER_FMU if math.isinf(end) else float(end)


def end_to_json(end: float) -> float | None:
    """``end`` [s] as JSON writes it: None (null) for never."""
    return None if math.isinf(end) else float(end)


def end_from_json(value: float | None) -> float:
    """An end time [s] read from JSON: null (None) is never, :data:`NEVER`."""
    return NEVER if value is None else value


@dataclass(frozen=True)
class FaultSchedule:
    """One scheduled fault: FGen (From, To, MFS, FDT, FSD) routed by FSel (blocks.md §11, §12).

    Parameters
    ----------
    fault : int or str
        Fault number 1..19 (or ``"f3"``); 0 or ``"none"`` means no scheduled fault (FSel
        "NO FAULT").
    strength : float
        Maximum fault strength MFS, 0..1 [1].
    start : float
        Fault start time From [s], >= 0.
    end : float
        Fault end time To [s] (the fault vanishes abruptly); ``inf`` = never.  It must be after
        ``start`` when a fault is scheduled (ValueError otherwise).
    development_time : float
        Fault development time FDT [s]; 0 = abrupt, > 0 = linear rise (incipient).
    direction : int
        Fault direction FSD, the integer +1 or -1 (``True`` is refused).

    All fields are checked by :mod:`dablib_fmi.parsers` (numpy scalars accepted, bool
    refused) and stored as int / float.
    """

    fault: int = 0
    strength: float = 0.0
    start: float = 0.0
    end: float = NEVER
    development_time: float = 0.0
    direction: int = 1

    def __post_init__(self) -> None:
        # the shared parsers (dablib_fmi.parsers) check and normalise every field: numpy
        # scalars become int/float, bool and out-of-range values are refused by name
        norm = {
            "fault": parse_fault(self.fault),
            "strength": parse_strength(self.strength),
            "start": parse_time(self.start, "fault_start"),
            "end": parse_time(self.end, "fault_end", allow_inf=True),
            "development_time": parse_time(self.development_time, "fault_development_time"),
            "direction": parse_direction(self.direction),
        }
        eff_end = end_to_kernel(norm["end"])  # FGen's To, as end_time gives it
        if norm["fault"] != 0 and norm["start"] >= NEVER_KERNEL:
            raise ValueError(f"fault_start must be < 1e26 s (FGen's 'never'), got "
                             f"{norm['start']:g} s for fault f{norm['fault']}")
        if norm["fault"] != 0 and not eff_end > norm["start"]:
            # FGen would never switch the fault on (blocks.md §11: y = 0 unless From <= t < To)
            raise ValueError(f"fault_end ({norm['end']:g} s) must be after fault_start "
                             f"({norm['start']:g} s) for fault f{norm['fault']}; a fault that "
                             "ends before it starts never acts (use fault = 0 for no fault)")
        for key, value in norm.items():
            object.__setattr__(self, key, value)

    @property
    def slope(self) -> float:
        """FGen ramp slope FDS = MFS/FDT [1/s], 1e26 for an abrupt fault."""
        if self.development_time != 0.0:
            return float(self.strength) / float(self.development_time)
        return _ABRUPT_SLOPE

    @property
    def end_time(self) -> float:
        """FGen To [s] as the kernel takes it (:func:`end_to_kernel`: inf becomes 1e26, as
        the mask does)."""
        return end_to_kernel(self.end)

    def params(self) -> tuple[int, float, float, float, float, float]:
        """(index 0..18 or -1, From, To, MFS, FDS, FSD) for the compiled kernel."""
        return (int(self.fault) - 1, float(self.start), self.end_time, float(self.strength),
                self.slope, float(self.direction))

    def record(self) -> dict:
        """The schedule as a JSON-able dict (``end`` = None for never); :meth:`from_record`
        reads it back."""
        return {"fault": int(self.fault), "strength": float(self.strength),
                "start": float(self.start),
                "end": end_to_json(self.end),
                "development_time": float(self.development_time),
                "direction": int(self.direction)}

    @classmethod
    def from_record(cls, d: dict) -> FaultSchedule:
        """The schedule of a :meth:`record` dict (``end`` None = never)."""
        return cls(d["fault"], d["strength"], d["start"], end_from_json(d["end"]),
                   d["development_time"], d["direction"])

    def value(self, t: float) -> float:
        """Signed fault value y(t) [1] of FGen (blocks.md §11)."""
        _, t_from, t_to, mfs, fds, fsd = self.params()
        return fgen(t, t_from, t_to, mfs, fds, fsd)


@njit
def fgen(t: float, t_from: float, t_to: float, mfs: float, fds: float, fsd: float) -> float:
    """FGen time law y = FSD*clamp(FDS*(t - From), 0, MFS)*[t < To] (blocks.md §11)."""
    r = fds * (t - t_from) + 0.0 if t >= t_from else 0.0
    on = 1.0 if t < t_to else 0.0
    return clip(r, 0.0, mfs) * on * fsd


@njit
def evaporation_f7(T: float, f7: float) -> float:
    """Medium evaporation f7: Tf [degC] from T [degC] (blocks.md §5.1)."""
    phi = clip(f7, 0.0, 1.0)
    return clip(clip(T, 0.0, 200.0) + 200.0 * (1.0 if phi > 0.0 else 0.0) + 1.0 * phi * 100.0,
                0.0, 300.0)


@njit
def supply_drop_f16(Pz: float, f16: float) -> float:
    """Positioner supply pressure drop f16: Pzf [Pa] (blocks.md §5.2)."""
    return Pz * (1.0 - 1.0 * clip(f16, 0.0, 1.0))


@njit
def pressure_change_f17(P1: float, P2: float, f17: float) -> tuple[float, float]:
    """Unexpected pressure change f17 and the 0..4 MPa limit: (P1f, P2f) [Pa] (blocks.md §5.4)."""
    phi = clip(f17, -1.0, 1.0)
    g = 1.0 if phi > 0.0 else 0.0
    a = abs(phi)
    return (clip(P1 * (1.0 - (1.0 - g) * a), 0.0, 4000000.0),
            clip(P2 * (1.0 - g * a), 0.0, 4000000.0))


@njit
def bypass_opening_f18(f18: float) -> float:
    """Bypass valve f18: relative closing Xb = 1 - clamp(f18, 0, 1) (blocks.md §5.3)."""
    return 1.0 - 1.0 * clip(f18, 0.0, 1.0)
