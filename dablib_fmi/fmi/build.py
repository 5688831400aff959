"""Build the dablib-fmi FMUs (ACT, ExtAct, ProcAct, DGen, the Example IV plant) with pythonfmu.

``build_all(out_dir)`` (also ``dablib-fmi build`` and ``python build_fmu.py``) builds each
slave of ``fmu_src/`` with pythonfmu and then rewrites the FMU:

* modelDescription.xml is written from :data:`dablib_fmi.fmi.variables.FMUS`: UnitDefinitions,
  unit/min/max/nominal, repr-exact start values, complete ModelStructure (Outputs and
  InitialUnknowns), a DefaultExperiment 0..1500 s with 1 s steps, generation tool and version,
  and a GUID derived from the sources (identical sources give the same GUID);
* binaries/linux64/<id>.so is the native shim ``fmu_src/dablib_fmi_shim.c`` (compiled here
  with the C compiler ``$CC`` or ``cc``; it includes ``dablib_fmi_shim_common.h``, the code it
  shares with the FMI 3.0 shim, on its POSIX part) in front of pythonfmu's wrapper, which
  gives fmi2Error for refused parameters and always passes errors to the host's logger;
* binaries/win64/<id>.dll is the same shim for Windows (its Win32 part), cross-compiled with
  mingw-w64 (``$CC_WIN64``, default ``x86_64-w64-mingw32-gcc``) in front of pythonfmu's
  win64 wrapper, shipped beside it as ``pythonfmu-export.dll``.  Without that compiler the
  FMUs are Linux-only: the build says so in one line and in ``dablib_fmi_build.json``
  (``"platforms"``, ``"windows"``);
* resources/ carries the dablib_fmi sources the slaves need (:data:`BUNDLE`, the import
  closure of the slave modules: the model, the simulation and the FMI slave runtime, not the
  workbench) as the package folder
  ``_dablib_fmi_<digest>/``, the loader ``dablib_fmi_boot.py`` that imports it under that
  private name (interface.md §2.1), ``dablib_fmi_build.json`` (model, version, digest) and
  ``requirements.txt`` (the host's needs, pythonfmu's ``deploy`` convention);
* documentation/index.html describes the block, its host requirements, its variables and an
  example.

The FMI 3.0 build (:mod:`dablib_fmi.fmi.build3`) is this implementation too
(:func:`build_fmu` with the :class:`Flavour` ``FMI3``): the same resources/, documentation and
source-derived id, its own modelDescription, slaves and shim.

The build fails (``RuntimeError``) if ``fmpy validate`` reports any problem.
"""

from __future__ import annotations

import argparse
import hashlib
import html
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

from ..digest import FMU_ROOTS, import_closure, model_digest
from ..io import write_zip
from ..version import __version__
from .ssp import SSP_FMUS, write_example4_ssp
from .ssp_faults import FAULT_FMUS, write_fault_sets
from .variables import BUILD_INFO, DISPLAY_UNITS, FMUS, UNITS, FmuSpec

__all__ = ["BUNDLE", "FMI2", "FMU_NAMES", "FMU_SRC", "REQUIREMENTS", "Flavour", "build_all",
           "build_fmu", "bundle_digest", "bundle_files", "compile_shim", "compile_shim_windows",
           "model_description", "windows_compiler",
           "main", "stage_resources", "write_fmu"]

FMU_NAMES = tuple(FMUS)
SHIM_SOURCE = "dablib_fmi_shim.c"
#: The C code both shims include (libpython discovery, the resource path).
SHIM_HEADER = "dablib_fmi_shim_common.h"
#: Its platform parts (POSIX, Win32): every header a shim may include.
SHIM_HEADERS = (SHIM_HEADER, "dablib_fmi_shim_posix.h", "dablib_fmi_shim_win32.h")
BOOT_SOURCE = "dablib_fmi_boot.py"


def _find_fmu_src() -> Path:
    """fmu_src/ of a source checkout, else the copy a wheel installs as ``dablib_fmi_fmu_src``."""
    checkout = Path(__file__).resolve().parents[2] / "fmu_src"
    if (checkout / SHIM_SOURCE).exists():
        return checkout
    spec = importlib.util.find_spec("dablib_fmi_fmu_src")
    if spec is not None and spec.submodule_search_locations:
        return Path(list(spec.submodule_search_locations)[0])
    return checkout


