"""Scoring FDI decisions with PICalc: decision files, per-run scores, summary tables.

A decision file (CSV or Parquet) has one row per sample of the run it belongs to, with the
columns of PICalc's inputs (performance-indexes.md §2, Manual Table 34)::

    t, DD, PID, CID, FFID, f1, ..., f19

``t`` [s] must equal the run's ``t`` column row by row; DD, PID, FFID and f1..f19 are
decisions in [0, 1] (f_i in [-1, 1]), binarised at 0.5; CID is the number of complementary
diagnoses (0..20).  Extra columns are ignored.  :func:`score_run` returns the twelve indexes
(:data:`dablib_fmi.workbench.picalc.INDEX_NAMES`, −1 = not determined, dacc = inf when nothing is
indicated) plus the measured fault times and the Step II/III moments of §4.13.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Sequence
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io import child_path, json_safe
from ..model.faults import FAULT_NAMES
from ..parsers import RUN_ID_MAX, parse_name
from ..sim.scenarios import MODES, parse_fault, parse_mode
from .hidden import key_schedules, load_answer_key
from .manifest import MANIFEST, iter_run_files, load_manifest
from .picalc import INDEX_NAMES, benchmark_zone, picalc_trace
from .plots import plot_score
from .runs import read_csv_table, read_parquet_table, read_run

__all__ = ["DECISION_COLUMNS", "INDEX_UNITS", "RunScore", "read_decisions", "score_run",
           "write_score", "score_directory", "summary_markdown", "SCORE_COLUMNS"]

DECISION_COLUMNS: tuple[str, ...] = ("t", "DD", "PID", "CID", "FFID") + tuple(
    f"f{i}" for i in range(1, 20))
#: Units of the twelve indexes (performance-indexes.md §2).
INDEX_UNITS = {"t_dt": "s", "t_drt": "s", "r_fd": "1", "r_td": "1", "fs_d": "1", "t_it": "s",
               "t_irt": "s", "r_fi": "1", "r_ti": "1", "r_mi": "1", "fs_i": "1", "dacc": "1"}
_MOMENTS = ("t_dm", "t_drm", "t_im", "t_irm")
#: Columns of the per-run score tables (CSV).
SCORE_COLUMNS = ("run_id", "scenario_id", "fault", "mode", "seed", "benchmark", "t_on",
                 "t_hor", "t_from", "t_to") + INDEX_NAMES + _MOMENTS
_INDEX_TITLES = {
    "t_dt": "detection time", "t_drt": "detection recovery time", "r_fd": "false detection rate",
    "r_td": "true detection rate", "fs_d": "detection sensitivity", "t_it": "isolation time",
    "t_irt": "isolation recovery time", "r_fi": "false isolation rate",
    "r_ti": "true isolation rate", "r_mi": "mismatch isolation rate",
    "fs_i": "isolation sensitivity", "dacc": "diagnosis accuracy"}


@dataclass
class RunScore:
    """The score of one run: ids, zone [s], the 12 indexes, measured t_from/t_to, moments [s]."""

    run_id: str
    scenario_id: str
    fault: int | None
    mode: str | None
    seed: int | None
    zone: dict
    indexes: dict[str, float]
    t_from: float
    t_to: float
    moments: dict[str, float]
    run: str = ""
    decisions: str = ""
    extra: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def row(self) -> dict:
        """One flat row in :data:`SCORE_COLUMNS` order."""
        return {"run_id": self.run_id, "scenario_id": self.scenario_id, "fault": self.fault,
                "mode": self.mode, "seed": self.seed, "benchmark": self.zone["benchmark"],
                "t_on": self.zone["t_on"], "t_hor": self.zone["t_hor"], "t_from": self.t_from,
                "t_to": self.t_to, **self.indexes, **self.moments}

    def as_json(self) -> dict:
        """The JSON document written by ``dablib-fmi score`` (inf written as "inf")."""
        return json_safe({
            "run": self.run, "decisions": self.decisions, "run_id": self.run_id,
            "scenario_id": self.scenario_id, "fault": self.fault, "mode": self.mode,
            "seed": self.seed, "zone": self.zone, "indexes": self.indexes,
            "units": INDEX_UNITS, "measured": {"t_from": self.t_from, "t_to": self.t_to},
            "moments": self.moments, "notes": self.notes,
            "legend": "-1 = not determined (PICalc sentinel); dacc 'inf' = nothing indicated",
        })


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


def read_decisions(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read and check a decision file; returns the :data:`DECISION_COLUMNS` as float arrays.

    Column kinds are checked against :data:`dablib_fmi.workbench.schemas.DECISION_COLUMNS_SCHEMA`
    (numbers; a boolean Parquet column counts as 0/1).  A CSV may start with a UTF-8 BOM.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        table = read_csv_table(path, what="decision file")
    elif suffix == ".parquet":  # only the decision columns are read: extra ones are ignored
        table = read_parquet_table(path, what="decision file", columns=DECISION_COLUMNS)
    else:
        raise ValueError(f"decision file must end in .csv or .parquet, got {str(path)!r}")
    missing = [c for c in DECISION_COLUMNS if c not in table]
    if missing:
        raise ValueError(f"decision file {path.name}: missing column(s) {', '.join(missing)}; "
                         f"required: {', '.join(DECISION_COLUMNS)}")
    from .schemas import DECISION_COLUMNS_SCHEMA, check

    kinds = {c: {"f": "float", "i": "int", "u": "int", "b": "bool"}.get(
        np.asarray(table[c]).dtype.kind, "text") for c in DECISION_COLUMNS}
    check(kinds, DECISION_COLUMNS_SCHEMA, f"decision file {path.name}: column kinds")
    out = {}
    for c in DECISION_COLUMNS:
        a = np.asarray(table[c]).astype(np.float64)  # a boolean column: False/True = 0/1
        bad = np.nonzero(~np.isfinite(a))[0]
        if bad.size:
            raise ValueError(f"decision file {path.name}: column {c!r} has NaN or infinite "
                             f"values (first at data row {bad[0] + 1})")
        out[c] = a
    t = out["t"]
    if t.size == 0:
        raise ValueError(f"decision file {path.name} has no rows")
    step = np.nonzero(np.diff(t) <= 0)[0]
    if step.size:
        i = step[0]
        raise ValueError(f"decision file {path.name}: t is not strictly increasing (data rows "
                         f"{i + 1} and {i + 2}: t = {float(t[i])!r}, {float(t[i + 1])!r})")
    return out


def _find_manifest_record(run_path: Path) -> dict | None:
    for base in (run_path.parent.parent, run_path.parent):
        if os.path.lexists(base / MANIFEST):
            try:
                m = load_manifest(base)
            except ValueError:
                return None
            for rec in m.get("runs", []):
                for f in rec.get("files", {}).values():
                    if (base / f["path"]).resolve() == run_path.resolve():
                        return {**rec, "_kind": m.get("kind")}
    return None


def _key_entry(key: dict, run_path: Path, run_id: str | None) -> dict:
    names = {e["name"]: e for e in key.get("scenarios", [])}
    for cand in (run_id, run_path.stem):
        if cand in names:
            return names[cand]
    raise ValueError(f"the answer key has no scenario {run_path.stem!r} (it has "
                     f"{', '.join(sorted(names)) or 'none'})")


def _resolve(run_path: Path, table: dict, *, key: dict | None, fault, mode: str | None,
             t_on: float | None, t_hor: float | None):
    """Zone (benchmark, t_on, t_hor [s]), ids, and the fault strength of a run."""

    rec = _find_manifest_record(run_path)
    ids = {"run_id": run_path.stem, "scenario_id": run_path.stem, "fault": None, "mode": None,
           "seed": None}
    if rec is not None:
        ids.update(run_id=rec["run_id"], scenario_id=rec.get("scenario_id", rec["run_id"]))
        for k in ("fault", "mode", "seed"):
            if k in rec:
                ids[k] = rec[k]
    for k in ("run_id", "scenario_id", "mode"):
        if k in table and len(table[k]):
            ids[k] = str(table[k][0])
    for k in ("fault", "seed"):
        if k in table and len(table[k]):
            ids[k] = int(table[k][0])
    for k in ("run_id", "scenario_id"):  # they name output files and CSV rows
        parse_name(ids[k], f"run file {run_path.name}: {k}", "name", RUN_ID_MAX)
    entry = _key_entry(key, run_path, ids["run_id"]) if key is not None else None
    if "f" not in table and entry is None:
        raise ValueError(f"{run_path.name} has no fault column 'f' (hidden data): pass the "
                         "answer key with --key")

    if (t_on is None) != (t_hor is None):
        raise ValueError("--t-on and --t-hor go together (benchmark zone 'Other')")
    if fault is not None or mode is not None:
        if fault is None or mode is None:
            raise ValueError("--fault and --mode go together (Step I zone)")
        ids["fault"], ids["mode"] = parse_fault(fault, "--fault"), parse_mode(mode, "--mode")
    if t_on is not None:
        zone = {"benchmark": "Other", "t_on": float(t_on), "t_hor": float(t_hor)}
    elif entry is not None:
        zone = dict(entry["zone"])
    elif fault is None and rec is not None and rec.get("zone", {}).get("benchmark") == "Other":
        zone = dict(rec["zone"])
    elif ids["fault"] is not None and ids["mode"] in MODES:
        zone = {"benchmark": "I"}
    else:
        raise ValueError(
            f"cannot tell the benchmark zone of {run_path.name}: pass --fault and --mode "
            "(Step I), --t-on and --t-hor (zone 'Other'), or --key (hidden data)")
    if zone["benchmark"] == "I":
        f = ids["fault"] or None
        on, hor = benchmark_zone("I", f, ids["mode"])
        zone = {"benchmark": "I", "t_on": on, "t_hor": hor}
    else:
        on, hor = benchmark_zone("Other", t_on=zone["t_on"], t_hor=zone["t_hor"])
        zone = {"benchmark": "Other", "t_on": on, "t_hor": hor}

    t = table["t"]
    if "f" in table:
        fs = np.asarray(table["f"], dtype=np.float64)
    else:
        scheds = key_schedules(entry)
        fs = np.array([sum(s.value(float(x)) for s in scheds) for x in t], dtype=np.float64)
        if entry.get("faults"):
            ids["fault"] = entry["faults"][0]["fault"]
        ids["mode"] = "hidden"
    return zone, ids, fs


# --------------------------------------------------------------------------------------------
# Scoring
# --------------------------------------------------------------------------------------------


def score_run(run: str | os.PathLike, decisions: str | os.PathLike, *,
              key: str | os.PathLike | dict | None = None, fault=None,
              mode: str | None = None, t_on: float | None = None,
              t_hor: float | None = None) -> RunScore:
    """Score one run's decision file with PICalc (performance-indexes.md §3).

    The zone comes from, in this order: ``t_on``/``t_hor`` [s] (zone "Other"); ``fault`` +
    ``mode`` (Step I); the answer key (hidden data); the data set's manifest; the run's label
    columns (Step I).  The fault strength is the run's ``f`` column, or from the key.
    """
    run_path = Path(run)
    table = read_run(run_path)
    if "t" not in table:
        raise ValueError(f"run file {run_path.name} has no column 't'")
    if len(table["t"]) == 0:
        raise ValueError(f"run file {run_path.name} has no data rows (only a header)")
    if isinstance(key, (str, os.PathLike)):
        key = load_answer_key(key)
    dec = read_decisions(decisions)
    zone, ids, fs = _resolve(run_path, table, key=key, fault=fault, mode=mode, t_on=t_on,
                             t_hor=t_hor)
    t = np.asarray(table["t"], dtype=np.float64)
    dname = Path(decisions).name
    if len(dec["t"]) != len(t):
        raise ValueError(f"decision file {dname} has {len(dec['t'])} rows, the run "
                         f"{run_path.name} has {len(t)} (t = {t[0]:g}..{t[-1]:g} s); give one "
                         "decision row per data row")
    diff = np.nonzero(dec["t"] != t)[0]
    if diff.size:
        i = diff[0]
        raise ValueError(f"decision file {dname}: t = {float(dec['t'][i])!r} at data row "
                         f"{i + 1}, the run has t = {float(t[i])!r}; decision times must equal "
                         "the run's")
    fmat = np.column_stack([dec[f"f{i}"] for i in range(1, 20)])
    try:
        trace = picalc_trace(t, fs, dec["DD"], dec["PID"], dec["CID"], dec["FFID"], fmat,
                             benchmark="Other", t_on=zone["t_on"], t_hor=zone["t_hor"])
    except ValueError as exc:
        raise ValueError(f"decision file {dname}: {exc}") from None
    final = trace.final.as_dict()
    t_from, t_to = float(trace.t_from[-1]), float(trace.t_to[-1])
    moments = {
        "t_dm": t_from + final["t_dt"] if final["t_dt"] >= 0 else -1.0,
        "t_drm": t_to + final["t_drt"] if final["t_drt"] >= 0 else -1.0,
        "t_im": t_from + final["t_it"] if final["t_it"] >= 0 else -1.0,
        "t_irm": t_to + final["t_irt"] if final["t_irt"] >= 0 else -1.0,
    }
    present = fs != 0
    episodes = int(present[0]) + int(np.count_nonzero(present[1:] & ~present[:-1]))
    notes = []
    if episodes > 1:
        notes.append(f"the fault strength has {episodes} separate episodes; PICalc's indexes "
                     "assume one (t_from = first start, t_to = last end), so rates may exceed 1")
    return RunScore(run_id=ids["run_id"], scenario_id=ids["scenario_id"], fault=ids["fault"],
                    mode=ids["mode"], seed=ids["seed"], zone=zone,
                    indexes={k: float(v) for k, v in final.items()}, t_from=t_from,
                    t_to=t_to, moments=moments, run=str(run_path), decisions=str(decisions),
                    extra={"trace": trace, "fs": fs, "decisions": dec}, notes=notes)


def _csv_text(rows: Sequence[dict], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(["" if r.get(c) is None else _csv_value(r.get(c)) for c in columns])
    return buf.getvalue()


def _csv_value(v):
    if isinstance(v, float):
        return "inf" if v == math.inf else repr(v)
    return v


def _json_text(obj) -> str:
    return json.dumps(json_safe(obj), indent=1, allow_nan=False) + "\n"


def write_together(files: dict[Path, str]) -> None:
    """Write text files as one: all of them, or none.  Each is written to a temporary file
    beside it first (``.<name>.pid<pid>-...part``); they are renamed into place only when all
    are complete, and a failed rename removes those already renamed.  An OSError names the
    file it concerns (a full disk, a read-only folder)."""
    import tempfile

    from ..lifecycle import part_prefix

    tmps: dict[Path, str] = {}
    renamed: list[Path] = []
    umask = os.umask(0)
    os.umask(umask)
    path = next(iter(files))
    try:
        for path, text in files.items():
            fd, tmp = tempfile.mkstemp(prefix=part_prefix(path.name), suffix=".part",
                                       dir=path.parent)
            tmps[path] = tmp
            with os.fdopen(fd, "w") as fh:
                fh.write(text)
            os.chmod(tmp, 0o666 & ~umask)
        for path in files:
            os.replace(tmps[path], path)
            del tmps[path]
            renamed.append(path)
    except OSError as exc:
        for p in renamed:
            with suppress(OSError):
                p.unlink()
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    finally:
        for tmp in tmps.values():
            with suppress(OSError):
                os.unlink(tmp)


def write_score(score: RunScore, prefix: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``PREFIX.json`` and ``PREFIX.csv`` (one row, :data:`SCORE_COLUMNS`): both or
    neither (:func:`write_together`)."""
    prefix = Path(prefix)
    if not str(prefix).strip() or not prefix.name:
        raise ValueError("--out is empty; give an output prefix")
    if not prefix.parent.is_dir():
        raise ValueError(f"--out: directory {str(prefix.parent)!r} does not exist")
    pj = prefix.with_name(prefix.name + ".json")
    pc = prefix.with_name(prefix.name + ".csv")
    write_together({pj: _json_text(score.as_json()),
                    pc: _csv_text([score.row()], SCORE_COLUMNS)})
    return pj, pc


