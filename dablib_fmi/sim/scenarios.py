"""DGen benchmark scenarios: the 44 valid Step I (fault, mode) pairs (blocks.md §13.4, §13.5)."""

from __future__ import annotations

from dataclasses import dataclass

from dablib_fmi.model.faults import FaultSchedule

__all__ = [
    "MODES", "Scenario", "scenario", "valid_modes", "all_scenarios", "parse_fault", "parse_mode",
    "T_FROM", "T_ON", "INCIPIENT_FDT", "NO_ABRUPT", "LARGE_ONLY", "NEGATIVE", "HORIZON_ABRUPT",
    "HORIZON_INCIPIENT",
]

#: Failure modes in DGen's popup order (FType 1..4).
MODES = ("abrupt-small", "abrupt-medium", "abrupt-large", "incipient")
#: Fault start of every DGen scenario [s].
T_FROM = 900.0
#: Start of the Step I benchmark zone t_on [s]: the end of the set-up zone (PI-spec §5.3).
T_ON = 300.0
#: Incipient development times as wired [s] (blocks.md §13.4; differences §16 item 4); the
#: faults with an incipient scenario.
INCIPIENT_FDT = {2: 86400.0, 3: 86400.0, 5: 86400.0, 6: 86400.0, 9: 86400.0, 11: 86400.0,
        18: 86400.0, 4: 3600.0, 17: 3600.0, 13: 900.0}
#: Faults without an abrupt scenario, faults with only the abrupt-large one (blocks.md §13.5).
NO_ABRUPT = frozenset({3, 4, 5, 6, 9})
LARGE_ONLY = frozenset({2, 11, 15, 17})
#: Faults that DGen drives in the negative direction (FSD = -1, blocks.md §13.4).
NEGATIVE = frozenset({12, 14, 19})
#: Benchmark horizons t_hor [s] (blocks.md §13.6).
HORIZON_ABRUPT = 1500.0
HORIZON_INCIPIENT = {900.0: 2400.0, 3600.0: 5100.0, 86400.0: 85500.0}


def parse_fault(value: int | str | None) -> int:
    """Fault number 1..19 from ``3``, ``"3"``, ``"f3"``; 0 from ``None``/``"none"``/``0``."""
    if value is None:
        return 0
    if isinstance(value, str):
        s = value.strip().lower()
        if s in ("none", "no fault", "no-fault", "0", ""):
            return 0
        if s.startswith("f"):
            s = s[1:]
        if not s.isdigit():
            raise ValueError(f"fault must be 1..19, f1..f19 or none, got {value!r}")
        value = int(s)
    if isinstance(value, bool) or int(value) != value or not 0 <= int(value) <= 19:
        raise ValueError(f"fault must be 1..19, f1..f19 or none, got {value!r}")
    return int(value)


def parse_mode(value: int | str) -> str:
    """Mode name from its name or DGen's FType index 1..4."""
    if isinstance(value, str) and value.strip().lower() in MODES:
        return value.strip().lower()
    if not isinstance(value, (bool, str)) and value in (1, 2, 3, 4):
        return MODES[int(value) - 1]
    raise ValueError(f"mode must be one of {', '.join(MODES)} (or 1..4), got {value!r}")


def valid_modes(fault: int) -> tuple[str, ...]:
    """The failure modes DGen accepts for a fault (0 = NO FAULT accepts all four)."""
    if fault == 0:
        return MODES
    modes = []
    if fault not in NO_ABRUPT:
        if fault not in LARGE_ONLY:
            modes += ["abrupt-small", "abrupt-medium"]
        modes.append("abrupt-large")
    if fault in INCIPIENT_FDT:
        modes.append("incipient")
    return tuple(modes)


@dataclass(frozen=True)
class Scenario:
    """A DGen scenario: fault (0 = none), mode, the FGen schedule and the benchmark horizon [s]."""

    fault: int
    mode: str
    schedule: FaultSchedule
    horizon: float

    @property
    def name(self) -> str:
        """Short identifier such as ``f13-incipient`` or ``none-abrupt-small``."""
        return f"{'none' if self.fault == 0 else f'f{self.fault}'}-{self.mode}"


def scenario(fault: int | str | None, mode: int | str) -> Scenario:
    """The DGen scenario of a (fault, mode) pair; invalid pairs raise ``ValueError``.

    FGen parameters per blocks.md §13.4: From 900 s, To inf, MFS 0.25/0.5/0.75 (abrupt,
    FDT 0) or 1 (incipient, FDT 86 400 / 3 600 / 900 s), direction -1 for f12, f14, f19.
    """
    f = parse_fault(fault)
    m = parse_mode(mode)
    allowed = valid_modes(f)
    if m not in allowed:
        raise ValueError(
            f"mode {m!r} is not a benchmark scenario for fault f{f}; allowed modes for f{f}: "
            + ", ".join(allowed)
        )
    if f == 0:
        return Scenario(0, m, FaultSchedule(), HORIZON_ABRUPT)
    direction = -1 if f in NEGATIVE else 1
    if m == "incipient":
        fdt = INCIPIENT_FDT[f]
        sched = FaultSchedule(f, 1.0, T_FROM, development_time=fdt, direction=direction)
        return Scenario(f, m, sched, HORIZON_INCIPIENT[fdt])
    mfs = 0.25 * (MODES.index(m) + 1)
    return Scenario(f, m, FaultSchedule(f, mfs, T_FROM, direction=direction), HORIZON_ABRUPT)


def all_scenarios() -> list[Scenario]:
    """The 44 valid Step I fault scenarios (NO FAULT excluded), in fault then mode order."""
    return [scenario(f, m) for f in range(1, 20) for m in valid_modes(f)]
