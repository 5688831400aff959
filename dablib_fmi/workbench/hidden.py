"""Scenario files, CorDGen runs with several faults, Step II hidden-fault data sets.

A scenario file (TOML or JSON) lists scenarios, each a CorDGen run (blocks.md §14) with zero or
more faults, every fault an FGen profile (blocks.md §11): fault number, maximum strength,
start, development time (0 = abrupt), end (default: never) and direction::

    [defaults]                  # optional, applies to every scenario
    t_stop = 3600               # last sample [s]
    t_on = 300                  # end of the set-up zone [s] (default 300, 0 if t_stop <= 300)

    [[scenario]]
    name = "S2-SF-1"            # file name / public id: letters, digits, . _ -
    faults = [
      { fault = "f16", strength = 0.4, start = 1200, development_time = 0, end = 2400 },
      { fault = 18, strength = 1.0, start = 2500, development_time = 600 },
    ]

CorDGen drives one fault at a time (a single fault-selector input), so the faults of a scenario
must follow each other: each fault ends (``end``) before the next one starts.  The run is the
CorDGen engine with the FGen schedule switched between faults on the solver grid at a time when
both profiles are exactly zero, so every segment is bit-identical to a single-fault CorDGen run
with the same state.

``dablib-fmi hidden`` writes the data without the fault column and labels and the answer key
(every fault profile, noise seed and zone) to a separate JSON file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import secrets
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..digest import model_digest
from ..io import (
    check_output_file,
    json_safe,
    load_json_text,
    nonempty_path,
    read_json_document,
    read_regular,
    write_json,
)
from ..lifecycle import check_unlocked, file_lock
from ..model.faults import NEVER, NEVER_TEXT, FaultSchedule, end_from_json
from ..parsers import (
    SEED_MAX,
    check_step,
    parse_direction,
    parse_fault,
    parse_name,
    parse_seed,
    parse_strength,
    parse_t_stop,
    parse_time,
)
from ..sim.blocks import segment_boundary
from ..sim.engine import SOLVERS
from ..sim.scenarios import NEGATIVE
from ..version import __version__
from .manifest import generate, locked_out_dir, preflight
from .plans import GenConfig, RunSpec, run_id_for
from .schemas import ANSWER_KEY_SCHEMA, SCENARIO_FILE_SCHEMA, check

__all__ = ["CustomScenario", "load_scenarios", "parse_scenarios",
           "custom_plan", "generate_hidden", "load_answer_key", "KEY_FORMAT"]

KEY_FORMAT = "dablib-fmi/hidden-answer-key"


@dataclass(frozen=True)
class CustomScenario:
    """A CorDGen scenario: name, last sample t_stop [s], faults in time order, zone [s]."""

    name: str
    t_stop: float
    faults: tuple[FaultSchedule, ...]
    t_on: float
    t_hor: float
    noise_seed: int | None = None
    as_wired: bool = False

    def record(self) -> dict:
        """JSON-able description (end = None for never)."""
        return {"name": self.name, "t_stop": self.t_stop, "t_on": self.t_on,
                "t_hor": self.t_hor, "noise_seed": self.noise_seed, "as_wired": self.as_wired,
                "faults": [f.record() for f in self.faults]}


# --------------------------------------------------------------------------------------------
# Scenario files
# --------------------------------------------------------------------------------------------


def _num(where: str, key: str, v, *, allow_inf: bool = False, minimum: float = 0.0) -> float:
    """A time or number [s] of a scenario file (:func:`dablib_fmi.parsers.parse_time`);
    ``"inf"``/``"never"`` mean infinity where allowed."""
    if isinstance(v, str) and allow_inf and v.strip().lower() in NEVER_TEXT:
        return NEVER
    if isinstance(v, str):  # a file states numbers as numbers; text is a type error here
        raise ValueError(f"{where}: {key} must be a number, got {v!r}")
    return parse_time(v, f"{where}: {key}", minimum=minimum, allow_inf=allow_inf)


def _parse_fault(where: str, d) -> FaultSchedule:
    f = parse_fault(d["fault"], f"{where}: fault")  # structure: SCENARIO_FILE_SCHEMA
    if f == 0:
        raise ValueError(f"{where}: fault must be 1..19 (leave the fault out for none)")
    strength = parse_strength(d["strength"], f"{where}: strength")
    start = _num(where, "start", d["start"])
    fdt = _num(where, "development_time", d.get("development_time", 0.0))
    end = d.get("end")
    end = end_from_json(end) if end is None else _num(where, "end", end, allow_inf=True)
    if end <= start:
        raise ValueError(f"{where}: end ({end:g} s) must be after start ({start:g} s)")
    direction = parse_direction(d.get("direction", -1 if f in NEGATIVE else 1),
                                f"{where}: direction")
    return FaultSchedule(f, strength, start, end, fdt, direction)


def parse_scenarios(obj, source: str = "scenario file", *,
                    step_size: float = 0.0025) -> list[CustomScenario]:
    """Validate a parsed scenario document (dict) and return its scenarios.

    The structure and types are checked against
    :data:`dablib_fmi.workbench.schemas.SCENARIO_FILE_SCHEMA`; the ranges, the solver grid and
    the order of the faults here.
    """
    check(obj, SCENARIO_FILE_SCHEMA, source)
    defaults = obj.get("defaults", {})
    if "scenario" in obj and "scenarios" in obj:
        raise ValueError(f"{source}: has both 'scenario' and 'scenarios' lists; use one "
                         "(TOML [[scenario]] tables, or a JSON \"scenario\" list)")
    items = obj.get("scenario", obj.get("scenarios"))
    if not items:
        raise ValueError(f"{source}: no scenarios; add [[scenario]] tables (JSON: a "
                         "\"scenario\" list)")
    out: list[CustomScenario] = []
    names: set[str] = set()
    for i, raw in enumerate(items):
        where = f"{source}: scenario {i + 1}"
        d = {**defaults, **raw}
        name = parse_name(d.get("name"), f"{where}: name")  # it becomes a file name
        where = f"{source}: scenario {name!r}"
        if name in names:
            raise ValueError(f"{where}: duplicate name")
        names.add(name)
        if "t_stop" not in d:
            raise ValueError(f"{where}: missing t_stop (last sample [s])")
        if isinstance(d["t_stop"], str):
            raise ValueError(f"{where}: t_stop must be a number, got {d['t_stop']!r}")
        t_stop = parse_t_stop(d["t_stop"], f"{where}: t_stop", positive=True)
        check_step(step_size, t_stop, f"{where}: t_stop")
        t_on = _num(where, "t_on", d.get("t_on", 300.0 if t_stop > 300.0 else 0.0))
        t_hor = _num(where, "t_hor", d.get("t_hor", t_stop))
        if not t_hor > t_on:
            raise ValueError(f"{where}: t_hor ({t_hor:g} s) must be greater than t_on "
                             f"({t_on:g} s)")
        seed = d.get("noise_seed")
        if seed is not None:
            if isinstance(seed, str):
                raise ValueError(f"{where}: noise_seed must be an integer, got {seed!r}")
            seed = parse_seed(seed, f"{where}: noise_seed")
        as_wired = d.get("as_wired", False)
        if not isinstance(as_wired, bool):
            raise ValueError(f"{where}: as_wired must be true or false, got {as_wired!r}")
        faults_raw = d.get("faults", [])
        faults = [_parse_fault(f"{where}, fault {j + 1}", fd) for j, fd in enumerate(faults_raw)]
        faults.sort(key=lambda s: s.start)
        for a, b in zip(faults, faults[1:]):
            if math.isinf(a.end) or a.end > b.start:
                until = "never ends" if math.isinf(a.end) else f"ends at {a.end:g} s"
                raise ValueError(
                    f"{where}: faults f{a.fault} (from {a.start:g} s) and f{b.fault} (from "
                    f"{b.start:g} s) overlap: f{a.fault} {until}; CorDGen drives one fault at a "
                    "time, so each fault must end before the next one starts")
            if segment_boundary(a, b, step_size) is None:
                raise ValueError(
                    f"{where}: f{a.fault} ends at {a.end:g} s and f{b.fault} starts at "
                    f"{b.start:g} s with no solver step ({step_size:g} s) between them")
        for s in faults:
            if s.start >= t_stop:
                raise ValueError(f"{where}: f{s.fault} starts at {s.start:g} s, at or after "
                                 f"t_stop = {t_stop:g} s")
        out.append(CustomScenario(name, t_stop, tuple(faults), t_on, t_hor, seed, as_wired))
    return out


def load_scenarios(path: str | os.PathLike, *, step_size: float = 0.0025
                   ) -> list[CustomScenario]:
    """Read and validate a scenario file (``.toml`` or ``.json``)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):
        raise ValueError(f"--scenarios must be a .toml or .json file, got {str(path)!r}")
    text = read_regular(path, "--scenarios")  # a FIFO or a device is refused, not read
    if suffix == ".toml":
        try:
            import tomllib
        except ImportError:  # pragma: no cover - Python 3.10
            try:
                import tomli as tomllib
            except ImportError:
                raise ValueError("reading TOML needs Python >= 3.11 or the tomli package; or "
                                 "write the scenarios as JSON") from None
        try:
            obj = tomllib.loads(text.decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path.name}: not valid TOML: {' '.join(str(exc).split())}"
                             ) from None
        except (ValueError, RecursionError) as exc:  # e.g. an integer of > 4300 digits
            why = ("it holds an integer of more than 4300 digits" if "digits" in str(exc)
                   else f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}")
            raise ValueError(f"{path.name}: not valid TOML ({why})") from None
    else:
        obj = load_json_text(text, path.name, ": not valid JSON")
    return parse_scenarios(obj, path.name, step_size=step_size)


