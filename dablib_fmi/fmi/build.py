"""Build the dablib-fmi FMUs (ACT, ExtAct, ProcAct, DGen, the Example IV plant) with pythonfmu.

``build_all(out_dir)`` (also ``dablib-fmi build`` and ``python build_fmu.py``) builds each
slave of ``fmu_src/`` with pythonfmu and then rewrites the FMU:

* modelDescription.xml is written from :data:`dablib_fmi.fmi.variables.FMUS`: UnitDefinitions,
  unit/min/max/nominal, repr-exact start values, complete ModelStructure (Outputs and
  InitialUnknowns), a DefaultExperiment 0..1500 s with 1 s steps, generation tool and version,
  and a GUID derived from the sources (identical sources give the same GUID);
* binaries/linux64/<id>.so is the native shim ``fmu_src/dablib_fmi_shim.c`` (compiled here
  with the C compiler ``$CC`` or ``cc``) in front of pythonfmu's wrapper, which gives fmi2Error
  for refused parameters and always passes errors to the host's logger;
* resources/dablib_fmi_build.json records the dablib_fmi version and source digest: an FMU
  refuses to initialise when the installed dablib_fmi differs from the one it was built from;
* documentation/index.html describes the block, its variables and an example.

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
import sysconfig
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from dablib_fmi.digest import model_digest
from dablib_fmi.fmi.ssp import SSP_FMUS, write_example4_ssp
from dablib_fmi.fmi.ssp_faults import FAULT_FMUS, write_fault_sets
from dablib_fmi.fmi.variables import BUILD_INFO, DISPLAY_UNITS, FMUS, UNITS, FmuSpec
from dablib_fmi.io import write_zip
from dablib_fmi.version import __version__

__all__ = ["FMU_NAMES", "FMU_SRC", "build_all", "build_fmu", "model_description", "main"]

FMU_NAMES = tuple(FMUS)
#: The slave sources (a source checkout: fmu_src/ next to the package).
FMU_SRC = Path(__file__).resolve().parents[2] / "fmu_src"
SHIM_SOURCE = "dablib_fmi_shim.c"
INNER_LIB = "libpythonfmu-export.so"
#: DefaultExperiment of every FMU [s].
DEFAULT_EXPERIMENT = {"startTime": "0", "stopTime": "1500", "stepSize": "1"}
_LOG_CATEGORIES = (
    ("logStatusWarning", "Log messages with fmi2Warning status."),
    ("logStatusDiscard", "Log messages with fmi2Discard status."),
    ("logStatusError", "Log messages with fmi2Error status."),
    ("logStatusFatal", "Log messages with fmi2Fatal status."),
    ("logAll", "Log all messages."),
)


def _pythonfmu_version() -> str:
    import pythonfmu

    return pythonfmu.__version__


def _fmt(value: float | int | bool) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def model_description(spec: FmuSpec, guid: str) -> bytes:
    """modelDescription.xml of one FMU (FMI 2.0 co-simulation) as UTF-8 bytes."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": spec.name,
        "guid": guid,
        "description": spec.description,
        "author": "dablib-fmi",
        "version": __version__,
        "license": "BSD-3-Clause",
        "generationTool": f"dablib-fmi {__version__} (pythonfmu {_pythonfmu_version()})",
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0",
    })
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.name,
        "needsExecutionTool": "true",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    used = {v.unit for v in spec.variables if v.unit}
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
        sv = ET.SubElement(mv, "ScalarVariable", {
            "name": v.name, "valueReference": str(vr), "description": v.description,
            "causality": v.causality, "variability": v.fmi_variability,
        })
        attrs: dict[str, str] = {}
        if v.start is not None:
            attrs["start"] = _fmt(v.start)
        if v.unit:
            attrs["unit"] = v.unit
        for key in ("min", "max", "nominal"):
            value = getattr(v, key)
            if value is not None:
                attrs[key] = _fmt(value)
        ET.SubElement(sv, v.type, attrs)
    ms = ET.SubElement(root, "ModelStructure")
    outs = [i + 1 for i, v in enumerate(spec.variables) if v.causality == "output"]
    o = ET.SubElement(ms, "Outputs")
    for i in outs:  # outputs are computed in fmi2DoStep: no direct feed-through of inputs
        ET.SubElement(o, "Unknown", {"index": str(i), "dependencies": ""})
    iu = ET.SubElement(ms, "InitialUnknowns")
    for i in outs:
        ET.SubElement(iu, "Unknown", {"index": str(i)})
    ET.indent(root, "  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "utf-8") + b"\n"


def _doc_html(spec: FmuSpec) -> str:
    """documentation/index.html of one FMU."""
    e = html.escape
    rows = []
    for v in spec.variables:
        rng = "" if v.min is None and v.max is None else (
            f"{'' if v.min is None else _fmt(v.min)} .. {'' if v.max is None else _fmt(v.max)}")
        start = "" if v.start is None else _fmt(v.start)
        rows.append(f"<tr><td><code>{e(v.name)}</code></td><td>{v.causality}</td>"
                    f"<td>{v.type}</td><td>{e(v.unit or '')}</td><td>{e(start)}</td>"
                    f"<td>{e(rng)}</td><td>{e(v.description)}</td></tr>")
    if spec.block.startswith("plant:"):
        example = f"fmpy simulate {spec.name}.fmu --stop-time 10 --output-interval 0.01"
        what = ("An Example IV plant block (docs/example4.md). Inputs are held over each "
                "communication step; the outputs are evaluated in fmi2DoStep from them (no "
                "direct feed-through). Every communication step must be a multiple of the "
                "parameter step_size. The system is dist/Example4.ssp.")
    elif spec.block == "DGen":
        example = (f"fmpy simulate {spec.name}.fmu --start-values fault 13 mode 4 "
                   "--stop-time 1500 --output-interval 1 --output-file dgen.csv")
        what = ("DGen has no inputs. It drives the Act block with DGen's sine sources "
                "(evaluated at every Runge-Kutta stage) and one Step I fault scenario "
                "(fault, mode); the outputs CV ... T1_meas are held for 1 s (DGen's "
                "zero-order hold), f is the signed fault value.")
    else:
        example = (f"fmpy simulate {spec.name}.fmu --start-values fault 13 fault_start 10 "
                   "--stop-time 60 --output-interval 1 --output-file out.csv")
        what = ("Inputs are held over each communication step (FMI 2.0 co-simulation); the "
                "outputs are evaluated after every step with those inputs. Every "
                "communication step must be a multiple of the parameter step_size.")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(spec.name)} (dablib-fmi)</title>
