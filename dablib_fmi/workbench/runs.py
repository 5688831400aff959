"""Worker side of a data set: simulate one run and encode its files (writes nothing).

:func:`execute` runs one :class:`~dablib_fmi.workbench.plans.RunSpec` and returns the encoded
file bytes; :func:`read_run` reads such a file back.  Column units are in :data:`COLUMNS`; file
formats are described in ``docs/workbench.md``.
"""

from __future__ import annotations

import io
import json
import os
import platform
import socket
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..digest import model_digest
from ..fmi.host import default_fmu, fmu_info, run_dgen_fmu
from ..io import open_regular
from ..model.faults import FaultSchedule
from ..parsers import SEED_MAX
from ..sim.batch import run_lanes
from ..sim.blocks import dgen, run_cordgen
from ..sim.scenarios import scenario
from ..version import __version__
from .plans import GenConfig, RunSpec

__all__ = ["COLUMNS", "LABEL_COLUMNS", "SIGNAL_COLUMNS", "worker_info", "execute",
           "batchable", "execute_batch",
           "encode_table", "read_run", "read_csv_table", "read_parquet_table"]

#: Signal columns: (name, unit, description).  Spans: blocks.md §4.2.
SIGNAL_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("t", "s", "simulation time, one row per second (t = 0, 1, ..., t_stop)"),
    ("CV", "1", "controller output CV, DGen's clean sine 0.25..0.75, held 1 s"),
    ("P1_meas", "1", "P1' valve inlet pressure, span 4 MPa (P1 = 4e6*P1' Pa), held 1 s"),
    ("P2_meas", "1", "P2' valve outlet pressure, span 4 MPa (P2 = 4e6*P2' Pa), held 1 s"),
    ("X_meas", "1", "X' rod displacement, relative stroke 0..1 (1 = 38.1 mm), held 1 s"),
    ("F_meas", "1", "F' flow, span 40 t/h (F = 40*F' t/h), held 1 s"),
    ("T1_meas", "1", "T1' medium temperature, span 200 degC (T1 = 200*T1' degC), held 1 s"),
    ("f", "1", "signed fault strength of the scheduled fault (FGen output at t, not held)"),
)
#: Label columns of a labelled run: (name, type, description).
LABEL_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("scenario_id", "string", "scenario, e.g. f13-incipient (Step I) or a custom name"),
    ("run_id", "string", "run = scenario and noise realisation, e.g. f13-incipient_seed0"),
    ("fault", "int32", "scheduled fault number 1..19, 0 = none (custom: fault of the "
                       "FGen segment the row belongs to)"),
    ("mode", "string", "abrupt-small, abrupt-medium, abrupt-large, incipient or custom"),
    ("seed", "int64", "noise_seed of the run (0 = DABLib's channel seeds)"),
)
COLUMNS = SIGNAL_COLUMNS + LABEL_COLUMNS
_UNITS = {c[0]: c[1] for c in SIGNAL_COLUMNS}



def worker_info() -> dict:
    """Identity of a worker process: host, package version and model digest."""
    return {"host": socket.gethostname(), "version": __version__, "digest": model_digest(),
            "python": platform.python_version()}


def _throttled(sink: Callable | None, run_id: str, period: float = 0.3):
    if sink is None:
        return None
    last = [0.0]

    def progress(t_now: float, t_stop: float) -> None:
        now = time.monotonic()
        if now - last[0] >= period or t_now >= t_stop:
            last[0] = now
            try:
                sink((run_id, float(t_now), float(t_stop)))
            except Exception:  # noqa: BLE001 - the display must never break a run
                pass

    return progress