# --------------------------------------------------------------------------------------------
# Plans: custom scenarios (labelled) and hidden sets (unlabelled)
# --------------------------------------------------------------------------------------------


def custom_plan(scenarios: Sequence[CustomScenario], seeds: Sequence[int], *,
                t_stop: float | None = None, labels: bool = True) -> list:
    """Run specs of custom scenarios: each with its own noise_seed, else each seed of ``seeds``."""
    from .plans import check_plan_size

    check_plan_size(len(scenarios), max(1, len(seeds)), "--runs")
    plan = []
    for sc in scenarios:
        ts = t_stop or sc.t_stop
        rec = sc.record()
        for seed in ([sc.noise_seed] if sc.noise_seed is not None else list(seeds)):
            first = sc.faults[0].fault if sc.faults else 0
            definition = json_safe({**rec, "kind": "cordgen", "seed": seed, "t_stop": ts})
            plan.append(RunSpec(
                run_id=run_id_for(sc.name, seed), scenario_id=sc.name, kind="cordgen",
                fault=first, mode="custom", seed=seed, t_stop=ts,
                faults=tuple(rec["faults"]), as_wired=sc.as_wired, labels=labels,
                zone={"benchmark": "Other", "t_on": sc.t_on, "t_hor": sc.t_hor},
                definition=definition))
    return plan