<style>body{{font-family:sans-serif;max-width:70em}}td,th{{border:1px solid #ccc;
padding:2px 6px}}table{{border-collapse:collapse}}</style></head><body>
<h1>{e(spec.name)}: {e(spec.description)}</h1>
<p>dablib-fmi {e(__version__)}: a bit-exact Python re-implementation of the DAMADICS Actuator
Benchmark Library (DABLib v1.22). {e(what)}</p>
<h2>Host requirements</h2>
<p>A Python 3.10 or newer with <code>dablib-fmi {e(__version__)}</code> installed (the FMU
imports the model from it and refuses to initialise if another version is installed). In a
Python host (FMPy, libcosimpy, ecospy) nothing else is needed. A native host must find
libpython: set <code>DABLIB_FMI_LIBPYTHON</code> to it (default: the library of the Python the
FMU was built with) and <code>PYTHONPATH</code> to the site-packages that hold dablib-fmi.
Linux x86-64 only for the error-reporting shim; parameter errors are reported at
fmi2ExitInitializationMode with fmi2Error and a log message.</p>
<h2>Example</h2>
<pre>{e(example)}</pre>
<h2>Variables</h2>
<table><tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th>
<th>range</th><th>description</th></tr>
{chr(10).join(rows)}
</table></body></html>
"""


def _libpython() -> str:
    """Path of the running interpreter's shared libpython ('' for a static build)."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name and ".so" in name:
            path = os.path.join(libdir, name)
            if os.path.exists(path):
                return path
    return ""


def _compile_shim(work: Path) -> Path:
    """Compile fmu_src/dablib_fmi_shim.c into a shared library in ``work``."""
    src = FMU_SRC / SHIM_SOURCE
    out = work / "shim.so"
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise RuntimeError(f"dablib-fmi build needs a C compiler for {src.name}: '{cc}' not "
                           "found (install gcc, or set CC)")
    lib = _libpython().replace("\\", "\\\\").replace('"', '\\"')
    cmd = [cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Wextra",
           f'-DDABLIB_LIBPYTHON="{lib}"', "-o", str(out), str(src), "-ldl", "-lpthread"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {src.name} failed:\n{proc.stderr}")
    return out


def _pythonfmu_build(spec: FmuSpec, work: Path, info: Path) -> Path:
    """Run pythonfmu's builder on the slave (restoring sys.path afterwards)."""
    from pythonfmu import FmuBuilder

    script = FMU_SRC / f"{spec.module}.py"
    saved = list(sys.path)
    try:
        return Path(FmuBuilder.build_FMU(script, dest=work / spec.name, project_files=[info]))
    finally:
        sys.path[:] = saved


def _check_pythonfmu_xml(spec: FmuSpec, xml: bytes) -> None:
    """pythonfmu's own variable list must match the spec (names, order, causality)."""
    got = [(sv.get("name"), sv.get("valueReference"), sv.get("causality"))
           for sv in ET.fromstring(xml).iter("ScalarVariable")]
    want = [(v.name, str(i), v.causality) for i, v in enumerate(spec.variables)]
    if got != want:
        raise RuntimeError(f"{spec.name}: the slave registers other variables than FMUS "
                           f"describes:\n{got}\n!=\n{want}")


def _guid(spec: FmuSpec, members: dict[str, bytes]) -> str:
    """GUID from the FMU's sources: identical sources give the identical GUID."""
    h = hashlib.sha256()
    h.update(model_description(spec, "{GUID}"))
    h.update((FMU_SRC / SHIM_SOURCE).read_bytes())
    for name in sorted(members):
        if name.startswith(("resources/", "documentation/")):
            h.update(name.encode() + b"\0" + members[name])
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "dablib-fmi:" + h.hexdigest())) + "}"