#: The slave sources, the loader and the native shim (fmu_src/ at the top of the project,
#: installed by a wheel as the data package ``dablib_fmi_fmu_src``).
FMU_SRC = _find_fmu_src()
#: The modules of the dablib_fmi package an FMU carries (paths relative to the package): the
#: import closure of the slave modules (:data:`dablib_fmi.digest.FMU_ROOTS`).
BUNDLE = tuple(import_closure(FMU_ROOTS))
#: resources/requirements.txt of every FMU: what the host's Python needs (interface.md §2.1).
REQUIREMENTS = "numpy>=1.24\nnumba>=0.59\n"
_PKG_DIR = Path(__file__).resolve().parents[1]
INNER_LIB = "libpythonfmu-export.so"
#: The pythonfmu wrapper's name beside the Windows shim.
INNER_DLL = "pythonfmu-export.dll"
#: The mingw-w64 C compiler for the Windows shims (``$CC_WIN64`` overrides it).
CC_WIN64 = "x86_64-w64-mingw32-gcc"
#: The Windows binaries folder beside each Linux one (FMI 2.0, FMI 3.0).
WINDOWS_PLATFORM = {"linux64": "win64", "x86_64-linux": "x86_64-windows"}
#: DefaultExperiment of every FMU [s].
DEFAULT_EXPERIMENT = {"startTime": "0", "stopTime": "1500", "stepSize": "1"}
_LOG_STATUSES = ("Warning", "Discard", "Error", "Fatal")