def format_index(name: str, v: float | None) -> str:
    """Display form: −1 as '-1', rates in %, times in s, dacc inf as 'inf'."""
    if v is None:
        return ""
    if v == math.inf:
        return "inf"
    if v == -1.0 and name not in ("fs_d", "fs_i"):
        return "-1"
    if name.startswith("r_"):
        return f"{100.0 * v:.1f} %"
    if name.startswith("t_"):
        return f"{v:g} s"
    return f"{v:.4g}"


def format_score(score: RunScore) -> str:
    """Human-readable listing of one run's indexes."""
    z = score.zone
    lines = [f"{score.run_id}: benchmark zone {z['benchmark']} [{z['t_on']:g}, {z['t_hor']:g}) s"
             f", measured t_from = {score.t_from:g} s, t_to = {score.t_to:g} s"]
    for name in INDEX_NAMES:
        v = score.indexes[name]
        shown = "inf" if v == math.inf else f"{v:.6g}"
        lines.append(f"  {name:<6} {shown:>12} {INDEX_UNITS[name]:<2} {_INDEX_TITLES[name]}")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Directories of runs and summary tables
# --------------------------------------------------------------------------------------------


def _defined(name: str, s: dict) -> bool:
    v = s[name]
    if name == "fs_d":
        return s["t_dt"] >= 0
    if name == "fs_i":
        return s["t_it"] >= 0
    if name == "dacc":
        return math.isfinite(v)
    return v >= 0


