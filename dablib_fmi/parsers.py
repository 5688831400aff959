"""The one validation layer: a parser per kind of value, shared by the CLI, the Python API,
the FMUs and the workbench files (interface.md §1, §2, §2.1; issue 12).

Every parser takes the value first and the parameter's name second, ``parse_x(value, name,
...)`` (``"noise_seed"``, ``"--t-stop"``, ``"scenario 'S1': t_stop"``; the one argument order
of this module and of the checks built on it), and returns the value in its canonical Python
type, or raises ``ValueError`` with a message that names the parameter and what it accepts.
Text (the command line, TOML/JSON files) and Python numbers go through the same parser:

* integers: ``int`` and numpy integer scalars, or ASCII decimal text; ``bool`` is refused (it is
  not a number here), and so are floats (a seed or a fault number is never ``2.0``);
* reals: ``int``, ``float`` and numpy integer/float scalars, or ASCII decimal text; ``bool`` is
  refused; NaN and infinities only where a parameter documents them (``fault_end = inf``).

Limits (stated here, documented in docs/validation.md):

* ``noise_seed``: 0 ... 2**31 - 1 (:data:`SEED_MAX`; interface.md §2.1, the range of an FMI 2.0
  Integer).  The per-channel ``seed_*`` take any integer, reduced modulo 2**32 (blocks.md §3.2).
* ``t_stop``: 0 ... :data:`T_STOP_MAX` = 1e6 s (11.6 days; the longest Step I horizon is
  85 500 s), and a whole number of output intervals (1 s for DGen and the workbench), so that the
  last row written is t_stop itself.
* ``step_size``: :data:`STEP_MIN` = 1e-5 s ... 1 s, dividing the output (or communication)
  interval exactly.
* memory of one result: rows x columns x 8 bytes <= :data:`MEMORY_LIMIT` (1 GiB), estimated
  before anything is simulated or written (:func:`check_memory`).
* integers as text: at most :data:`INT_DIGITS_MAX` = 100 digits (Python's own limit of 4300
  digits would give a message naming no parameter).
* names that become file names (scenario names, run ids, :func:`parse_name`): 1 ... 64 (run
  ids: 80) characters of ASCII letters, digits, ``.``, ``_``, ``-``, starting with a letter or
  a digit, matched with ``fullmatch`` (no trailing newline, no ``/``, no ``..``).

:func:`arg` turns a parser into an ``argparse`` type, whose error argparse prints after
``argument NAME:`` and exits with code 2.
"""

from __future__ import annotations

import argparse
import math
import numbers
import re
from collections.abc import Callable
from typing import TypeVar

import numpy as np

__all__ = [
    "SEED_MAX", "T_STOP_MAX", "STEP_MIN", "STEP_MAX", "MEMORY_LIMIT", "MODES",
    "parse_int", "parse_float", "parse_seed", "parse_channel_seed", "parse_fault",
    "parse_mode", "parse_list", "parse_time", "parse_t_stop", "parse_step_size", "check_step",
    "parse_steps", "parse_direction", "parse_strength", "parse_scheduler", "check_memory",
    "parse_name", "NAME_MAX", "RUN_ID_MAX", "INT_DIGITS_MAX",
    "arg", "number", "integer", "seed",
]

T = TypeVar("T")

#: Largest noise_seed (interface.md §2.1): 2**31 - 1, the largest FMI 2.0 Integer.
SEED_MAX = 2**31 - 1
#: Longest stop time [s] accepted anywhere (11.6 days of simulated time).
T_STOP_MAX = 1e6
#: Smallest and largest solver step [s].
STEP_MIN = 1e-5
STEP_MAX = 1.0
#: Largest estimated memory of one simulation result [bytes] (1 GiB).
MEMORY_LIMIT = 1 << 30
#: Most digits of an integer given as text (longer text is refused by name, not by Python).
INT_DIGITS_MAX = 100
#: Longest scenario name and longest run id [characters] (:func:`parse_name`).
NAME_MAX = 64
RUN_ID_MAX = 80
#: Failure modes in DGen's popup order (FType 1..4; blocks.md §13.3).
MODES = ("abrupt-small", "abrupt-medium", "abrupt-large", "incipient")

_INT_TEXT = re.compile(r"[+-]?[0-9]+", re.ASCII)
_REAL_TEXT = re.compile(
    r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|infinity|nan)",
    re.ASCII | re.IGNORECASE)