def execute(spec: RunSpec, cfg: GenConfig, sink: Callable | None = None) -> dict:
    """Simulate one run and encode its files; returns bytes and facts, writes nothing.

    ``sink((run_id, t_now, t_stop))`` receives progress (at most every 0.3 s wall).
    """
    t0 = time.perf_counter()
    progress = _throttled(sink, spec.run_id)
    fmu_guid = None
    if spec.kind == "dgen":
        if cfg.engine == "fmu":
            path = cfg.fmu_path if cfg.fmu_path and Path(cfg.fmu_path).is_file() else None
            path = Path(path) if path else default_fmu("DGen")
            data = run_dgen_fmu(spec.fault, spec.mode, spec.t_stop, solver=cfg.solver,
                                step_size=cfg.step_size, noise_seed=spec.seed,
                                fmu_path=path, progress=progress)
            fmu_guid = fmu_info(path)["guid"]
        else:
            data = dgen(spec.fault, spec.mode, spec.t_stop, solver=cfg.solver,
                        step_size=cfg.step_size, noise_seed=spec.seed, progress=progress).data
        fault_col: int | np.ndarray = spec.fault
    elif spec.kind == "cordgen":
        scheds = [FaultSchedule.from_record(d) for d in spec.faults]
        data, fault_col = run_cordgen(scheds, spec.t_stop, as_wired=spec.as_wired,
                                      solver=cfg.solver, step_size=cfg.step_size,
                                      noise_seed=spec.seed, progress=progress)
    else:  # pragma: no cover - plans are built by this package
        raise ValueError(f"unknown run kind {spec.kind!r}")
    return _package(spec, cfg, data, fault_col, fmu_guid, t0, time.perf_counter() - t0)


def batchable(spec: RunSpec, cfg: GenConfig) -> bool:
    """True if ``spec`` can run as a lane of a batch (:func:`execute_batch`): the core engine,
    a Step I DGen run or a CorDGen run with at most one FGen segment, not as wired."""
    if cfg.engine != "core":
        return False
    if spec.kind == "dgen":
        return True
    return spec.kind == "cordgen" and len(spec.faults) <= 1 and not spec.as_wired


def execute_batch(specs: Sequence[RunSpec], cfg: GenConfig,
                  sink: Callable | None = None) -> list[dict]:
    """Simulate runs as the lanes of lockstep batches (:func:`dablib_fmi.sim.batch.run_lanes`)
    and encode each run's files as :func:`execute` does: the same bytes, one dict per run.

    Runs that cannot be lanes (:func:`batchable`), and a group of one, go through
    :func:`execute`.  Progress per run as :func:`execute`'s.
    """
    specs = list(specs)
    if len(specs) <= 1 or not all(batchable(s, cfg) for s in specs):
        return [execute(s, cfg, sink) for s in specs]
    t0 = time.perf_counter()
    lanes = []
    for spec in specs:
        if spec.kind == "dgen":
            sc = scenario(spec.fault or None, spec.mode)
            lanes.append((sc.schedule, spec.t_stop, spec.seed))
        else:
            sched = (FaultSchedule.from_record(spec.faults[0]) if spec.faults
                     else FaultSchedule())
            lanes.append((sched, spec.t_stop, spec.seed))
    sinks = [_throttled(sink, s.run_id) for s in specs]

    def progress(i: int, t_now: float, t_stop: float) -> None:
        if sinks[i] is not None:
            sinks[i](t_now, t_stop)

    results = run_lanes(lanes, solver=cfg.solver, step_size=cfg.step_size,
                        progress=progress if sink is not None else None)
    sim_wall = time.perf_counter() - t0
    out = []
    for spec, res, (sched, _, _) in zip(specs, results, lanes):
        fault_col = spec.fault if spec.kind == "dgen" else np.full(len(res.data), sched.fault,
                                                                     dtype=np.int64)
        out.append(_package(spec, cfg, res.data, fault_col, None, t0, sim_wall))
    return out


