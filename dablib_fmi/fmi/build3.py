"""Build the FMI 3.0 co-simulation FMUs ACT, ExtAct, ProcAct, DGen with pythonfmu3 (§2.2).

``build_all3(out_dir)`` (``dablib-fmi build --fmi 3``, ``python build_fmu.py --fmi 3``; default
``dist/fmi3/``) builds each slave of ``fmu_src/fmi3/`` with pythonfmu3's builder (which embeds
pythonfmu3's Python files, the slave module and its native wrapper) and then rewrites the FMU:

* modelDescription.xml (FMI 3.0) is written from :data:`dablib_fmi.fmi.variables.FMUS`, the
  same table as the FMI 2.0 FMUs: the same names, order (value references), descriptions,
  units (UnitDefinitions with display units), min/max/nominal and repr-exact start values;
  Real -> Float64, Integer -> Int32; the independent variable ``time`` after them (FMI 3.0
  requires one); CoSimulation with canGetAndSetFMUState and
  canSerializeFMUState; DefaultExperiment 0..1500 s, 1 s; ModelStructure with every output
  (no direct feed-through) and every output as InitialUnknown;
* binaries/x86_64-linux/<id>.so is the native shim ``fmu_src/dablib_fmi_shim3.c`` (compiled
  here with ``$CC`` or ``cc``) in front of pythonfmu3's wrapper (shipped beside it as
  libpythonfmu-export.so, loaded by its path; the other fmi3 functions jump to it): it
  returns fmi3Error from fmi3ExitInitializationMode and the setters when the slave logged an
  error, exports fmi3GetVersion and releases pythonfmu3's PyState first at exit;
* the instantiationToken is derived from the FMU's sources (identical sources, identical
  token); pythonfmu3 would write a new uuid1 at every build;
* resources/dablib_fmi_build.json records the dablib_fmi version and model digest, as in the
  FMI 2.0 FMUs (an FMU refuses to initialise under another dablib_fmi);
* documentation/index.html describes the FMU.

The build fails (``RuntimeError``) if ``fmpy validate`` reports any problem.
"""

from __future__ import annotations

import argparse
import hashlib
import html
import json
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..digest import model_digest
from ..version import __version__
from .build import DEFAULT_EXPERIMENT, FMU_SRC, write_fmu
from .variables import (
    BUILD_INFO,
    DISPLAY_UNITS,
    FMI3_TYPES,
    FMUS,
    TIME_DESCRIPTION,
    UNITS,
    FmuSpec,
)

__all__ = ["FMI3_NAMES", "FMU3_SRC", "model_description3", "build_fmu3",
           "build_all3"]

#: The FMUs built as FMI 3.0.
FMI3_NAMES = ("ACT", "ExtAct", "ProcAct", "DGen")
#: The FMI 3.0 slave modules (a source checkout: fmu_src/fmi3/).
FMU3_SRC = FMU_SRC / "fmi3"
#: The FMI 3.0 shim (fmu_src/) and the name of pythonfmu3's wrapper beside it in the FMU.
SHIM3_SOURCE = "dablib_fmi_shim3.c"
INNER_LIB = "libpythonfmu-export.so"
PLATFORM = "x86_64-linux"
_LOG_CATEGORIES = (
    ("logStatusWarning", "Log messages with fmi3Warning status."),
    ("logStatusDiscard", "Log messages with fmi3Discard status."),
    ("logStatusError", "Log messages with fmi3Error status."),
    ("logStatusFatal", "Log messages with fmi3Fatal status."),
    ("logAll", "Log all messages."),
)


def _pythonfmu3_version() -> str:
    from pythonfmu3 import __version__ as v

    return v