_NAME_TEXT = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*", re.ASCII)
_FAULT_TEXT = re.compile(r"f?([0-9]{1,2})", re.ASCII)
_SCHEDULER = re.compile(
    r"(?P<proto>tcp|tls|ws|wss|ucx)://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*"
    r"[A-Za-z0-9])?):(?P<port>[0-9]{1,5})", re.ASCII)


def _is_bool(value) -> bool:
    return isinstance(value, (bool, np.bool_))


def _as_int(value) -> int | None:
    """``value`` as an int if it is an integer (Python, numpy, ASCII text), else None."""
    if _is_bool(value):
        return None
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, str) and len(value.strip().lstrip("+-")) <= INT_DIGITS_MAX and \
            _INT_TEXT.fullmatch(value.strip()):
        return int(value.strip())
    return None


def _as_real(value) -> float | None:
    """``value`` as a float if it is a real number (Python, numpy, ASCII text), else None."""
    if _is_bool(value):
        return None
    if isinstance(value, str):
        text = value.strip()
        if len(text) > 4 * INT_DIGITS_MAX:  # no real number needs 400 characters
            return None
        return float(text) if _REAL_TEXT.fullmatch(text) else None
    if isinstance(value, (numbers.Real, np.integer, np.floating)):
        try:
            return float(value)
        except OverflowError:  # an int beyond the float range
            return math.inf if value > 0 else -math.inf
    return None


def _shown(value) -> str:
    """``repr(value)``, shortened to 60 characters (a 5000-digit number stays one line)."""
    try:
        text = repr(value)
    except ValueError:  # an int beyond Python's str limit (4300 digits)
        return "an integer of more than 4300 digits"
    return text if len(text) <= 60 else f"{text[:40]}... ({len(text)} characters)"