def aggregate(scores: Sequence[RunScore]) -> list[dict]:
    """One summary row per scenario: mean of each index over the runs where it is defined
    (−1 if in none; dacc inf if infinite in all), and ``<index>_n`` = number of such runs."""
    groups: dict[str, list[RunScore]] = {}
    for s in scores:
        groups.setdefault(s.scenario_id, []).append(s)
    rows = []
    for sid, ss in groups.items():
        row = {"scenario_id": sid, "fault": ss[0].fault, "mode": ss[0].mode, "runs": len(ss),
               "t_on": ss[0].zone["t_on"], "t_hor": ss[0].zone["t_hor"]}
        for name in INDEX_NAMES:
            vals = [s.indexes[name] for s in ss if _defined(name, s.indexes)]
            if vals:
                row[name] = float(np.mean(vals))
            else:
                row[name] = math.inf if name == "dacc" else -1.0
            row[f"{name}_n"] = len(vals)
        rows.append(row)
    return rows


def _fault_title(fault: int | None) -> str:
    if not fault:
        return "NO FAULT (reference run)"
    return f"f{fault} — {FAULT_NAMES[fault - 1]}"


def summary_markdown(rows: Sequence[dict], title: str = "PICalc scores") -> str:
    """Markdown summary shaped like the benchmark's S1-FF report forms.

    Step I: one table per fault, indexes down, failure modes across ("S1-FF-fxx").  Custom
    and hidden scenarios: one table, a scenario per row, with the detection/isolation moments.
    """

    mode_titles = {"abrupt-small": "Abrupt small", "abrupt-medium": "Abrupt medium",
                   "abrupt-large": "Abrupt big", "incipient": "Incipient"}
    out = [f"# {title}", "",
           "Values as PICalc reports them (performance-indexes.md): -1 = not determined, "
           "rates in %, dacc inf = nothing indicated. With several runs per scenario: mean "
           "over the runs where the index is defined, (k/n) when that is not all of them.", ""]
    step1 = [r for r in rows if r["mode"] in MODES]
    other = [r for r in rows if r["mode"] not in MODES]
    faults = sorted({r["fault"] or 0 for r in step1}, key=lambda f: (f == 0, f))
    for f in faults:
        rs = {r["mode"]: r for r in step1 if (r["fault"] or 0) == f}
        modes = [m for m in MODES if m in rs]
        form = f"S1-FF-f{f}" if f else "S1-FF (NO FAULT)"
        out += [f"## {form}: {_fault_title(f)}", "",
                "| index | " + " | ".join(mode_titles[m] for m in modes) + " |",
                "|---|" + "---|" * len(modes)]
        for name in INDEX_NAMES:
            cells = [_cell(name, rs[m]) for m in modes]
            out.append(f"| {name} ({_INDEX_TITLES[name]}) | " + " | ".join(cells) + " |")
        out.append("| runs | " + " | ".join(str(rs[m]["runs"]) for m in modes) + " |")
        out.append("")
    if other:
        cols = list(INDEX_NAMES)
        out += ["## Custom and hidden scenarios (S2-SF style)", "",
                "| scenario | zone [s] | " + " | ".join(cols) + " | runs |",
                "|---|---|" + "---|" * len(cols) + "---|"]
        for r in other:
            out.append(f"| {r['scenario_id']} | {r['t_on']:g}–{r['t_hor']:g} | "
                       + " | ".join(_cell(c, r) for c in cols) + f" | {r['runs']} |")
        out.append("")
    return "\n".join(out)