def _boot():
    """The FMU loader module fmu_src/dablib_fmi_boot.py (its digest function is the FMU's)."""
    spec = importlib.util.spec_from_file_location("_dablib_fmi_boot_build", FMU_SRC / BOOT_SOURCE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def bundle_files() -> dict[str, bytes]:
    """The package sources an FMU carries, ``{path relative to dablib_fmi/: bytes}``."""
    return {rel: (_PKG_DIR / rel).read_bytes() for rel in BUNDLE}


def bundle_digest() -> str:
    """Digest of :func:`bundle_files` (``dablib_fmi_boot.digest_of``): names the bundled copy.

    Not :func:`dablib_fmi.digest.model_digest` (recorded beside it in the build information):
    this one covers exactly the files the FMU carries."""
    return _boot().digest_of(bundle_files())


def fmt(value: float | int | bool) -> str:
    """A start/min/max value as modelDescription.xml writes it (floats repr-exact)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def description_root(spec: FmuSpec, flavour: Flavour, ident: dict[str, str],
                     **extra: str) -> ET.Element:
    """The fmiModelDescription element: version, name, ``ident`` (FMI 2.0 guid, FMI 3.0
    instantiationToken), description, author, version, licence, generation tool."""
    return ET.Element("fmiModelDescription", {
        "fmiVersion": f"{flavour.fmi}.0", "modelName": spec.name, **ident,
        "description": spec.description, "author": "dablib-fmi", "version": __version__,
        "license": "BSD-3-Clause",
        "generationTool": f"dablib-fmi {__version__} ({flavour.library} {flavour.version()})",
        "variableNamingConvention": "structured", **extra})


def add_units_and_categories(root: ET.Element, spec: FmuSpec, fmi: str,
                             extra_units: set[str] = frozenset()) -> None:
    """UnitDefinitions (the units ``spec`` uses, with display units), LogCategories and the
    DefaultExperiment of a modelDescription.xml (``fmi``: ``"fmi2"`` or ``"fmi3"``)."""
    used = {v.unit for v in spec.variables if v.unit} | set(extra_units)
    units = ET.SubElement(root, "UnitDefinitions")
    for name, base in UNITS.items():
        if name in used:
            u = ET.SubElement(units, "Unit", {"name": name})
            ET.SubElement(u, "BaseUnit", base)
            for dname, factor in DISPLAY_UNITS.get(name, ()):
                ET.SubElement(u, "DisplayUnit", {"name": dname, "factor": factor})
    cats = ET.SubElement(root, "LogCategories")
    for status in _LOG_STATUSES:
        ET.SubElement(cats, "Category", {"name": f"logStatus{status}",
                                         "description": f"Log messages with {fmi}{status} "
                                                        "status."})
    ET.SubElement(cats, "Category", {"name": "logAll", "description": "Log all messages."})
    ET.SubElement(root, "DefaultExperiment", DEFAULT_EXPERIMENT)


def value_attributes(v) -> dict[str, str]:
    """start, unit, min, max, nominal of one variable (repr-exact numbers), where it has them."""
    attrs: dict[str, str] = {}
    if v.start is not None:
        attrs["start"] = fmt(v.start)
    if v.unit:
        attrs["unit"] = v.unit
    for key in ("min", "max", "nominal"):
        value = getattr(v, key)
        if value is not None:
            attrs[key] = fmt(value)
    return attrs


def finish_xml(root: ET.Element) -> bytes:
    """The modelDescription.xml text of ``root`` (indented, UTF-8)."""
    ET.indent(root, "  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "utf-8") + b"\n"


def model_description(spec: FmuSpec, guid: str) -> bytes:
    """modelDescription.xml of one FMU (FMI 2.0 co-simulation) as UTF-8 bytes."""
    root = description_root(spec, FMI2, {"guid": guid}, numberOfEventIndicators="0")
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
    add_units_and_categories(root, spec, "fmi2")
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(spec.variables):
        sv = ET.SubElement(mv, "ScalarVariable", {
            "name": v.name, "valueReference": str(vr), "description": v.description,
            "causality": v.causality, "variability": v.fmi_variability,
        })
        ET.SubElement(sv, v.type, value_attributes(v))
    ms = ET.SubElement(root, "ModelStructure")
    outs = [i + 1 for i, v in enumerate(spec.variables) if v.causality == "output"]
    o = ET.SubElement(ms, "Outputs")
    for i in outs:  # outputs are computed in fmi2DoStep: no direct feed-through of inputs
        ET.SubElement(o, "Unknown", {"index": str(i), "dependencies": ""})
    iu = ET.SubElement(ms, "InitialUnknowns")
    for i in outs:
        ET.SubElement(iu, "Unknown", {"index": str(i)})
    return finish_xml(root)


def _doc_html(spec: FmuSpec, flavour: Flavour, windows: bool = False) -> str:
    """documentation/index.html of one FMU (``windows``: it carries the Windows binaries)."""
    platforms = "Linux x86-64 and Windows x86-64" if windows else "Linux x86-64"
    e = html.escape
    fmi = f"fmi{flavour.fmi}"
    rows = []
    for v in spec.variables:
        rng = "" if v.min is None and v.max is None else (
            f"{'' if v.min is None else fmt(v.min)} .. {'' if v.max is None else fmt(v.max)}")
        start = "" if v.start is None else fmt(v.start)
        rows.append(f"<tr><td><code>{e(v.name)}</code></td><td>{v.causality}</td>"
                    f"<td>{flavour.types.get(v.type, v.type)}</td><td>{e(v.unit or '')}</td>"
                    f"<td>{e(start)}</td><td>{e(rng)}</td><td>{e(v.description)}</td></tr>")
    if spec.block.startswith("plant:"):
        example = f"fmpy simulate {spec.name}.fmu --stop-time 10 --output-interval 0.01"
        what = ("An Example IV plant block (docs/example4.md). Inputs are held over each "
                f"communication step; the outputs are evaluated in {fmi}DoStep from them (no "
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
        what = (f"Inputs are held over each communication step (FMI {flavour.fmi}.0 "
                "co-simulation); the outputs are evaluated after every step with those "
                "inputs. Every communication step must be a multiple of the parameter "
                "step_size.")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(spec.name)} (dablib-fmi)</title>
<style>body{{font-family:sans-serif;max-width:70em}}td,th{{border:1px solid #ccc;
padding:2px 6px}}table{{border-collapse:collapse}}</style></head><body>
<h1>{e(spec.name)} (FMI {flavour.fmi}.0 co-simulation): {e(spec.description)}</h1>
<p>dablib-fmi {e(__version__)}: a bit-exact Python re-implementation of the DAMADICS Actuator
Benchmark Library (DABLib v1.22), built with {flavour.library}. {e(what)}</p>
<h2>Host requirements</h2>
<p>CPython 3.10 or newer with the packages of <code>resources/requirements.txt</code>:
{e(", ".join(REQUIREMENTS.split()))} (numba for speed: without it the model runs interpreted,
much slower, and the FMU logs a warning). Install them with
<code>python3 -m pip install numpy numba</code>
(or <code>{flavour.library} deploy -f {e(spec.name)}.fmu</code>).
The FMU carries the dablib-fmi {e(__version__)} model sources it was built from: no
dablib-fmi install and no source checkout are needed. On first use the sources are copied
once into <code>~/.cache/dablib-fmi/models/</code> (<code>$XDG_CACHE_HOME</code> if set), so
that numba's compiled kernels are reused from the second instantiation on. Native (C/C++)
hosts load libpython themselves (see docs/fmu.md of dablib-fmi; <code>DABLIB_FMI_LIBPYTHON</code>
overrides it). {platforms}. Parameter errors are reported at {fmi}ExitInitializationMode with
{fmi}Error and a log message.</p>
<h2>Example</h2>
<pre>{e(example)}</pre>
<h2>Variables</h2>
<table><tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th>
<th>range</th><th>description</th></tr>
{chr(10).join(rows)}
</table></body></html>
"""


def compile_shim(work: Path, source: str = SHIM_SOURCE) -> Path:
    """Compile the shim ``fmu_src/<source>`` (with the header it includes) into ``work``."""
    src = FMU_SRC / source
    out = work / (Path(source).stem + ".so")
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise RuntimeError(f"dablib-fmi build needs a C compiler for {src.name}: '{cc}' not "
                           "found (install gcc, or set CC)")
    # no path of this machine in the binary: it finds libpython at run time, and is
    # compiled from its own folder and stripped (no source file name in a symbol table)
    cmd = [cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Wextra", "-s",
           "-o", str(out), src.name, "-ldl", "-lpthread", "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=src.parent)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {src.name} failed:\n{proc.stderr}")
    return out


def windows_compiler() -> str | None:
    """The mingw-w64 compiler for the Windows shims (``$CC_WIN64`` or
    ``x86_64-w64-mingw32-gcc``), or None if there is none."""
    return shutil.which(os.environ.get("CC_WIN64") or CC_WIN64)


def compile_shim_windows(work: Path, source: str = SHIM_SOURCE) -> Path | None:
    """The shim ``fmu_src/<source>`` cross-compiled for Windows x86-64 into ``work`` (once per
    folder), or None without a mingw-w64 compiler.  winpthreads and libgcc are linked
    statically: the DLL needs only KERNEL32, ADVAPI32 and msvcrt."""
    out = work / (Path(source).stem + ".dll")
    if out.exists():
        return out
    cc = windows_compiler()
    if cc is None:
        return None
    src = FMU_SRC / source
    cmd = [cc, "-shared", "-O2", "-Wall", "-Wextra", "-s", "-o", str(out), src.name,
           "-static", "-static-libgcc", "-lpthread", "-lpsapi"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=src.parent)
    if proc.returncode != 0:
        raise RuntimeError(f"cross-compiling {src.name} for Windows with {cc} failed:\n"
                           f"{proc.stderr}")
    return out


_SAID_LINUX_ONLY = False


def _windows_info(dll: Path | None) -> dict:
    """What ``dablib_fmi_build.json`` records about the platforms (and says once per process
    when the FMUs are Linux-only)."""
    global _SAID_LINUX_ONLY
    if dll is not None:
        return {"platforms": ["linux", "windows"]}
    why = (f"no mingw-w64 compiler ({os.environ.get('CC_WIN64') or CC_WIN64} not found; set "
           "CC_WIN64): Linux-only FMUs")
    if not _SAID_LINUX_ONLY:
        print(f"dablib-fmi build: {why}", file=sys.stderr)
        _SAID_LINUX_ONLY = True
    return {"platforms": ["linux"], "windows": f"not built: {why}"}


def _registered2(xml: bytes) -> list[tuple]:
    """(name, value reference, causality) of the variables in pythonfmu's modelDescription."""
    return [(sv.get("name"), sv.get("valueReference"), sv.get("causality"))
            for sv in ET.fromstring(xml).iter("ScalarVariable")]


@dataclass(frozen=True)
class Flavour:
    """What differs between the FMI 2.0 and the FMI 3.0 build of an FMU."""

    fmi: str  #: "2" or "3"
    library: str  #: the pythonfmu package that builds it
    slaves: Path  #: the folder of the slave modules
    suffix: str  #: of the slave module names (one Python, one module per name)
    platform: str  #: the binaries/ folder of the shim
    shim: str  #: the shim source in fmu_src/
    model_description: Callable[[FmuSpec, str], bytes]
    registered: Callable[[bytes], list[tuple]]  #: the variables the library saw
    extra: tuple[tuple[str, str], ...] = ()  #: (name, causality) registered after the table
    types: dict[str, str] = field(default_factory=dict)  #: type names for the documentation

    def version(self) -> str:
        return str(importlib.import_module(self.library).__version__)

    @property
    def windows(self) -> str:
        """The binaries/ folder of the Windows shim beside :attr:`platform`."""
        return WINDOWS_PLATFORM[self.platform]


FMI2 = Flavour("2", "pythonfmu", FMU_SRC, "", "linux64", SHIM_SOURCE, model_description,
               _registered2)


def stage_resources(spec: FmuSpec, stage: Path, **info) -> list[Path]:
    """Write what resources/ of an FMU carries beside the slave into ``stage``: the bundled
    package ``_dablib_fmi_<digest>/`` (:func:`bundle_files`), ``dablib_fmi_build.json`` (model,
    version, digest, model digest and ``info``) and ``requirements.txt``; returns them with
    the loader ``dablib_fmi_boot.py``, as the builder's project files.  The FMI 2.0 and FMI 3.0
    FMUs carry the same bundle (one digest, one copy in the user cache)."""
    stage.mkdir(parents=True, exist_ok=True)
    boot = _boot()
    files = bundle_files()
    digest = boot.digest_of(files)
    bundle = stage / f"{boot.BUNDLE_PREFIX}{digest}"
    for rel, data in files.items():
        (bundle / rel).parent.mkdir(parents=True, exist_ok=True)
        (bundle / rel).write_bytes(data)
    if boot.bundle_digest(str(bundle)) != digest:
        raise RuntimeError(f"the bundled sources in {bundle} do not have the digest {digest}")
    meta = stage / BUILD_INFO
    meta.write_text(json.dumps({"model": spec.name, "version": __version__, "digest": digest,
                                "model_digest": model_digest(), **info}, indent=1) + "\n")
    req = stage / "requirements.txt"
    req.write_text(REQUIREMENTS)
    return [meta, req, FMU_SRC / BOOT_SOURCE, bundle]


def _library_build(spec: FmuSpec, flavour: Flavour, work: Path, project_files: list[Path],
                   windows: bool = False) -> dict[str, bytes]:
    """Run the library's builder on the slave (restoring sys.path); the FMU's files, without
    the binaries of other platforms than Linux (and Windows with ``windows``; nothing here
    tests the others: docs/fmu.md)."""
    builder = importlib.import_module(flavour.library).FmuBuilder
    script = flavour.slaves / f"{spec.module}{flavour.suffix}.py"
    saved = list(sys.path)
    try:
        raw = Path(builder.build_FMU(script, dest=work / f"{spec.name}-fmi{flavour.fmi}",
                                     project_files=project_files))
    finally:
        sys.path[:] = saved
    with zipfile.ZipFile(raw) as zf:
        return {n: zf.read(n) for n in zf.namelist() if not n.endswith("/") and (
            not n.startswith("binaries/") or n.startswith(f"binaries/{flavour.platform}/")
            or (windows and n.startswith(f"binaries/{flavour.windows}/")))}


def _source_uuid(spec: FmuSpec, flavour: Flavour, members: dict[str, bytes]) -> str:
    """GUID / instantiationToken from the FMU's sources: identical sources, identical id."""
    h = hashlib.sha256()
    h.update(flavour.model_description(spec, "{GUID}"))
    for name in (flavour.shim, *SHIM_HEADERS):
        path = FMU_SRC / name
        h.update(path.read_bytes() if path.exists() else b"")
    for name in sorted(members):
        if name.startswith(("resources/", "documentation/")):
            h.update(name.encode() + b"\0" + members[name])
    space = "dablib-fmi:" if flavour.fmi == "2" else f"dablib-fmi-fmi{flavour.fmi}:"
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, space + h.hexdigest())) + "}"