def parse_int(value, name: str, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer in [``minimum``, ``maximum``]; ValueError naming ``name`` otherwise (bool
    refused; text of more than :data:`INT_DIGITS_MAX` digits refused)."""
    what = "an integer" + (f" >= {minimum}" if minimum is not None else "") + (
        f" and <= {maximum}" if maximum is not None else "")
    v = _as_int(value)
    if v is None or (minimum is not None and v < minimum) or (
            maximum is not None and v > maximum):
        raise ValueError(f"{name} must be {what}, got {_shown(value)}")
    return v


def parse_name(value, name: str, what: str = "name", maximum: int = NAME_MAX) -> str:
    """A name that becomes a file name (a scenario name, a run id): 1 ... ``maximum``
    characters of ASCII letters, digits, ``.``, ``_``, ``-``, starting with a letter or a digit,
    matched as a whole (``fullmatch``: no trailing newline, no ``/``, no ``..`` component).

    ``name`` says where the value comes from (``"scenario file: scenario 2: name"``).
    """
    if not (isinstance(value, str) and len(value) <= maximum and _NAME_TEXT.fullmatch(value)):
        raise ValueError(f"{name} must be a {what} of 1-{maximum} characters: letters, digits, "
                         f". _ - (starting with a letter or digit), got {_shown(value)}")
    return value


def parse_float(value, name: str) -> float:
    """A real number (NaN and inf pass; range checks are the caller's); bool refused."""
    v = _as_real(value)
    if v is None:
        raise ValueError(f"{name} must be a number, got {_shown(value)}")
    return v


def parse_seed(value, name: str = "noise_seed") -> int:
    """``noise_seed``: an integer 0 ... 2**31 - 1 (interface.md §2.1); 0 = DABLib's seeds."""
    v = _as_int(value)
    if v is None or not 0 <= v <= SEED_MAX:
        raise ValueError(f"{name} must be an integer in 0..{SEED_MAX} (0 ... 2^31-1), "
                         f"got {_shown(value)}")
    return v


def parse_channel_seed(value, name: str) -> int:
    """A per-channel ``seed_*``: any integer; the generator reduces it modulo 2**32
    (blocks.md §3.2, §3.3 step 1)."""
    v = _as_int(value)
    if v is None:
        raise ValueError(f"{name} must be an integer (used modulo 2^32), got {_shown(value)}")
    return v


def parse_fault(value, name: str = "fault") -> int:
    """Fault number 1..19 from ``3``, ``"3"``, ``"f3"``; 0 (NO FAULT) from ``"none"``.

    In the Python API the integer 0 and ``None`` also mean NO FAULT (FSel's "NO FAULT",
    blocks.md §12).  ``"f0"``, ``"0"``, ``""`` and non-ASCII digits are refused.
    """
    msg = f"{name} must be 1..19, f1..f19 or none (0 = none in the Python API), got {_shown(value)}"
    if value is None:
        return 0
    if isinstance(value, str):
        s = value.strip().lower()
        if s == "none":
            return 0
        m = _FAULT_TEXT.fullmatch(s)
        if m is None or not 1 <= int(m.group(1)) <= 19:
            raise ValueError(msg)
        return int(m.group(1))
    v = _as_int(value)
    if v is None or not 0 <= v <= 19:
        raise ValueError(msg)
    return v


def parse_mode(value, name: str = "mode") -> str:
    """Mode name (blocks.md §13.3) from its name or DGen's FType index 1..4 (an integer)."""
    if isinstance(value, str) and value.strip().lower() in MODES:
        return value.strip().lower()
    if not isinstance(value, str):
        v = _as_int(value)
        if v is not None and 1 <= v <= len(MODES):
            return MODES[v - 1]
    raise ValueError(f"{name} must be one of {', '.join(MODES)} (or 1..4), got {_shown(value)}")


def parse_list(value, name: str, item: Callable[[object, str], T]) -> list[T] | None:
    """A comma list (text) or a sequence, each item parsed by ``item(x, name)``.

    ``None`` = not given (the caller's default, e.g. all scenarios) and returns None; an empty
    list, ``""``, ``","`` or an empty item is refused (it never silently means "all").
    """
    if value is None:
        return None
    items = value.split(",") if isinstance(value, str) else list(value)
    if not items or all(isinstance(x, str) and not x.strip() for x in items):
        raise ValueError(f"{name} is empty; give a comma list, or leave {name} out for all")
    if any(isinstance(x, str) and not x.strip() for x in items):
        raise ValueError(f"{name} has an empty item in {_shown(value)}")
    return [item(x.strip() if isinstance(x, str) else x, name) for x in items]


def parse_time(value, name: str, *, minimum: float = 0.0, maximum: float = math.inf,
               allow_inf: bool = False, positive: bool = False) -> float:
    """A time [s]: a real number in [minimum, maximum] (> minimum if ``positive``); NaN
    refused, inf only with ``allow_inf`` (e.g. ``fault_end`` = never)."""
    v = _as_real(value)
    ok = v is not None and not math.isnan(v) and (v > minimum if positive else v >= minimum)
    if ok and math.isinf(v):
        ok = allow_inf
    elif ok:
        ok = v <= maximum
    if not ok:
        lo = f"> {minimum:g}" if positive else f">= {minimum:g}"
        hi = f" and <= {maximum:g}" if math.isfinite(maximum) else ""
        kind = "a number" if allow_inf else "a finite number"
        inf = " (inf allowed)" if allow_inf else ""
        raise ValueError(f"{name} must be {kind} {lo}{hi} s{inf}, got {_shown(value)}")
    return v


def parse_t_stop(value, name: str = "t_stop", *, interval: float = 1.0,
                 positive: bool = False) -> float:
    """Stop time [s]: 0 ... T_STOP_MAX and a whole number of output intervals [s].

    Rows are written at t = 0, interval, 2*interval, ...; a t_stop between two rows (2.5 s
    with 1 s rows) would not be the last row written, so it is refused.
    """
    dt = _as_real(interval)
    if dt is None or not (math.isfinite(dt) and STEP_MIN <= dt <= T_STOP_MAX):
        raise ValueError(f"output_interval must be a finite number in [{STEP_MIN:g}, "
                         f"{T_STOP_MAX:g}] s, got {interval!r}")
    interval = dt
    t = parse_time(value, name, maximum=T_STOP_MAX, positive=positive)
    n = round(t / interval)
    # rounding only (<= 2.2e-10 s); a t_stop below one interval is not rounded to 0
    if abs(n * interval - t) > 1e-9 * max(interval, 1.0) or (n == 0 and t > 0.0):
        lo, hi = math.floor(t / interval) * interval, math.ceil(t / interval) * interval
        raise ValueError(f"{name} = {_shown(value)} s is not a whole number of output intervals "
                         f"({interval:g} s; rows are written at t = 0, {interval:g}, ...); "
                         f"use {lo:g} or {hi:g}")
    return float(n * interval) if interval != 1.0 else float(n)


def parse_step_size(value, name: str = "step_size") -> float:
    """Solver step [s]: a number in [STEP_MIN, STEP_MAX] = [1e-05, 1] s."""
    h = _as_real(value)
    if h is None or not (STEP_MIN <= h <= STEP_MAX):
        raise ValueError(f"{name} must be a number in [{STEP_MIN:g}, {STEP_MAX:g}] s, "
                         f"got {_shown(value)}")
    return h


def check_step(step_size, interval=None, what: str = "output_interval") -> int:
    """Validate the solver step [s]; return interval/step (``interval`` [s] must be a
    whole multiple of it), or 0 without an interval."""
    h = parse_step_size(step_size)
    if interval is None:
        return 0
    dt = _as_real(interval)
    if dt is None or not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"{what} must be a finite number > 0 s, got {interval!r}")
    n = round(dt / h)
    if n < 1 or abs(n * h - dt) > 1e-9 * dt:
        raise ValueError(
            f"{what} = {dt!r} s is not an integer multiple of step_size = {h!r} s; "
            f"choose a step_size that divides it exactly (e.g. 0.0025 s)"
        )
    return n


def parse_steps(value, name: str = "n_steps") -> int:
    """A number of solver steps: an integer >= 0 (a float only if it is whole, 3.0)."""
    v = _as_int(value)
    if v is None and not _is_bool(value) and not isinstance(value, str):
        r = _as_real(value)
        if r is not None and math.isfinite(r) and r == math.floor(r):
            v = int(r)
    if v is None or v < 0:
        raise ValueError(f"{name} must be a whole number of solver steps >= 0, got {_shown(value)}")
    return v


def parse_direction(value, name: str = "fault_direction") -> int:
    """Fault direction FSD (blocks.md §11): the integer +1 or -1 (bool refused)."""
    v = _as_int(value)
    if v not in (1, -1):
        raise ValueError(f"{name} must be +1 or -1, got {_shown(value)}")
    return v


def parse_strength(value, name: str = "fault_strength") -> float:
    """Maximum fault strength MFS (blocks.md §11): a number in [0, 1]."""
    v = _as_real(value)
    if v is None or not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {_shown(value)}")
    return v


def parse_scheduler(value, name: str = "--scheduler") -> tuple[str, str, int]:
    """A Dask scheduler address ``tcp://HOST:PORT`` (also tls, ws, wss, ucx);
    returns (address, host, port).  ``inproc://`` lives inside one process and is refused."""
    text = value.strip() if isinstance(value, str) else None
    if text is not None and text.lower().startswith("inproc://"):
        raise ValueError(f"{name}: {_shown(value)} is an in-process Dask address, which no other "
                         "process can reach; give the scheduler's tcp://HOST:PORT")
    m = _SCHEDULER.fullmatch(text or "")
    if m is None or not 1 <= int(m.group("port")) <= 65535:
        raise ValueError(f"{name} must be a Dask scheduler address such as tcp://HOST:8786 "
                         f"(port 1..65535), got {_shown(value)}")
    return text, m.group("host").strip("[]"), int(m.group("port"))


def check_memory(rows: int, columns: int, name: str = "t_stop") -> None:
    """Refuse a result of ``rows`` x ``columns`` float64 values above :data:`MEMORY_LIMIT`."""
    need = int(rows) * int(columns) * 8
    if need > MEMORY_LIMIT:
        raise ValueError(
            f"{name}: the result would need {need / 2**30:.3g} GiB ({rows} rows x {columns} "
            f"columns x 8 bytes), more than the limit of {MEMORY_LIMIT / 2**30:g} GiB; "
            f"shorten {name} or use a longer output interval")


def arg(parse: Callable[[str], T]) -> Callable[[str], T]:
    """An ``argparse`` type from a parser that raises ValueError (message kept as it is)."""

    def conv(text: str) -> T:
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return conv


def number(name: str) -> Callable[[str], float]:
    """``argparse`` type of the float option ``name`` (e.g. ``--t-on``)."""
    return arg(lambda text: parse_float(text, name))


def integer(name: str, minimum: int | None = None) -> Callable[[str], int]:
    """``argparse`` type of the integer option ``name`` with an optional lower bound."""
    return arg(lambda text: parse_int(text, name, minimum))


def seed(name: str) -> Callable[[str], int]:
    """``argparse`` type of a noise_seed option (``--noise-seed``, ``--first-seed``)."""
    return arg(lambda text: parse_seed(text, name))