def build_fmu(spec: FmuSpec, out_dir: Path, shim: Path, work: Path, *,
              validate: bool = True) -> Path:
    """Build one FMU into ``out_dir`` (see the module docstring); returns its path."""
    stage = work / f"{spec.name}-info"
    stage.mkdir(parents=True, exist_ok=True)
    info = stage / BUILD_INFO
    info.write_text(json.dumps({"model": spec.name, "version": __version__,
                                "digest": model_digest(),
                                "pythonfmu": _pythonfmu_version()}, indent=1) + "\n")
    raw = _pythonfmu_build(spec, work, info)
    with zipfile.ZipFile(raw) as zf:
        members = {n: zf.read(n) for n in zf.namelist() if not n.endswith("/")}
    _check_pythonfmu_xml(spec, members.pop("modelDescription.xml"))
    so = f"binaries/linux64/{spec.name}.so"
    if so not in members:
        raise RuntimeError(f"pythonfmu produced no {so}")
    members[f"binaries/linux64/{INNER_LIB}"] = members.pop(so)
    members[so] = shim.read_bytes()
    members["documentation/index.html"] = _doc_html(spec).encode("utf-8")
    members["modelDescription.xml"] = model_description(spec, _guid(spec, members))
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{spec.name}.fmu"
    write_zip(path, members, executable=("binaries/",))
    if validate:
        from fmpy.validation import validate_fmu

        problems = validate_fmu(str(path))
        if problems:
            path.unlink()
            raise RuntimeError(f"fmpy validate found problems in {path.name}:\n"
                               + "\n".join(problems))
    return path


def build_all(out_dir: str | os.PathLike = "dist", names: tuple[str, ...] | None = None, *,
              validate: bool = True) -> list[Path]:
    """Build the FMUs ``names`` (default all) into ``out_dir``.

    Returns the paths of the .fmu files, followed by ``Example4.ssp`` (:mod:`dablib_fmi.fmi.ssp`)
    when all the FMUs of the Example IV system were among ``names``, and the fault parameter
    sets ``faults/Example4-*.ssv`` (:mod:`dablib_fmi.fmi.ssp_faults`) when FGen was too.  Raises
    ``RuntimeError`` if a step fails or ``fmpy validate`` reports a problem, ``ValueError``
    for an unknown FMU name.
    """
    names = FMU_NAMES if names is None else tuple(names)
    for n in names:
        if n not in FMUS:
            raise ValueError(f"unknown FMU {n!r}; known: {', '.join(FMU_NAMES)}")
    if not (FMU_SRC / SHIM_SOURCE).exists():
        raise RuntimeError(f"dablib-fmi build needs the slave sources in {FMU_SRC} (a source "
                           "checkout of dablib-fmi)")
    out = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="dablib_fmi_build_") as tmp:
        work = Path(tmp)
        shim = _compile_shim(work)
        paths = [build_fmu(FMUS[n], out, shim, work, validate=validate) for n in names]

    if set(SSP_FMUS) <= set(names):  # every FMU of the Example IV system was built
        paths.append(write_example4_ssp(out / "Example4.ssp", out))
        if set(FAULT_FMUS) <= set(names):  # and its fault source: the fault parameter sets
            paths += write_fault_sets(out / "faults")
    return paths


def main(argv: list[str] | None = None) -> int:
    """``python -m dablib_fmi.fmi.build [--out DIR] [NAME ...]``."""
    ap = argparse.ArgumentParser(prog="build_fmu.py", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="dist", help="output folder (default: dist)")
    ap.add_argument("names", nargs="*", help=f"FMUs to build (default: {' '.join(FMU_NAMES)})")
    args = ap.parse_args(argv)
    try:
        paths = build_all(args.out, tuple(args.names) or None)
    except (RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