def build_fmu(spec: FmuSpec, out_dir: Path, shim: Path, work: Path, *,
              validate: bool = True, flavour: Flavour = FMI2) -> Path:
    """Build one FMU into ``out_dir`` (see the module docstring); returns its path."""
    dll = compile_shim_windows(work, flavour.shim)
    project = stage_resources(spec, work / f"{spec.name}-fmi{flavour.fmi}-info",
                              **{flavour.library: flavour.version()}, **_windows_info(dll))
    members = _library_build(spec, flavour, work, project, windows=dll is not None)
    got = flavour.registered(members.pop("modelDescription.xml"))
    want = [(v.name, str(i), v.causality) for i, v in enumerate(spec.variables)]
    want += [(n, str(len(want) + i), c) for i, (n, c) in enumerate(flavour.extra)]
    if got != want:
        raise RuntimeError(f"{spec.name}: the FMI {flavour.fmi}.0 slave registers other "
                           f"variables than FMUS describes:\n{got}\n!=\n{want}")
    so = f"binaries/{flavour.platform}/{spec.name}.so"
    if so not in members:
        raise RuntimeError(f"{flavour.library} produced no {so}")
    members[f"binaries/{flavour.platform}/{INNER_LIB}"] = members.pop(so)
    members[so] = shim.read_bytes()  # the shim in front, the library's wrapper beside it
    if dll is not None:
        win = f"binaries/{flavour.windows}/{spec.name}.dll"
        if win not in members:
            raise RuntimeError(f"{flavour.library} produced no {win}")
        members[f"binaries/{flavour.windows}/{INNER_DLL}"] = members.pop(win)
        members[win] = dll.read_bytes()
    members["documentation/index.html"] = _doc_html(spec, flavour, dll is not None).encode("utf-8")
    members["modelDescription.xml"] = flavour.model_description(
        spec, _source_uuid(spec, flavour, members))
    return write_fmu(out_dir / f"{spec.name}.fmu", members, validate=validate)