def _fmt(value: float | int | bool) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def model_description3(spec: FmuSpec, token: str) -> bytes:
    """modelDescription.xml of one FMU (FMI 3.0 co-simulation) as UTF-8 bytes."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        "modelName": spec.name,
        "instantiationToken": token,
        "description": spec.description,
        "author": "dablib-fmi",
        "version": __version__,
        "license": "BSD-3-Clause",
        "generationTool": f"dablib-fmi {__version__} (pythonfmu3 {_pythonfmu3_version()})",
        "variableNamingConvention": "structured",
    })
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.name,
        "needsExecutionTool": "true",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "canHandleVariableCommunicationStepSize": "true",
        "hasEventMode": "false",
        "providesIntermediateUpdate": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
    })
    used = {v.unit for v in spec.variables if v.unit} | {"s"}
    units = ET.SubElement(root, "UnitDefinitions")
    for name, base in UNITS.items():
        if name in used:
            u = ET.SubElement(units, "Unit", {"name": name})
            ET.SubElement(u, "BaseUnit", base)
            for dname, factor in DISPLAY_UNITS.get(name, ()):
                ET.SubElement(u, "DisplayUnit", {"name": dname, "factor": factor})
    cats = ET.SubElement(root, "LogCategories")
    for name, text in _LOG_CATEGORIES:
        ET.SubElement(cats, "Category", {"name": name, "description": text})
    ET.SubElement(root, "DefaultExperiment", DEFAULT_EXPERIMENT)
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(spec.variables):
        attrs = {"name": v.name, "valueReference": str(vr), "description": v.description,
                 "causality": v.causality, "variability": v.fmi_variability}
        if v.start is not None:
            attrs["start"] = _fmt(v.start)
        if v.unit:
            attrs["unit"] = v.unit
        for key in ("min", "max", "nominal"):
            value = getattr(v, key)
            if value is not None:
                attrs[key] = _fmt(value)
        ET.SubElement(mv, FMI3_TYPES[v.type], attrs)
    ET.SubElement(mv, "Float64", {"name": "time", "valueReference": str(len(spec.variables)),
                                  "description": TIME_DESCRIPTION, "causality": "independent",
                                  "variability": "continuous", "unit": "s"})
    ms = ET.SubElement(root, "ModelStructure")
    outs = [i for i, v in enumerate(spec.variables) if v.causality == "output"]
    for vr in outs:  # computed in fmi3DoStep: no direct feed-through of inputs
        ET.SubElement(ms, "Output", {"valueReference": str(vr), "dependencies": ""})
    for vr in outs:
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr)})
    ET.indent(root, "  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "utf-8") + b"\n"


def _doc_html(spec: FmuSpec) -> str:
    e = html.escape
    rows = "\n".join(
        f"<tr><td><code>{e(v.name)}</code></td><td>{v.causality}</td>"
        f"<td>{FMI3_TYPES[v.type]}</td><td>{e(v.unit or '')}</td>"
        f"<td>{'' if v.start is None else e(_fmt(v.start))}</td><td>{e(v.description)}</td></tr>"
        for v in spec.variables)
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{e(spec.name)} (FMI 3.0)</title></head><body>
<h1>{e(spec.name)} (FMI 3.0 co-simulation): {e(spec.description)}</h1>
<p>dablib-fmi {e(__version__)}, built with pythonfmu3 {e(_pythonfmu3_version())}. The same
variables, units and numbers as the FMI 2.0 {e(spec.name)}.fmu. Host: a Python 3.10 or newer
with dablib-fmi {e(__version__)} installed; a refused parameter gives fmi3Error at
fmi3ExitInitializationMode with the reason in the log (docs/fmu.md, "FMI 3.0").</p>
<pre>fmpy simulate {e(spec.name)}.fmu --stop-time 10 --output-interval 1</pre>
<table><tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th>
<th>description</th></tr>
{rows}
</table></body></html>
"""


def _check_pythonfmu3_xml(spec: FmuSpec, xml: bytes) -> None:
    """pythonfmu3's own variable list must match the spec (names, order, causality)."""
    mv = ET.fromstring(xml).find("ModelVariables")
    got = [(el.get("name"), el.get("valueReference"), el.get("causality")) for el in mv]
    want = [(v.name, str(i), v.causality) for i, v in enumerate(spec.variables)]
    want.append(("time", str(len(spec.variables)), "independent"))
    if got != want:
        raise RuntimeError(f"{spec.name}: the FMI 3.0 slave registers other variables than "
                           f"FMUS describes:\n{got}\n!=\n{want}")


def _token(spec: FmuSpec, members: dict[str, bytes]) -> str:
    """instantiationToken from the FMU's sources: identical sources give the same token."""
    h = hashlib.sha256()
    h.update(model_description3(spec, "{TOKEN}"))
    for name in sorted(members):
        h.update(name.encode() + b"\0" + members[name])
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "dablib-fmi-fmi3:" + h.hexdigest())) + "}"


