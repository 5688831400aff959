"""PICalc: the DAMADICS performance-index calculator of DABLib v1.22.

Re-implementation of the Simulink block ``PICalc`` (with its helpers ``Det or Iso``,
``Treshold2``, ``-1 Correction``, ``0 Proof Division with -1 correction`` and
``0, t-t1>0, t2 or 0`` of ``DABLibUtil``) as specified in
``spec/performance-indexes.md`` (below: *PI-spec*).

The twelve indexes, in PICalc's output-port order (PI-spec §2, Manual Table 35):

========  ====  ==========================================================
index     unit  meaning
========  ====  ==========================================================
t_dt      s     detection time (PI-spec §4.1)
t_drt     s     detection recovery time (§4.2)
r_fd      1     false detection rate (§4.3)
r_td      1     true detection rate (§4.4)
fs_d      1     fault detection sensitivity factor (§4.5), *signed*
t_it      s     isolation time (§4.6)
t_irt     s     isolation recovery time (§4.7)
r_fi      1     false isolation rate (§4.8)
r_ti      1     true isolation rate (§4.9)
r_mi      1     mismatch isolation rate (§4.10)
fs_i      1     fault isolation sensitivity factor (§4.11), *signed*
dacc      1     diagnosis accuracy (§4.12); ``+inf`` when nothing is indicated
========  ====  ==========================================================

−1 is the sentinel "not (yet) determined / impossible" (PI-spec §1, Manual Table 35 note 1).

Normative algorithm
-------------------
This module implements the *per-sample* ("sampled", **S**) algorithm of PI-spec §3, which is
the standard of dablib-fmi (spec/README.md, "Decisions"). It reproduces the PICalc block exactly
for decisions that are constant between samples, i.e. for the output of any discrete-time FDI
algorithm. The rectangle weight of sample ``k`` in every integral is ``t[k+1] − t[k]`` (``h`` on
a uniform grid, PI-spec §3.4 step 6; the non-uniform generalisation is the proposal of §8-Q11).

Simulink emulation (not implemented, documented for comparison)
----------------------------------------------------------------
The Manual's figures were produced by an ode4 run with *continuous-time* test signals
(PI-spec §3.8, **F**): the integrals then see RK4 stage values, so a decision switching between
grid points contributes fractions of ``h``. Where that gives different numbers (PI-spec §6):

=================  ==========  ===========  ==============================
value              S (here)    F (ode4)     Manual display
=================  ==========  ===========  ==============================
Ex. I  r_fd        0.198       0.199333     0.1989 (zone still open at 100 s)
Ex. I  r_td        0.697395    0.698397     0.6984
Ex. I  r_ti        0.0981964   0.0978624    0.09786 (Example V, Fig. 33)
Ex. I  r_mi        0.198198    0.199533     0.1993 (Example V, Fig. 33)
Ex. II case 3 r_td 0.799599    0.799265     0.7993
Ex. III r_td       0.801603    0.801269     –
=================  ==========  ===========  ==============================

All times, fs_d, fs_i and dacc agree between S and F on these examples; with decisions held
constant between samples (e.g. Example IV, 1 s DGen data) S and F are identical.

Conventions chosen for the open questions of PI-spec §8
-------------------------------------------------------
* Q1: a fault already present at the first benchmark-zone sample gives ``t_from = t_on``
  (PI-spec §3.2 convention, edge case E5).
* Q4: the 0.5 s gate on true detection/isolation time is reproduced faithfully.
* Q5/Q6: PICalc semantics (measured ``t_from``; PICalc's denominators), not the BDef formulas.
* Q7: ``fs_d``/``fs_i`` are the signed fault strength as delivered.
* Q8: ``dacc`` is instantaneous, ``+inf`` when nothing is indicated, final = last sample.
* Q11: non-uniform sampling uses the forward rectangle weight ``t[k+1] − t[k]``.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Literal, ParamSpec

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.faults import N_FAULTS
from ..sim.scenarios import MODES, T_ON, scenario, valid_modes

__all__ = [
    "FAILURE_MODES",
    "INDEX_NAMES",
    "PICalcTrace",
    "PerformanceIndexes",
    "benchmark_zone",
    "compute_indexes",
    "picalc_trace",
]

#: Output names in PICalc's port order (PI-spec §2).
INDEX_NAMES: tuple[str, ...] = (
    "t_dt", "t_drt", "r_fd", "r_td", "fs_d",
    "t_it", "t_irt", "r_fi", "r_ti", "r_mi", "fs_i",
    "dacc",
)  # fmt: skip

#: Failure modes, in the order of PICalc's mask popup (indices 1..4, PI-spec §2).
FAILURE_MODES: tuple[str, ...] = MODES

Benchmark = Literal["I", "II", "III", "Other"]
FailureMode = Literal["abrupt-small", "abrupt-medium", "abrupt-large", "incipient"]

CID_MAX = 20.0  # Manual Table 34: CID in 0..20 (PI-spec §1.1)
_THRESHOLD = 0.5  # Treshold2 blocks, relational operator ">=" (PI-spec §3.1)
_GATE = 0.5  # Treshold2 on t_dt / t_it before the true-rate integrators (§3.4 step 6, §8-Q4)
_UNKNOWN = -1.0  # sentinel (PI-spec §1)
_P = ParamSpec("_P")  # the parameters of picalc_trace, shared with compute_indexes



# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PerformanceIndexes:
    """The twelve PICalc indexes (PI-spec §2 and §4), in output-port order.

    Every field is a float; −1 means "not determined" (PI-spec §1).

    Attributes
    ----------
    t_dt : float
        Detection time, s: time of the latest leading edge of ``DD ≥ 0.5`` inside the
        benchmark zone while the fault is present, minus the measured ``t_from`` (§4.1).
    t_drt : float
        Detection recovery time, s: latest falling edge of DD inside the benchmark zone minus
        ``t_to``; −1 while ``t_to`` is unknown or ``t_dt < 0`` (§4.2).
    r_fd : float
        False detection rate, 1: DD-high time in the fault-free part of the benchmark zone
        divided by the fault-free benchmark-zone time; −1 without detection or if the
        denominator is 0 (§4.3).
    r_td : float
        True detection rate, 1: DD-high time during the fault, counted once ``t_dt ≥ 0.5``,
        divided by the time the fault has been present (§4.4).
    fs_d : float
        Fault detection sensitivity factor, 1: fault strength at the edge that set ``t_dt``;
        signed (negative for f12, f14, f19) (§4.5).
    t_it : float
        Isolation time, s: as ``t_dt`` with PID; not conditioned on detection (§4.6).
    t_irt : float
        Isolation recovery time, s: as ``t_drt`` with PID, falling edges counted only after
        the first detection; −1 unless ``t_it ≥ 0`` (§4.7).
    r_fi : float
        False isolation rate, 1: as ``r_fd`` with PID, evaluated only once ``t_dt ≥ 0``;
        −1 unless ``t_it ≥ 0`` (§4.8).
    r_ti : float
        True isolation rate, 1: as ``r_td`` with PID and the gate ``t_it ≥ 0.5``; evaluated only
        once ``t_dt ≥ 0``; −1 unless ``t_it ≥ 0`` (§4.9).
    r_mi : float
        Mismatch isolation rate, 1: ``∫ CID dt / (t − t_on)`` over the benchmark zone;
        −1 unless ``t_it ≥ 0`` (§4.10). Range 0..20.
    fs_i : float
        Fault isolation sensitivity factor, 1: fault strength at the edge that set ``t_it``;
        signed (§4.11).
    dacc : float
        Diagnosis accuracy, 1: ``1 / (#{i: f_i ≥ 0.5} + [FFID ≥ 0.5])`` at the sample, no zone
        logic; ``+inf`` when nothing is indicated (§4.12).
    """

    t_dt: float
    t_drt: float
    r_fd: float
    r_td: float
    fs_d: float
    t_it: float
    t_irt: float
    r_fi: float
    r_ti: float
    r_mi: float
    fs_i: float
    dacc: float

    def as_dict(self) -> dict[str, float]:
        """Return the indexes as ``{name: value}`` in PICalc's output-port order."""
        return asdict(self)


@dataclass(frozen=True)
class PICalcTrace:
    """Running (on-line) values of PICalc at every sample (PI-spec §2, §3.7).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s.
    values : ndarray, shape (n, 12)
        Running value of each index after sample ``k``, columns in :data:`INDEX_NAMES` order
        (units as in :class:`PerformanceIndexes`).
    t_from : ndarray, shape (n,)
        Running measured fault start time, s (−1 until measured; PI-spec §3.2).
    t_to : ndarray, shape (n,)
        Running measured fault end time, s (−1 until measured; PI-spec §3.2).
    t_on : float
        Start of the benchmark zone used, s.
    t_hor : float
        End of the benchmark zone used (time horizon), s.
    """

    t: NDArray[np.float64]
    values: NDArray[np.float64]
    t_from: NDArray[np.float64]
    t_to: NDArray[np.float64]
    t_on: float
    t_hor: float

    def series(self, name: str) -> NDArray[np.float64]:
        """Running values of one index (see :data:`INDEX_NAMES`)."""
        if name not in INDEX_NAMES:
            raise ValueError(f"name must be one of {INDEX_NAMES}; got {name!r}")
        return self.values[:, INDEX_NAMES.index(name)]

    def at(self, k: int) -> PerformanceIndexes:
        """The twelve running values after sample ``k`` (an integer sample index)."""
        return PerformanceIndexes(*(float(v) for v in self.values[k]))

    @property
    def final(self) -> PerformanceIndexes:
        """The reported benchmark result (PI-spec §3.7).

        The values at the last sample. The benchmark-zone-gated parts are frozen after the last
        sample with ``t < t_hor``, so for the eleven zone-gated indexes this equals their value
        at that sample (or at the end of the data if it ends before ``t_hor``); ``dacc`` is the
        instantaneous value at the last sample.
        """
        return self.at(len(self.t) - 1)


# --------------------------------------------------------------------------------------------
# Parameters (PI-spec §2, §5.3)
# --------------------------------------------------------------------------------------------


def _check_fault(fault: int | None) -> None:
    valid = fault is None or (
        isinstance(fault, (int, np.integer))
        and not isinstance(fault, bool)
        and 1 <= fault <= N_FAULTS
    )
    if not valid:
        raise ValueError(
            f"fault must be an integer 1..19 (f1..f19) or None (NO FAULT); got {fault!r}"
        )


def _check_mode(mode: str) -> None:
    if mode not in FAILURE_MODES:
        raise ValueError(f"mode must be one of {FAILURE_MODES}; got {mode!r}")


def _check_time_param(value: float | None, name: str) -> float:
    if value is None:
        raise ValueError(f"{name} is required for benchmark='Other' (a time >= 0 s)")
    try:
        v = math.nan if isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"{name} must be a finite time >= 0 s; got {value!r}")
    return v


