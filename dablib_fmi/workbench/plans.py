"""Run plans of a benchmark data set: what to simulate (Step I scenarios, seeds, horizons).

A plan is a list of :class:`RunSpec`; :class:`GenConfig` holds the settings common to all runs
of a set.  The plan is executed by :mod:`dablib_fmi.workbench.executors` and recorded by
:mod:`dablib_fmi.workbench.manifest`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

from ..parsers import (
    SEED_MAX,
    check_step,
    parse_fault,
    parse_int,
    parse_list,
    parse_mode,
    parse_seed,
    parse_t_stop,
)
from ..sim.scenarios import Scenario, all_scenarios, scenario, valid_modes
from .picalc import benchmark_zone

__all__ = ["RunSpec", "GenConfig", "run_id_for", "seeds_for", "select_scenarios", "check_t_stop",
           "step1_plan", "PLAN_MAX", "check_plan_size"]

#: Most runs in one data set (docs/validation.md): checked before a plan is built, so that
#: ``--runs 2147483647`` is refused at once and not by a MemoryError.  45 Step I runs x 222
#: realisations; the manifest (about 1 KiB a run) stays below 10 MiB.
PLAN_MAX = 10_000


def check_plan_size(scenarios: int, runs: int, name: str = "--runs") -> int:
    """``scenarios`` x ``runs`` runs, refused above :data:`PLAN_MAX` (ValueError naming
    ``name``)."""
    n = int(scenarios) * int(runs)
    if n > PLAN_MAX:
        raise ValueError(f"{name} {runs} x {scenarios} scenario(s) = {n} runs, more than the "
                         f"limit of {PLAN_MAX} runs in one data set; lower {name} or split the "
                         "set (--faults, --first-seed)")
    return n


@dataclass(frozen=True)
class RunSpec:
    """One run to generate.

    ``kind`` is ``"dgen"`` (a Step I scenario: ``fault``, ``mode``) or ``"cordgen"`` (CorDGen
    with the FGen segments ``faults``, each a :class:`~dablib_fmi.model.faults.FaultSchedule` field
    dict).  ``t_stop`` [s] is the last row; ``seed`` the noise_seed.  ``labels`` adds the
    ``f`` column and the label columns.  ``definition`` is what the manifest records about the
    run (and compares on resume); ``zone`` the PICalc benchmark zone used by scoring.
    """

    run_id: str
    scenario_id: str
    kind: str
    fault: int
    mode: str
    seed: int
    t_stop: float
    faults: tuple[dict, ...] = ()
    as_wired: bool = False
    labels: bool = True
    zone: dict = field(default_factory=dict)
    definition: dict = field(default_factory=dict)


@dataclass(frozen=True)
class GenConfig:
    """Settings common to all runs of a data set (compared on resume)."""

    kind: str  # "benchmark" | "hidden"
    step: str  # "1", "custom", "hidden"
    engine: str  # "core" | "fmu"
    solver: str = "ode4"
    step_size: float = 0.0025
    formats: tuple[str, ...] = ("parquet",)
    subdir: str = "runs"
    fmu_path: str | None = None

    def record(self) -> dict:
        """The part of the configuration that must match when a set is resumed."""
        d = asdict(self)
        d.pop("fmu_path")
        d["formats"] = list(self.formats)
        d["sample_interval"] = 1.0
        return d


def run_id_for(scenario_id: str, seed: int) -> str:
    """``f13-incipient`` + seed 0 -> ``f13-incipient_seed0``."""
    return f"{scenario_id}_seed{seed}"


def seeds_for(runs: int, first_seed: int) -> list[int]:
    """The noise seeds of ``runs`` realisations: first_seed, first_seed + 1, ... (distinct),
    every one in the noise_seed range 0 ... 2**31 - 1 (interface.md §2.1)."""
    runs = parse_int(runs, "--runs", 1, PLAN_MAX)
    first_seed = parse_seed(first_seed, "--first-seed")
    if first_seed + runs - 1 > SEED_MAX:
        raise ValueError(f"--first-seed {first_seed} with --runs {runs} reaches seed "
                         f"{first_seed + runs - 1}, beyond the noise_seed range 0..{SEED_MAX} "
                         "(0 ... 2^31-1)")
    return [first_seed + r for r in range(runs)]


def select_scenarios(faults: str | Sequence[str] | None = None,
                     modes: str | Sequence[str] | None = None) -> list[Scenario]:
    """The Step I scenarios with a fault in ``faults`` and a mode in ``modes`` (default: all).

    A named fault none of whose allowed modes is selected is an error naming its modes.
    """
    fault_items = parse_list(faults, "--faults", parse_fault) or []
    mode_items = parse_list(modes, "--modes", parse_mode) or []
    sel_f = []
    for f in fault_items:
        if f == 0:
            raise ValueError("--faults: 'none' is not a Step I scenario; the NO FAULT reference "
                             "run is added automatically (--reference-t-stop, --no-reference)")
        if f not in sel_f:
            sel_f.append(f)
    sel_m = []
    for m in mode_items:
        if m not in sel_m:
            sel_m.append(m)
    for f in sel_f:
        allowed = valid_modes(f)
        if sel_m and not set(allowed) & set(sel_m):
            raise ValueError(
                f"no Step I scenario for f{f} with mode {', '.join(sel_m)}; allowed modes for "
                f"f{f}: {', '.join(allowed)}")
    out = [sc for sc in all_scenarios()
           if (not sel_f or sc.fault in sel_f) and (not sel_m or sc.mode in sel_m)]
    if not out:
        raise ValueError(f"no Step I scenario has a mode in {', '.join(sel_m)}")
    return out


def check_t_stop(value: float, name: str, step_size: float) -> float:
    """A run's last row [s]: whole seconds in (0, 1e6] (:func:`dablib_fmi.parsers.parse_t_stop`)
    on the solver grid of ``step_size`` [s]."""
    t = parse_t_stop(value, name, positive=True)
    check_step(step_size, t, name)
    return t


def step1_plan(faults=None, modes=None, *, runs: int = 1, first_seed: int = 0,
               t_stop: float | None = None, reference: bool = True,
               reference_t_stop: float | None = None,
               step_size: float = 0.0025) -> list[RunSpec]:
    """Runs of the Step I set: the selected scenarios (blocks.md §13.5) over their horizons
    (or ``t_stop`` [s]) times ``runs`` noise seeds, plus the NO FAULT reference run
    (``none-abrupt-small``, default 1 500 s or ``t_stop``)."""
    scs = select_scenarios(faults, modes)
    check_plan_size(len(scs) + bool(reference), parse_int(runs, "--runs", 1, PLAN_MAX))
    seeds = seeds_for(runs, first_seed)
    if t_stop is not None:
        t_stop = check_t_stop(t_stop, "--t-stop", step_size)
    plan = []
    if reference:
        ref = scenario(0, "abrupt-small")
        rt = reference_t_stop if reference_t_stop is not None else (t_stop or ref.horizon)
        rt = check_t_stop(rt, "--reference-t-stop", step_size)
        scs_ref = [(ref, rt)]
    else:
        scs_ref = []
    for sc, ts in [(sc, t_stop or sc.horizon) for sc in scs] + scs_ref:
        t_on, t_hor = benchmark_zone("I", sc.fault or None, sc.mode)
        for seed in seeds:
            sched = sc.schedule
            definition = {
                "kind": "dgen", "scenario_id": sc.name, "fault": sc.fault, "mode": sc.mode,
                "seed": seed, "t_stop": ts, "horizon": sc.horizon,
                "fault_schedule": sched.record() if sc.fault else None,
            }
            plan.append(RunSpec(
                run_id=run_id_for(sc.name, seed), scenario_id=sc.name, kind="dgen",
                fault=sc.fault, mode=sc.mode, seed=seed, t_stop=ts,
                zone={"benchmark": "I", "t_on": t_on, "t_hor": t_hor},
                definition=definition))
    return plan