def _cell(name: str, row: dict) -> str:
    text = format_index(name, row[name])
    n, k = row["runs"], row[f"{name}_n"]
    return f"{text} ({k}/{n})" if n > 1 and 0 < k < n else text


def _run_files(data_dir: Path) -> list[Path]:
    if os.path.lexists(data_dir / MANIFEST):  # whatever it is: load_manifest checks it
        return [p for _, p in iter_run_files(data_dir)]
    files: dict[str, Path] = {}
    for p in sorted(data_dir.glob("*.csv")) + sorted(data_dir.glob("*.parquet")):
        files[p.stem] = p  # Parquet wins over CSV of the same run
    return list(files.values())


def score_directory(data_dir: str | os.PathLike, decisions_dir: str | os.PathLike,
                    out_dir: str | os.PathLike | None = None, *,
                    key: str | os.PathLike | None = None, plot: bool = False
                    ) -> tuple[list[RunScore], list[dict], dict[str, Path]]:
    """Score every run of ``data_dir`` that has a decision file ``<run_id>.csv|.parquet`` in
    ``decisions_dir``; write scores.csv/.json (per run) and summary.csv/.md to ``out_dir``
    (default ``decisions_dir/scores``).  A decision file without a run is an error."""
    data_dir, decisions_dir = Path(data_dir), Path(decisions_dir)
    if not data_dir.is_dir():
        raise ValueError(f"--data {str(data_dir)!r} is not a directory")
    if not decisions_dir.is_dir():
        raise ValueError(f"--decisions {str(decisions_dir)!r} must be a directory when --data "
                         "is one")
    out = Path(out_dir) if out_dir is not None else decisions_dir / "scores"
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} is not a directory")
    if not out.parent.exists():
        raise ValueError(f"--out: directory {str(out.parent)!r} does not exist")
    runs = _run_files(data_dir)
    if not runs:
        raise ValueError(f"--data {str(data_dir)!r} holds no run files")
    decs: dict[str, Path] = {}
    for p in sorted(decisions_dir.iterdir()):
        if p.is_file() and p.suffix.lower() in (".csv", ".parquet"):
            if p.stem in decs:
                raise ValueError(f"two decision files for run {p.stem!r} in "
                                 f"{str(decisions_dir)!r}")
            decs[p.stem] = p
    by_stem = {p.stem: p for p in runs}
    orphans = sorted(set(decs) - set(by_stem))
    if orphans:
        raise ValueError(f"decision file(s) without a run in {str(data_dir)!r}: "
                         + ", ".join(decs[o].name for o in orphans[:5]))
    if not decs:
        raise ValueError(f"no decision files <run_id>.csv in {str(decisions_dir)!r} match the "
                         f"runs of {str(data_dir)!r} (e.g. {runs[0].stem}.csv)")
    keydoc = None
    if key is not None:
        keydoc = load_answer_key(key)
    scores = [score_run(by_stem[stem], decs[stem], key=keydoc) for stem in by_stem
              if stem in decs]  # everything is checked before anything is written
    summary = aggregate(scores)
    pngs = {s.run_id: child_path(out, s.run_id, ".png", f"score --plot: run_id {s.run_id!r}")
            for s in scores} if plot else {}  # names from files: checked before writing
    out.mkdir(exist_ok=True)
    paths = {"scores_csv": out / "scores.csv", "scores_json": out / "scores.json",
             "summary_csv": out / "summary.csv", "summary_md": out / "summary.md"}
    sum_cols = ["scenario_id", "fault", "mode", "runs", "t_on", "t_hor"] + list(
        INDEX_NAMES) + [f"{n}_n" for n in INDEX_NAMES]
    write_together({paths["scores_csv"]: _csv_text([s.row() for s in scores], SCORE_COLUMNS),
                    paths["scores_json"]: _json_text([s.as_json() for s in scores]),
                    paths["summary_csv"]: _csv_text(summary, sum_cols),
                    paths["summary_md"]: summary_markdown(summary)})
    for s in scores:
        if plot:
            paths[f"plot:{s.run_id}"] = plot_score(s, pngs[s.run_id])
    skipped = sorted(set(by_stem) - set(decs))
    paths["_unscored"] = skipped  # type: ignore[assignment]
    return scores, summary, paths