def benchmark_zone(
    benchmark: Benchmark = "Other",
    fault: int | None = None,
    mode: FailureMode = "abrupt-small",
    t_on: float | None = None,
    t_hor: float | None = None,
) -> tuple[float, float]:
    """Return the benchmark zone ``(t_on, t_hor)`` as PICalc's mask sets it (PI-spec §5.3).

    Parameters
    ----------
    benchmark : {"I", "II", "III", "Other"}
        PICalc's "Benchmark" parameter (case-insensitive). ``"II"`` and ``"III"`` are refused,
        as in PICalc ("not done yet"); use ``"Other"`` with explicit zone limits for them.
    fault : int or None
        "Fault selector": fault number 1..19, or ``None`` for NO FAULT. Used only with
        ``benchmark="I"``, validated always.
    mode : {"abrupt-small", "abrupt-medium", "abrupt-large", "incipient"}
        "Failure mode". Used only with ``benchmark="I"``, validated always.
    t_on : float, optional
        "Start of Benchmark Zone", s (≥ 0). Required with ``"Other"``; must be omitted with
        ``"I"`` (Step I fixes it to 300 s).
    t_hor : float, optional
        "End of Benchmark Zone" (time horizon), s (> ``t_on``). Required with ``"Other"``; must
        be omitted with ``"I"`` (Step I: 1500 / 2400 / 5100 / 85500 s by scenario).

    Returns
    -------
    (t_on, t_hor) : tuple of float
        Zone limits in s.

    Raises
    ------
    ValueError
        For an unknown benchmark, fault or mode, a Step I fault/mode combination without a
        benchmark scenario (Manual Table 29), or missing / out-of-range zone limits. (PICalc
        itself stops the simulation with a warning, PI-spec §2.)
    """
    _check_fault(fault)
    _check_mode(mode)
    names = {"i": "I", "ii": "II", "iii": "III", "other": "Other"}
    key = names.get(benchmark.lower()) if isinstance(benchmark, str) else None
    if key is None:
        raise ValueError(f"benchmark must be one of 'I', 'II', 'III', 'Other'; got {benchmark!r}")
    if key in ("II", "III"):
        raise ValueError(
            f"benchmark={benchmark!r} is refused by PICalc (Steps II/III 'not done yet'); "
            "allowed: 'I' or 'Other' (with explicit t_on and t_hor)"
        )
    if key == "Other":
        on = _check_time_param(t_on, "t_on")
        hor = _check_time_param(t_hor, "t_hor")
        if not hor > on:
            raise ValueError(f"t_hor must be greater than t_on ({on} s); got {hor} s")
        return on, hor

    # Step I
    if t_on is not None or t_hor is not None:
        raise ValueError(
            "t_on and t_hor are fixed by the scenario for benchmark='I'; pass them only with "
            "benchmark='Other'"
        )
    # the scenario table is DGen's (dablib_fmi.sim.scenarios); PICalc's NO FAULT zone has
    # the abrupt horizon only (PI-spec §5.3)
    name = "NO FAULT" if fault is None else f"f{fault}"
    allowed = valid_modes(0 if fault is None else int(fault))
    if fault is None:
        allowed = tuple(m for m in allowed if m != "incipient")
    if mode not in allowed:
        none = "" if any(m != "incipient" for m in allowed) else \
            f"; {name} has no abrupt Step I scenario"
        raise ValueError(f"mode={mode!r} is not a Step I scenario for {name}{none}; allowed: "
                         + ", ".join(repr(m) for m in allowed))
    return T_ON, scenario(0 if fault is None else int(fault), mode).horizon