def _key_path(out: Path, key: str | os.PathLike | None) -> Path:
    path = Path(key) if key is not None else out.parent / f"{out.name}-answer-key.json"
    if path.resolve().is_relative_to(out.resolve()):
        raise ValueError(f"--key {str(path)!r} lies inside the data directory; keep the answer "
                         "key apart from the data you hand out")
    if path.suffix.lower() != ".json":
        raise ValueError(f"--key must be a .json file, got {str(path)!r}")
    check_output_file(path, "--key", (".json",))  # its directory takes a new file
    return path


def load_answer_key(path: str | os.PathLike) -> dict:
    """Read an answer key written by :func:`generate_hidden`, checked against
    :data:`dablib_fmi.workbench.schemas.ANSWER_KEY_SCHEMA` (ValueError naming the entry)."""
    key = read_json_document(path, KEY_FORMAT, "answer key")
    what = f"answer key {str(Path(path))!r}"
    check(key, ANSWER_KEY_SCHEMA, what)
    names: set[str] = set()
    for i, entry in enumerate(key["scenarios"]):
        if entry["name"] in names:
            raise ValueError(f"{what}: scenarios[{i}]: name {entry['name']!r} appears twice")
        names.add(entry["name"])
        for j, f in enumerate(entry["faults"]):  # the rules FaultSchedule states (end > start)
            try:
                FaultSchedule.from_record(f)
            except ValueError as exc:
                raise ValueError(f"{what}: scenarios[{i}].faults[{j}]: {exc}") from None
        z = entry["zone"]
        if not z["t_hor"] > z["t_on"]:
            raise ValueError(f"{what}: scenarios[{i}].zone: t_hor ({z['t_hor']:g} s) must be "
                             f"greater than t_on ({z['t_on']:g} s)")
    return key


def key_schedules(entry: dict) -> list[FaultSchedule]:
    """The FaultSchedules of one answer-key scenario entry."""
    return [FaultSchedule.from_record(f) for f in entry["faults"]]


