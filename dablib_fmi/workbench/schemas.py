"""Declared schemas of every file the workbench reads back (issue 12, class 5).

One JSON Schema (draft 2020-12, checked with ``jsonschema``) per document: the data-set
manifest (``DIR/manifest.json``), the scenario file (TOML or JSON, the same structure), the
answer key of a hidden set, and the columns of a decision table (CSV or Parquet: the schema
is applied to the table's ``{column: kind}`` map).  :func:`check` turns the first violation
into a ValueError that names the file, the place in it and the rule, e.g.
``manifest 'D/manifest.json': runs: must be an array, got 'oops'``.  The structure is
checked here; the rules that need arithmetic (solver grid, fault overlap, zone order) stay
with the readers.

Paths inside a manifest or answer key are relative POSIX paths without ``..`` (format
``relative-path``); :func:`member` also resolves them (symbolic links included) and refuses
any that leads out of the data directory.

"integer" means a JSON integer (Python ``int``, never ``bool`` and never ``1.0``); "number"
is a finite integer or float, never a boolean, never NaN or an infinity (a TOML ``nan``; JSON
readers refuse ``NaN``/``Infinity`` already).  Names that become file names (run ids, scenario
names) have the formats ``run-id`` and ``scenario-name``: :func:`dablib_fmi.parsers.parse_name`.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path, PurePosixPath
from typing import Any

from ..model.faults import NEVER_TEXT
from ..parsers import NAME_MAX, RUN_ID_MAX, SEED_MAX, parse_name

#: ``noise_seed``: one range everywhere (interface.md §2.1), from :data:`parsers.SEED_MAX`.
_SEED = {"type": "integer", "minimum": 0, "maximum": SEED_MAX}

__all__ = ["MANIFEST_SCHEMA", "SCENARIO_FILE_SCHEMA", "ANSWER_KEY_SCHEMA",
           "DECISION_COLUMNS_SCHEMA", "check", "member", "relative_path_ok"]

_NUM = {"type": "number"}
_NNUM = {"type": "number", "minimum": 0}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_SHA = {"type": "string", "pattern": "^[0-9a-f]{64}$"}
_REL = {"type": "string", "format": "relative-path"}
_RUN_ID = {"type": "string", "format": "run-id"}
_SC_NAME = {"type": "string", "format": "scenario-name"}
_INF = {"type": "string", "pattern": r"^\s*(?i:" + "|".join(NEVER_TEXT) + r")\s*$"}
_FAULT_NO = {"anyOf": [{"type": "integer"}, {"type": "string"}, {"type": "number"}]}

#: one fault of a scenario file (an FGen profile, blocks.md §11); ranges checked in hidden.py
_FAULT_ENTRY = {
    "type": "object", "additionalProperties": False,
    "required": ["fault", "strength", "start"],
    "properties": {"fault": _FAULT_NO, "strength": _NUM, "start": _NUM,
                   "development_time": _NUM, "end": {"anyOf": [_NUM, {"type": "null"}, _INF,
                                                     {"enum": [math.inf]}]},
                   "direction": {"type": "integer", "enum": [1, -1]}},
}
_SCENARIO_COMMON = {"t_stop": _NUM, "t_on": _NUM, "t_hor": _NUM,
                    "noise_seed": _SEED,
                    "as_wired": {"type": "boolean"}}
_SCENARIO = {"type": "object", "additionalProperties": False,
             "properties": {"name": _STR, **_SCENARIO_COMMON,
                            "faults": {"type": "array", "items": _FAULT_ENTRY}}}

#: scenario file (``dablib-fmi hidden --scenarios``, ``benchmark --scenarios``)
SCENARIO_FILE_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "dablib-fmi scenario file",
    "type": "object", "additionalProperties": False,
    "properties": {
        "defaults": {"type": "object", "additionalProperties": False,
                     "properties": _SCENARIO_COMMON},
        "scenario": {"type": "array", "items": _SCENARIO},
        "scenarios": {"type": "array", "items": _SCENARIO},
    },
}

_ZONE = {"type": "object", "properties": {"benchmark": {"enum": ["I", "Other"]},
                                          "t_on": _NNUM, "t_hor": _NNUM}}
_FILE = {"type": "object", "required": ["path", "sha256", "bytes"],
         "properties": {"path": _REL, "sha256": _SHA, "bytes": {"type": "integer",
                                                                 "minimum": 0}}}
_RUN = {
    "type": "object",
    "required": ["run_id", "files", "rows", "t_start", "t_end"],
    "properties": {
        "run_id": _RUN_ID,
        "scenario_id": _RUN_ID,
        "definition": {"type": "object"},
        "zone": {"anyOf": [{"type": "null"}, _ZONE]},
        "rows": {"type": "integer", "minimum": 0},
        "t_start": _NUM, "t_end": _NUM,
        "files": {"type": "object", "propertyNames": {"enum": ["parquet", "csv"]},
                  "additionalProperties": _FILE},
        "fault": {"type": "integer", "minimum": 0, "maximum": 19},
        "mode": _STR,
        "seed": _SEED,
    },
}

#: ``DIR/manifest.json`` of a data set (written by :mod:`dablib_fmi.workbench.manifest`)
MANIFEST_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "dablib-fmi data-set manifest",
    "type": "object",
    "required": ["format", "format_version", "kind", "status", "config", "runs"],
    "properties": {
        "format": {"const": "dablib-fmi/data-set-manifest"},
        "format_version": {"const": 1},
        "kind": {"enum": ["benchmark", "hidden"]},
        "status": {"enum": ["complete", "incomplete"]},
        "package": {"type": "object", "properties": {"version": _STR, "model_digest": _STR}},
        "config": {"type": "object",
                   "properties": {"formats": {"type": "array", "items": {
                       "enum": ["parquet", "csv"]}}, "subdir": _STR}},
        "fmu": {"anyOf": [{"type": "null"}, {"type": "object"}]},
        "planned_runs": {"type": "integer", "minimum": 0},
        "runs": {"type": "array", "items": _RUN},
    },
}

_KEY_FAULT = {
    "type": "object",
    "required": ["fault", "strength", "start", "end", "development_time", "direction"],
    "properties": {"fault": {"type": "integer", "minimum": 1, "maximum": 19},
                   "strength": {"type": "number", "minimum": 0, "maximum": 1},
                   "start": _NNUM, "end": {"anyOf": [{"type": "null"}, _NNUM]},
                   "development_time": _NNUM, "direction": {"enum": [1, -1]}},
}

#: answer key of a hidden data set (``<out>-answer-key.json``)
ANSWER_KEY_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "dablib-fmi hidden answer key",
    "type": "object",
    "required": ["format", "format_version", "scenarios"],
    "properties": {
        "format": {"const": "dablib-fmi/hidden-answer-key"},
        "format_version": {"const": 1},
        "data_dir": _STR, "solver": {"enum": ["ode4", "ode5"]}, "step_size": _NUM,
        "scenarios": {"type": "array", "items": {
            "type": "object",
            "required": ["name", "noise_seed", "faults", "zone", "t_stop"],
            "properties": {
                "name": _SC_NAME, "t_stop": _NNUM,
                "noise_seed": _SEED,
                "faults": {"type": "array", "items": _KEY_FAULT},
                "file": _REL, "secret_sha256": _SHA,
                "zone": {**_ZONE, "required": ["benchmark", "t_on", "t_hor"]},
            }}},
    },
}

_DEC = {"enum": ["float", "int", "bool"]}
#: the ``{column: kind}`` map of a decision table (CSV or Parquet, performance-indexes.md §5)
DECISION_COLUMNS_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "dablib-fmi decision table columns",
    "type": "object",
    "required": ["t", "DD", "PID", "CID", "FFID"] + [f"f{i}" for i in range(1, 20)],
    "properties": {"t": {"enum": ["float", "int"]},
                   **{c: _DEC for c in ["DD", "PID", "CID", "FFID"]
                      + [f"f{i}" for i in range(1, 20)]}},
}


def relative_path_ok(rel: object) -> bool:
    """A relative POSIX path without ``..``, backslash, drive or NUL (format relative-path)."""
    if not isinstance(rel, str) or not rel or "\\" in rel or "\0" in rel:
        return False
    p = PurePosixPath(rel)
    return not p.is_absolute() and ".." not in p.parts and not re.match(r"^[A-Za-z]:", rel)


def _name_ok(x: object, maximum: int) -> bool:
    if not isinstance(x, str):
        return True  # the type rule reports it
    try:
        parse_name(x, "name", maximum=maximum)
    except ValueError:
        return False
    return True


def _validator(schema: dict):
    try:
        import jsonschema
    except ImportError:  # pragma: no cover - a dependency of the workbench extra
        raise ValueError("reading workbench files needs jsonschema (pip install "
                         "'dablib-fmi[workbench]')") from None
    cls = jsonschema.Draft202012Validator
    types = cls.TYPE_CHECKER.redefine(
        "integer", lambda _c, x: isinstance(x, int) and not isinstance(x, bool)).redefine(
        "number", lambda _c, x: isinstance(x, (int, float)) and not isinstance(x, bool)
        and math.isfinite(x))
    fmt = jsonschema.FormatChecker(formats=())
    fmt.checks("relative-path")(relative_path_ok)
    fmt.checks("run-id")(lambda x: _name_ok(x, RUN_ID_MAX))
    fmt.checks("scenario-name")(lambda x: _name_ok(x, NAME_MAX))
    return jsonschema.validators.extend(cls, type_checker=types)(schema, format_checker=fmt)


_cache: dict[int, Any] = {}
_KIND = {"array": "an array (list)", "object": "a table/object", "string": "a string",
         "integer": "an integer", "number": "a finite number", "boolean": "true or false",
         "null": "null"}


def _place(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "top level"


def _say(err) -> str:
    v, inst, sch = err.validator, err.instance, err.schema
    if sch is _SEED and v in ("type", "minimum", "maximum"):
        return f"must be an integer in 0..{SEED_MAX}, got {inst!r}"
    if v == "required":
        missing = [k for k in err.validator_value if k not in inst]
        return f"missing key {missing[0]!r}" if missing else err.message
    if v == "additionalProperties":
        extra = sorted(set(inst) - set(sch.get("properties", {})))
        return (f"unknown key(s) {', '.join(map(str, extra))}; allowed: "
                f"{', '.join(sorted(sch.get('properties', {})))}")
    if v == "type":
        want = err.validator_value
        want = [want] if isinstance(want, str) else want
        return f"must be {' or '.join(_KIND.get(w, w) for w in want)}, got {inst!r}"
    if v in ("enum", "const"):
        allowed = err.validator_value if v == "enum" else [err.validator_value]
        return f"must be one of {', '.join(map(repr, allowed))}, got {inst!r}"
    if v == "format" and err.validator_value == "relative-path":
        return (f"path {inst!r} must be relative to the data directory, without '..' "
                "(refused: it would lead outside)")
    if v == "format" and err.validator_value in ("run-id", "scenario-name"):
        most = RUN_ID_MAX if err.validator_value == "run-id" else NAME_MAX
        return (f"must be a name of 1-{most} characters: letters, digits, . _ - (starting with "
                f"a letter or digit; it becomes a file name), got {inst!r}")
    if v == "propertyNames":
        return f"unknown entry {inst!r}"
    if v in ("minimum", "maximum"):
        op = ">=" if v == "minimum" else "<="
        return f"must be {op} {err.validator_value}, got {inst!r}"
    if v == "anyOf":
        return f"has an invalid value {inst!r}"
    return err.message


def check(doc: object, schema: dict, what: str) -> Any:
    """Validate ``doc`` against ``schema``; ValueError ``"{what}: {place}: {rule}"``."""
    val = _cache.get(id(schema))
    if val is None:
        val = _cache[id(schema)] = _validator(schema)
    import jsonschema

    err = jsonschema.exceptions.best_match(val.iter_errors(doc))
    if err is not None:
        raise ValueError(f"{what}: {_place(err.absolute_path)}: {_say(err)}")
    return doc


def member(base: str | os.PathLike, rel: object, what: str) -> Path:
    """``base/rel`` if ``rel`` is a relative path that stays inside ``base`` once resolved
    (symbolic links followed); otherwise ValueError naming ``what`` and the path."""
    if not relative_path_ok(rel):
        raise ValueError(f"{what}: path {rel!r} must be relative to the data directory, "
                         "without '..' (refused)")
    base = Path(base)
    p = base / rel
    root = base.resolve()
    try:
        p.resolve().relative_to(root)
    except ValueError:
        raise ValueError(f"{what}: path {rel!r} leads outside the data directory "
                         f"{str(root)!r} (a symbolic link?); refused") from None
    return p