def _compile_shim3(work: Path) -> Path:
    """Compile fmu_src/dablib_fmi_shim3.c into ``work``."""
    src = FMU_SRC / SHIM3_SOURCE
    out = work / "shim3.so"
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise RuntimeError(f"dablib-fmi build --fmi 3 needs a C compiler for {src.name}: '{cc}' "
                           "not found (install gcc, or set CC)")
    cmd = [cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Wextra", "-o",
           str(out), str(src), "-ldl", "-lpthread"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {src.name} failed:\n{proc.stderr}")
    return out


def build_fmu3(spec: FmuSpec, out_dir: Path, work: Path, *, validate: bool = True,
               shim: Path | None = None) -> Path:
    """Build one FMI 3.0 FMU into ``out_dir`` (see the module docstring); returns its path."""
    from pythonfmu3 import FmuBuilder

    stage = work / f"{spec.name}-info"
    stage.mkdir(parents=True, exist_ok=True)
    info = stage / BUILD_INFO
    info.write_text(json.dumps({"model": spec.name, "version": __version__,
                                "digest": model_digest(), "fmi": "3.0",
                                "pythonfmu3": _pythonfmu3_version()}, indent=1) + "\n")
    script = FMU3_SRC / f"{spec.module}3.py"  # not the FMI 2.0 name: one Python, one module
    saved = list(sys.path)
    try:
        raw = Path(FmuBuilder.build_FMU(script, dest=work / spec.name, project_files=[info]))
    finally:
        sys.path[:] = saved
    with zipfile.ZipFile(raw) as zf:
        members = {n: zf.read(n) for n in zf.namelist() if not n.endswith("/")}
    _check_pythonfmu3_xml(spec, members.pop("modelDescription.xml"))
    # ship no binary that nothing here has tested (pythonfmu3's Windows/macOS wrappers; the
    # FMI 2.0 FMUs leave win64 out for the same reason, docs/fmu.md)
    members = {n: b for n, b in members.items()
               if not n.startswith("binaries/") or n.startswith(f"binaries/{PLATFORM}/")}
    so = f"binaries/{PLATFORM}/{spec.name}.so"
    if so not in members:
        raise RuntimeError(f"pythonfmu3 produced no {so}")
    if shim is not None:  # the shim in front, pythonfmu3's wrapper beside it
        members[f"binaries/{PLATFORM}/{INNER_LIB}"] = members.pop(so)
        members[so] = shim.read_bytes()
    members["documentation/index.html"] = _doc_html(spec).encode("utf-8")
    members["modelDescription.xml"] = model_description3(spec, _token(spec, members))
    return write_fmu(out_dir / f"{spec.name}.fmu", members, validate=validate)


def build_all3(out_dir: str | os.PathLike = "dist/fmi3", names: tuple[str, ...] | None = None,
               *, validate: bool = True) -> list[Path]:
    """Build the FMI 3.0 FMUs ``names`` (default :data:`FMI3_NAMES`) into ``out_dir``.

    Raises ``ValueError`` for a name outside :data:`FMI3_NAMES`, ``RuntimeError`` if a step
    fails or ``fmpy validate`` reports a problem.
    """
    names = FMI3_NAMES if names is None else tuple(names)
    for n in names:
        if n not in FMI3_NAMES:
            raise ValueError(f"no FMI 3.0 FMU {n!r}; FMI 3.0 FMUs: {', '.join(FMI3_NAMES)}")
    if not FMU3_SRC.is_dir():
        raise RuntimeError(f"dablib-fmi build --fmi 3 needs the slave sources in {FMU3_SRC} "
                           "(a source checkout of dablib-fmi)")
    out = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="dablib_fmi_build3_") as tmp:
        shim = _compile_shim3(Path(tmp))
        return [build_fmu3(FMUS[n], out, Path(tmp), validate=validate, shim=shim)
                for n in names]


def main(argv: list[str] | None = None) -> int:
    """``python build_fmu.py [--fmi 2|3] [--out DIR] [NAME ...]``: FMI 2.0 by default.

    ``--fmi 2`` is :func:`dablib_fmi.fmi.build.main` (default ``dist/``); ``--fmi 3`` builds
    the FMI 3.0 FMUs (default ``dist/fmi3/``).
    """
    from .build import main as main2

    ap = argparse.ArgumentParser(prog="build_fmu.py", add_help=False)
    ap.add_argument("--fmi", choices=("2", "3"), default="2")
    args, rest = ap.parse_known_args(argv)
    if args.fmi == "2":
        return main2(rest)
    ap3 = argparse.ArgumentParser(prog="build_fmu.py --fmi 3", description=__doc__.splitlines()[0])
    ap3.add_argument("--out", default="dist/fmi3", help="output folder (default: dist/fmi3)")
    ap3.add_argument("names", nargs="*", help=f"FMUs to build (default: {' '.join(FMI3_NAMES)})")
    args3 = ap3.parse_args(rest)
    try:
        paths = build_all3(args3.out, tuple(args3.names) or None)
    except (RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for p in paths:
        print(p)
    return 0