def _package(spec: RunSpec, cfg: GenConfig, data: np.ndarray, fault_col, fmu_guid,
             t0: float, sim_wall: float) -> dict:
    """The encoded files and facts of one simulated run (see :func:`execute`)."""
    labels = None
    if spec.labels:
        labels = {"scenario_id": spec.scenario_id, "run_id": spec.run_id, "fault": fault_col,
                  "mode": spec.mode, "seed": spec.seed}
    else:
        data = data[[n for n in data.dtype.names if n != "f"]]
    meta = {"run_id": spec.run_id, "package": "dablib-fmi", "version": __version__,
            "solver": cfg.solver, "step_size": cfg.step_size}
    if spec.labels:
        meta.update(scenario_id=spec.scenario_id, seed=spec.seed)
    files = {fmt: encode_table(data, labels, fmt, meta) for fmt in cfg.formats}
    info = worker_info()
    return {
        "run_id": spec.run_id, "files": files, "rows": int(len(data)),
        "t_start": float(data["t"][0]), "t_end": float(data["t"][-1]),
        "wall_s": round(time.perf_counter() - t0, 3), "sim_wall_s": round(sim_wall, 3),
        "host": info["host"], "version": info["version"], "digest": info["digest"],
        "fmu_guid": fmu_guid,
    }


def encode_table(data: np.ndarray, labels: dict | None, fmt: str, meta: dict) -> bytes:
    """Encode a run as Parquet or CSV bytes.

    ``data`` is the structured float array (t, signals, f); ``labels`` maps the label columns
    to a scalar or a per-row array.  Parquet: units and descriptions as field metadata,
    ``meta`` as the schema's ``dablib_fmi`` metadata (JSON).  CSV: a header line, floats as
    ``repr`` (exact), labels as plain text.
    """
    names = list(data.dtype.names)
    n = len(data)
    lab = {}
    if labels:
        for name, kind, _ in LABEL_COLUMNS:
            v = labels[name]
            lab[name] = (np.full(n, v) if np.ndim(v) == 0 else np.asarray(v), kind)
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        desc = {c[0]: c[2] for c in COLUMNS}
        fields, arrays = [], []
        for name in names:
            fields.append(pa.field(name, pa.float64(), metadata={
                "unit": _UNITS.get(name, ""), "description": desc.get(name, "")}))
            arrays.append(pa.array(data[name]))
        for name, (arr, kind) in lab.items():
            typ = {"string": pa.string(), "int32": pa.int32(), "int64": pa.int64()}[kind]
            fields.append(pa.field(name, typ, metadata={"description": desc[name]}))
            arrays.append(pa.array(arr.tolist(), type=typ))
        schema = pa.schema(fields, metadata={"dablib_fmi": json.dumps(meta, sort_keys=True)})
        buf = io.BytesIO()
        pq.write_table(pa.Table.from_arrays(arrays, schema=schema), buf, compression="zstd")
        return buf.getvalue()
    if fmt == "csv":
        cols = [data[nm].tolist() for nm in names]
        header = ",".join(names + list(lab))
        if lab:
            const = all(np.all(a == a[0]) for a, _ in lab.values()) if n else True
            if const:
                tail = "," + ",".join(str(a[0].item() if hasattr(a[0], "item") else a[0])
                                      for a, _ in lab.values())
                body = [",".join(map(repr, row)) + tail for row in zip(*cols)]
            else:
                lcols = [[str(x) for x in a.tolist()] for a, _ in lab.values()]
                body = [",".join(map(repr, row)) + "," + ",".join(lrow)
                        for row, lrow in zip(zip(*cols), zip(*lcols))]
        else:
            body = [",".join(map(repr, row)) for row in zip(*cols)]
        return ("\n".join([header] + body) + "\n").encode()
    raise ValueError(f"unknown format {fmt!r}; use parquet or csv")