# --------------------------------------------------------------------------------------------
# Input validation
# --------------------------------------------------------------------------------------------


def _as_signal(name: str, x: ArrayLike, n: int, lo: float, hi: float, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array (one value per sample); got shape {a.shape}")
    if a.shape[0] != n:
        raise ValueError(f"{name} must have the same length as t ({n}); got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must not contain NaN or infinite values")
    if a.size and (a.min() < lo or a.max() > hi):
        raise ValueError(
            f"{name} ({what}) must lie in [{lo:g}, {hi:g}]; got values in "
            f"[{a.min():g}, {a.max():g}]"
        )
    return a


def _validate(*signals: ArrayLike) -> tuple[np.ndarray, ...]:
    """Check PICalc's inputs ``t, fs, DD, PID, CID, FFID, f`` (PI-spec §2; ranges and units as
    in :func:`picalc_trace`) and return them as float64 arrays, in that order."""
    t, fs, DD, PID, CID, FFID, f = signals
    tt = np.asarray(t, dtype=np.float64)
    if tt.ndim != 1 or tt.shape[0] < 1:
        raise ValueError(f"t must be a non-empty 1-D array of sample times in s; got {tt.shape}")
    if not np.all(np.isfinite(tt)):
        raise ValueError("t must not contain NaN or infinite values")
    if tt[0] < 0.0:
        raise ValueError(f"t must be >= 0 s (-1 is PICalc's 'unknown' sentinel); got {tt[0]:g}")
    if np.any(np.diff(tt) <= 0.0):
        raise ValueError("t must be strictly increasing")
    n = tt.shape[0]
    fs_a = _as_signal("fs", fs, n, -1.0, 1.0, "signed fault strength")
    dd_a = _as_signal("DD", DD, n, 0.0, 1.0, "detection decision")
    pid_a = _as_signal("PID", PID, n, 0.0, 1.0, "primary isolation decision")
    cid_a = _as_signal("CID", CID, n, 0.0, CID_MAX, "number of complementary diagnoses")
    ffid_a = _as_signal("FFID", FFID, n, 0.0, 1.0, "fault-free isolation decision")
    f_a = np.asarray(f, dtype=np.float64)
    if f_a.shape != (n, N_FAULTS):
        raise ValueError(f"f must have shape (len(t), 19) = ({n}, 19); got {f_a.shape}")
    if not np.all(np.isfinite(f_a)):
        raise ValueError("f must not contain NaN or infinite values")
    if f_a.min() < -1.0 or f_a.max() > 1.0:
        raise ValueError(
            f"f (fault indications) must lie in [-1, 1]; got values in "
            f"[{f_a.min():g}, {f_a.max():g}]"
        )
    return tt, fs_a, dd_a, pid_a, cid_a, ffid_a, f_a


# --------------------------------------------------------------------------------------------
# Helpers of DABLibUtil (PI-spec §3.2, §3.3)
# --------------------------------------------------------------------------------------------


def _known(time: float) -> bool:
    """A time is known when it is not the −1 sentinel (helpers test ``≥ −0.5``, §3.3)."""
    return time >= -0.5


def _elapsed(t2: float, t1: float, t: float) -> float:
    """Helper ``0, t-t1>0, t2 or 0`` (PI-spec §3.3), all in s."""
    if not _known(t1):
        return 0.0
    end = t2 if _known(t2) else t
    return max(end - t1, 0.0)


def _sdiv(num: float, den: float) -> float:
    """Helper ``0 Proof Division with -1 correction`` (PI-spec §3.3)."""
    return num / den if den > 0.0 else _UNKNOWN


def _known_when_passed(limit: float, t: float) -> float:
    """Helper ``-1 Correction`` (PI-spec §3.2): ``limit`` once ``limit ≤ t``, else −1."""
    return limit if limit <= t else _UNKNOWN


@dataclass
class _DetOrIso:
    """State of one ``Det or Iso`` instance (PI-spec §3.4); times in s, rates in 1."""

    T: float = _UNKNOWN  # t_dt / t_it
    S: float = _UNKNOWN  # fs_d / fs_i
    R: float = _UNKNOWN  # t_drt / t_irt
    RT: float = _UNKNOWN  # r_td / r_ti
    RF: float = _UNKNOWN  # r_fd / r_fi
    I_T: float = 0.0  # ∫ X·BZF·[T ≥ 0.5] dt over samples j < k
    I_F: float = 0.0  # ∫ X·BZFF dt over samples j < k
    x_prev: bool | None = field(default=None)

    def step(
        self,
        x: bool,
        enable: bool,
        bzf: bool,
        t_k: float,
        fs_k: float,
        t_from: float,
        t_to: float,
        t_on_out: float,
        t_hor_out: float,
    ) -> tuple[float, float, float, float, float]:
        """Steps 1–5 of PI-spec §3.4; returns ``(t_x, t_xrt, r_fx, r_tx, fs_x)``."""
        # 1. edges, tracked on every sample; none at the first sample (§1.3)
        rise = self.x_prev is False and x
        fall = self.x_prev is True and not x
        self.x_prev = x
        # 2. detection / isolation time and sensitivity (enabled by BZF, rising trigger)
        if bzf and rise:
            if _known(t_from):
                self.T, self.S = t_k - t_from, fs_k
            else:
                self.T, self.S = _UNKNOWN, _UNKNOWN
        if enable:
            # 3. recovery time (falling trigger)
            if fall:
                self.R = t_k - t_to if _known(t_to) else _UNKNOWN
            # 4. rates
            c = _elapsed(t_to, t_from, t_k)
            d = _elapsed(t_hor_out, t_to, t_k) + _elapsed(t_from, t_on_out, t_k)
            self.RT = _sdiv(self.I_T, c)
            self.RF = _sdiv(self.I_F, d)
        # 5. output switches on T
        if self.T >= 0.0:
            return self.T, self.R, self.RF, self.RT, self.S
        return self.T, _UNKNOWN, _UNKNOWN, _UNKNOWN, _UNKNOWN

    def integrate(self, x: bool, bzf: bool, bzff: bool, weight: float) -> None:
        """Step 6 of PI-spec §3.4: advance the integrals with sample ``k`` (weight in s)."""
        if bzf and x and self.T >= _GATE:
            self.I_T += weight
        if bzff and x:
            self.I_F += weight


# --------------------------------------------------------------------------------------------
# Public functions
# --------------------------------------------------------------------------------------------


def picalc_trace(
    t: ArrayLike,
    fs: ArrayLike,
    DD: ArrayLike,
    PID: ArrayLike,
    CID: ArrayLike,
    FFID: ArrayLike,
    f: ArrayLike,
    *,
    benchmark: Benchmark = "Other",
    fault: int | None = None,
    mode: FailureMode = "abrupt-small",
    t_on: float | None = None,
    t_hor: float | None = None,
) -> PICalcTrace:
    """Run PICalc sample by sample and return all running values (PI-spec §3).

    The inputs are PICalc's six input ports (PI-spec §2, Manual Table 34) sampled at ``t``;
    the keyword arguments are the mask parameters (PI-spec §2, §5.3).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s: finite, ≥ 0, strictly increasing. Build a uniform grid from the
        integer sample number (``k * h``), not by repeated addition (PI-spec conventions).
    fs : array_like, shape (n,)
        Fault strength of the simulated fault, 1, in [−1, 1] (signed as DGen delivers it).
        "Fault present" is ``fs != 0`` (exact comparison, §3.1).
    DD : array_like, shape (n,)
        Detection decision, 1, in [0, 1]; binarised as ``DD ≥ 0.5`` (§3.1).
    PID : array_like, shape (n,)
        Primary isolation decision, 1, in [0, 1]; binarised as ``PID ≥ 0.5``.
    CID : array_like, shape (n,)
        Complementary isolation decision, 1: number of complementary diagnoses pointed out,
        in [0, 20]; used as is, without threshold.
    FFID : array_like, shape (n,)
        Fault-free isolation decision, 1, in [0, 1]; binarised ``FFID ≥ 0.5``; used only in
        dacc.
    f : array_like, shape (n, 19)
        Fault indications f1..f19 of the FDI algorithm, 1, each in [−1, 1]; binarised
        element-wise ``f_i ≥ 0.5`` (negative indications are not counted); used only in dacc.
    benchmark : {"I", "II", "III", "Other"}, default "Other"
        Benchmark step; see :func:`benchmark_zone` ("II", "III" raise).
    fault : int or None, default None
        Fault selector 1..19, or ``None`` for NO FAULT (Step I only; validated always).
    mode : {"abrupt-small", "abrupt-medium", "abrupt-large", "incipient"}
        Failure mode, default "abrupt-small" (Step I only; validated always).
    t_on : float, optional
        Start of the benchmark zone, s (≥ 0); required with ``benchmark="Other"``.
    t_hor : float, optional
        End of the benchmark zone (time horizon), s (> ``t_on``); required with "Other".

    Returns
    -------
    PICalcTrace
        Running values of the twelve indexes and of the measured ``t_from``/``t_to``.

    Raises
    ------
    ValueError
        For arrays of unequal length or wrong shape, non-increasing or negative time, NaN or
        infinite values, values outside the ranges above, and invalid parameters (see
        :func:`benchmark_zone`).

    Notes
    -----
    Order of evaluation within a sample (PI-spec §3.6): zones and measured fault times (§3.2)
    → detection instance of ``Det or Iso`` (enable BZ) → isolation enable ``BZ ∧ t_dt ≥ 0``
    → isolation instance → r_mi → dacc → integrals (sample ``k`` enters the integrals used
    from sample ``k + 1`` on, with weight ``t[k+1] − t[k]``).
    """
    on, hor = benchmark_zone(benchmark, fault, mode, t_on, t_hor)
    tt, fs_a, dd_a, pid_a, cid_a, ffid_a, f_a = _validate(t, fs, DD, PID, CID, FFID, f)
    n = tt.shape[0]

    # §3.1 binarisation (CID raw); §3.5 dacc has no zone logic: vectorised.
    x_d = (dd_a >= _THRESHOLD).tolist()
    x_i = (pid_a >= _THRESHOLD).tolist()
    count = np.count_nonzero(f_a >= _THRESHOLD, axis=1) + (ffid_a >= _THRESHOLD)
    with np.errstate(divide="ignore"):
        dacc = 1.0 / count.astype(np.float64)  # +inf where nothing is indicated (§4.12)
    weights = np.append(np.diff(tt), 0.0).tolist()
    t_list, fs_list, cid_list = tt.tolist(), fs_a.tolist(), cid_a.tolist()

    values = np.empty((n, len(INDEX_NAMES)), dtype=np.float64)
    values[:, 11] = dacc
    t_from_run = np.empty(n, dtype=np.float64)
    t_to_run = np.empty(n, dtype=np.float64)

    det, iso = _DetOrIso(), _DetOrIso()
    t_from = t_to = _UNKNOWN
    fp_prev: bool | None = None
    rm, i_c = _UNKNOWN, 0.0

    for k in range(n):
        t_k, fs_k = t_list[k], fs_list[k]
        # §3.2 zones
        bz = t_k >= on and not t_k >= hor
        fp = fs_k != 0.0
        bzf, bzff = bz and fp, bz and not fp
        # t_from: one-shot rising-edge capture of FP inside BZ, the previous value taken as 0 at
        # the first BZ sample (§3.2, §8-Q1). As BZ is one interval, this is the first BZF sample.
        if bzf and not _known(t_from):
            t_from = t_k
        # t_to: falling edge of FP tracked on every sample, captured inside BZ; last one wins.
        if bz and fp_prev is True and not fp:
            t_to = t_k
        fp_prev = fp
        t_on_out = _known_when_passed(on, t_k)
        t_hor_out = _known_when_passed(hor, t_k)

        # §3.5 detection instance, then isolation enabled by BZ ∧ t_dt ≥ 0
        zone = (t_from, t_to, t_on_out, t_hor_out)
        values[k, 0:5] = det.step(x_d[k], bz, bzf, t_k, fs_k, *zone)
        iso_enable = bz and det.T >= 0.0
        t_it, t_irt, r_fi, r_ti, fs_i = iso.step(x_i[k], iso_enable, bzf, t_k, fs_k, *zone)
        values[k, 5:9] = (t_it, t_irt, r_fi, r_ti)
        values[k, 10] = fs_i

        # §3.5 mismatch rate (enabled by BZ; integral inside the enabled subsystem)
        w = weights[k]
        if bz:
            rm = _sdiv(i_c, _elapsed(t_hor_out, t_on_out, t_k))
            i_c += w * cid_list[k]
        values[k, 9] = rm if t_it >= 0.0 else _UNKNOWN

        # §3.4 step 6: integrators
        det.integrate(x_d[k], bzf, bzff, w)
        iso.integrate(x_i[k], bzf, bzff, w)

        t_from_run[k], t_to_run[k] = t_from, t_to

    for a in (tt, values, t_from_run, t_to_run):
        a.setflags(write=False)
    return PICalcTrace(t=tt, values=values, t_from=t_from_run, t_to=t_to_run, t_on=on, t_hor=hor)


def _parameters_of(
    trace: Callable[_P, PICalcTrace],
) -> Callable[[Callable[..., PerformanceIndexes]], Callable[_P, PerformanceIndexes]]:
    """Give the decorated function the parameter list of ``trace`` (one list serves both).

    Type checkers see ``trace``'s parameters; ``inspect.signature`` and ``help`` show them
    with the decorated function's return annotation. The decorated function takes
    ``*args, **kwargs`` and passes them on to ``trace`` unchanged, which checks them.
    """

    def give(g: Callable[..., PerformanceIndexes]) -> Callable[_P, PerformanceIndexes]:
        own = inspect.signature(g).return_annotation
        g.__signature__ = inspect.signature(trace).replace(  # type: ignore[attr-defined]
            return_annotation=own
        )
        return g

    return give


@_parameters_of(picalc_trace)
def compute_indexes(*args: Any, **kwargs: Any) -> PerformanceIndexes:
    """Compute the twelve DAMADICS performance indexes as PICalc reports them.

    Equivalent to ``picalc_trace(...).final``: the values of the last sample with
    ``t < t_hor`` (held afterwards), or of the last sample if the data ends earlier; ``dacc``
    at the last sample (PI-spec §3.7).

    Parameters
    ----------
    t, fs, DD, PID, CID, FFID, f, *, benchmark, fault, mode, t_on, t_hor
        Exactly those of :func:`picalc_trace` (same order, units, ranges and defaults; the
        mask parameters keyword-only): sample times in s, the six PICalc input signals in 1,
        the benchmark step and the zone bounds ``t_on``/``t_hor`` in s (PI-spec §2, §5.3).

    Returns
    -------
    PerformanceIndexes
        The final values of the twelve indexes.

    Raises
    ------
    ValueError
        As :func:`picalc_trace`.

    Examples
    --------
    Edge case E2 of PI-spec §6.6 (fault at 5 s, detection at 6 s, 1 s sampling):

    >>> import numpy as np
    >>> k = np.arange(21)
    >>> fs = np.where(k >= 5, 0.5, 0.0); dd = (k >= 6).astype(float); z = np.zeros(21)
    >>> r = compute_indexes(k * 1.0, fs, dd, z, z, np.ones(21), np.zeros((21, 19)),
    ...                     t_on=0.0, t_hor=20.0)
    >>> r.t_dt, round(r.r_td, 6)
    (1.0, 0.928571)
    """
    return picalc_trace(*args, **kwargs).final


def example_v_signals() -> dict[str, np.ndarray]:
    """The exemplary FDI decision signals of DABLib's Example V (examples.md §5, spec §6.2).

    Sampled at 0.1 s over 0..100 s (1001 samples): ``t`` [s], the fault strength ``fs``
    (0 up to 25 s, a ramp to 1 at 50 s, 1 up to 75 s, then 0), ``DD``, ``PID``, ``CID``,
    ``FFID`` [1] and the isolation vector ``f`` (1001 x 19) [1].  Abrupt pulses are 1 for
    From < t < To, as FGen with FDT = 0 gives them.
    """
    k = np.arange(1001)

    def pulse(a: float, b: float) -> np.ndarray:
        return ((10 * a < k) & (k < 10 * b)).astype(float)

    fs = np.select([k <= 250, k < 500, k < 750], [0.0, (k - 250) / 250, 1.0], 0.0)
    dd = pulse(35, 45) + pulse(50, 80) + pulse(90, 95)
    pid = pulse(45, 50)
    dgn1, dgn3 = pulse(25, 35), pulse(30, 40)
    cid = dgn1 + dgn3
    ffid = ((pid == 0) & (cid == 0)).astype(float)
    f = np.column_stack([ffid] * 3 + [dgn1] * 4 + [pid] * 7 + [dgn3] * 5)
    return {"t": k * 0.1, "fs": fs, "DD": dd, "PID": pid, "CID": cid, "FFID": ffid, "f": f}