def generate_hidden(scenario_file: str | os.PathLike, out: str | os.PathLike, *,
                    key: str | os.PathLike | None = None, formats: Sequence[str] = ("parquet",),
                    solver: str = "ode4", step_size: float = 0.0025, jobs: int | None = None,
                    scheduler: str | None = None, progress: bool | None = None,
                    command: dict | None = None, batch: bool | None = None):
    """Generate a Step II (hidden-fault) data set and its answer key (``batch``: as
    :func:`~dablib_fmi.workbench.manifest.generate`).

    Data: ``out/data/<name>.parquet`` (or .csv) with t, CV, P1', P2', X', F', T1' only; the
    public ``out/manifest.json`` holds names, t_stop, t_on, file hashes, but no fault and no
    seed.  Answer key (default ``<out>-answer-key.json`` beside ``out``): every scenario's
    faults, noise seed (drawn at random unless given, so the noise cannot be regenerated) and
    zone [s].  Started again with the same file, the set is resumed with the key's seeds.
    Returns the :class:`~dablib_fmi.workbench.manifest.GenerationReport`.
    """
    if solver not in SOLVERS:
        raise ValueError(f"--solver must be one of ode4, ode5, got {solver!r}")
    check_step(step_size, 1.0, "DGen's 1 s sample time")
    out = nonempty_path(out, "--out")
    if key is not None:
        key = nonempty_path(key, "--key")
    check_unlocked(out)  # another writer at work: say so first
    scs = load_scenarios(scenario_file, step_size=step_size)
    key_path = _key_path(out, key)
    cfg = GenConfig(kind="hidden", step="hidden", engine="core", solver=solver,
                    step_size=step_size, formats=tuple(formats), subdir="data")
    # one writer at a time: of the data directory and of the answer key (two sets sharing
    # one --key would otherwise both read "no key yet" and one set's seeds would be lost)
    with file_lock(_key_lock(key_path), "--key", key_path), locked_out_dir(out):
        return _generate_hidden_locked(scs, out, key_path, cfg, solver=solver,
                                       step_size=step_size, jobs=jobs, scheduler=scheduler,
                                       progress=progress, command=command, batch=batch)


def _key_lock(key_path: Path) -> Path:
    """The lock file of an answer key: ``.<key name>.lock`` beside it."""
    return key_path.with_name(f".{key_path.name}.lock")


def _generate_hidden_locked(scs, out: Path, key_path: Path, cfg, *, solver, step_size, jobs,
                            scheduler, progress, command, batch=None):
    old = load_answer_key(key_path) if key_path.exists() else None
    old_seeds = {e["name"]: e["noise_seed"] for e in old["scenarios"]} if old else {}
    entries, plan = [], []
    for sc in scs:
        seed = sc.noise_seed
        if seed is None:
            seed = old_seeds.get(sc.name)
            if seed is None:  # 1 ... 2^31-1: the noise_seed range (interface.md §2.1)
                seed = 1 + secrets.randbelow(SEED_MAX)
        rec = {**sc.record(), "noise_seed": seed}
        secret = hashlib.sha256(json.dumps(json_safe(rec), sort_keys=True).encode()).hexdigest()
        fmt0 = cfg.formats[0]
        entries.append({**rec, "file": f"data/{sc.name}.{fmt0}", "secret_sha256": secret,
                        "zone": {"benchmark": "Other", "t_on": sc.t_on, "t_hor": sc.t_hor}})
        plan.append(RunSpec(
            run_id=sc.name, scenario_id=sc.name, kind="cordgen",
            fault=sc.faults[0].fault if sc.faults else 0, mode="hidden", seed=seed,
            t_stop=sc.t_stop, faults=tuple(rec["faults"]), as_wired=sc.as_wired, labels=False,
            zone={"t_on": sc.t_on},
            definition={"name": sc.name, "t_stop": sc.t_stop, "t_on": sc.t_on,
                        "secret_sha256": secret}))
    key_doc = {"format": KEY_FORMAT, "format_version": 1,
               "package": {"name": "dablib-fmi", "version": __version__,
                           "model_digest": model_digest()},
               "data_dir": str(out.resolve()), "solver": solver, "step_size": step_size,
               "scenarios": entries}
    if old is not None:
        if json_safe(old.get("scenarios")) != json_safe(entries) or old.get(
                "data_dir") != key_doc["data_dir"]:
            raise ValueError(f"answer key {str(key_path)!r} exists and belongs to another "
                             "scenario file or data directory; choose another --key or --out")
    preflight(plan, out, cfg, jobs=jobs, scheduler=scheduler)  # refuse before the key exists
    client = None
    if scheduler is not None and plan:  # no workers, another version: before the key exists
        from .executors import connect_dask

        client = connect_dask(scheduler)
    try:
        if old is None:
            write_json(key_path, key_doc)
    except BaseException:
        if client is not None:
            client.close()
        raise
    report = generate(plan, out, cfg, jobs=jobs, scheduler=scheduler, progress=progress,
                      command=command, batch=batch,
                      extra={"answer_key": "kept apart (not in this directory)"}, client=client)
    report.results["answer_key"] = str(key_path)
    return report