def read_run(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a run table (.parquet or .csv, labelled or not, or a ``dablib-fmi dgen`` CSV).

    Returns ``{column: array}``: float64 for signals, int64 for ``fault``/``seed``, str for
    the other label columns.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        return read_parquet_table(path)
    if suffix == ".csv":
        return read_csv_table(path)
    raise ValueError(f"run file must end in .parquet or .csv, got {str(path)!r}")


def _one_line(exc: BaseException, most: int = 200) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= most else text[:most] + " ..."


def read_parquet_table(path: Path, *, what: str = "run file",
                       columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """Read a Parquet table as ``{column: array}``; only ``columns`` if given (other columns
    are ignored, whatever their type).  Duplicate names of a read column, a column that is not
    a scalar (a list, a struct) and any decoding problem are one-line ValueErrors."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover
        raise ValueError("reading .parquet needs pyarrow (pip install pyarrow)") from None
    with open_regular(path, what) as fh:
        try:
            schema = pq.read_schema(fh)
            names = list(schema.names)
            wanted = [n for n in names if columns is None or n in columns]
            dup = sorted({n for n in wanted if names.count(n) > 1})
            if dup:
                raise ValueError(f"{what} {str(path)!r}: duplicate column name(s) "
                                 f"{', '.join(map(repr, dup))}")
            fh.seek(0)
            table = pq.read_table(fh, columns=wanted)
        except ValueError as exc:
            if str(exc).startswith(what):
                raise
            raise ValueError(f"cannot read {what} {str(path)!r} as Parquet: {_one_line(exc)}"
                             ) from None
        except Exception as exc:  # noqa: BLE001 - any decoding problem is a bad input
            raise ValueError(f"cannot read {what} {str(path)!r} as Parquet: {_one_line(exc)}"
                             ) from None
    out = {}
    for name in table.column_names:
        typ = table.schema.field(name).type
        if pa.types.is_nested(typ) or pa.types.is_dictionary(typ):
            if columns is None:
                continue  # not one of ours: ignored
            raise ValueError(f"{what} {str(path)!r}: column {name!r} holds {typ}, not numbers")
        col = table.column(name).to_numpy(zero_copy_only=False)
        out[name] = col.astype(str) if col.dtype == object else col
    return out


def read_csv_table(path: Path, *, what: str = "run file") -> dict[str, np.ndarray]:
    import csv

    try:
        with io.TextIOWrapper(open_regular(path, what), newline="",
                              encoding="utf-8-sig") as fh:  # a BOM (Excel) is skipped
            rows = [r for r in csv.reader(fh) if any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{what} {str(path)!r} is not a readable CSV file: {exc}") from None
    if not rows:
        raise ValueError(f"{what} {str(path)!r} is empty")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        raise ValueError(f"{what} {str(path)!r}: duplicate column names in the header")
    rows = rows[1:]
    for i, r in enumerate(rows):
        if len(r) != len(header):
            raise ValueError(f"{what} {str(path)!r}: data row {i + 1} has {len(r)} fields, the "
                             f"header has {len(header)}")
    cols = list(zip(*rows)) if rows else [()] * len(header)
    out: dict[str, np.ndarray] = {}
    strings = {"scenario_id", "run_id", "mode"}
    for name, col in zip(header, cols):
        if name in strings:
            out[name] = np.array(col, dtype=str)
            continue
        if name in _INT_RANGES:  # integers (a 62-bit seed does not fit a float)
            lo, hi = _INT_RANGES[name]
            vals = []
            for i, v in enumerate(col):
                x = _int_or_none(v)
                if x is None or not lo <= x <= hi:
                    raise ValueError(f"{what} {str(path)!r}: column {name!r}, data row {i + 1}: "
                                     f"{v[:40]!r} is not an integer in {lo}..{hi}")
                vals.append(x)
            out[name] = np.array(vals, dtype=np.int64)
            continue
        vals = []
        for i, v in enumerate(col):
            x = _float_or_none(v)
            if x is None:
                raise ValueError(f"{what} {str(path)!r}: column {name!r}, data row {i + 1}: "
                                 f"{v[:40]!r} is not a number")
            vals.append(x)
        out[name] = np.array(vals, dtype=np.float64)
    return out


#: Integer label columns and their ranges: fault 0..19, seed = noise_seed (interface.md §2.1).
_INT_RANGES = {"fault": (0, 19), "seed": (0, SEED_MAX)}


def _int_or_none(v: str) -> int | None:
    v = v.strip()
    if not v or len(v) > 20 or not v.lstrip("+-").isascii() or not v.lstrip("+-").isdigit():
        return None
    return int(v)


def _float_or_none(v: str) -> float | None:
    if len(v) > 400:
        return None
    try:
        return float(v)
    except ValueError:
        return None