def write_fmu(path: Path, members: dict[str, bytes], *, validate: bool = True) -> Path:
    """Write the FMU archive (binaries executable); with ``validate``, remove it again and raise
    RuntimeError if ``fmpy validate`` reports any problem.  Shared by the FMI 2.0 and 3.0 builds."""
    path.parent.mkdir(parents=True, exist_ok=True)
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
        raise RuntimeError(f"dablib-fmi build needs the slave sources in {FMU_SRC} (fmu_src/ "
                           "of a checkout, or the dablib_fmi_fmu_src package of a wheel)")
    out = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="dablib_fmi_build_") as tmp:
        work = Path(tmp)
        shim = compile_shim(work)
        paths = [build_fmu(FMUS[n], out, shim, work, validate=validate) for n in names]

    if set(SSP_FMUS) <= set(names):  # every FMU of the Example IV system was built
        paths.append(write_example4_ssp(out / "Example4.ssp", out))
        if set(FAULT_FMUS) <= set(names):  # and its fault source: the fault parameter sets
            paths += write_fault_sets(out / "faults")
    return paths


def main(argv: list[str] | None = None, *, builder: Callable[..., list[Path]] | None = None,
         out: str = "dist", names: tuple[str, ...] = FMU_NAMES,
         prog: str = "build_fmu.py") -> int:
    """``python -m dablib_fmi.fmi.build [--out DIR] [NAME ...]``: :func:`build_all` into
    ``out`` by default; the FMI 3.0 build (:func:`dablib_fmi.fmi.build3.main`) passes its
    ``builder``, default folder and names."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=out, help=f"output folder (default: {out})")
    ap.add_argument("names", nargs="*", help=f"FMUs to build (default: {' '.join(names)})")
    args = ap.parse_args(argv)
    try:
        paths = (builder or build_all)(args.out, tuple(args.names) or None)
    except (RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

