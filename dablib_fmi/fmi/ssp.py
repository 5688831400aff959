"""Example IV as an SSP 1.0 system (``Example4.ssp``) and its runs by third-party masters.

:func:`write_example4_ssp` writes ``SystemStructure.ssd`` (SSP 1.0) and the FMUs it uses
(``resources/*.fmu``) into one ``.ssp`` archive; ``dablib-fmi build`` calls it.  The wiring
(:data:`COMPONENTS`, :data:`CONNECTIONS`) mirrors ``SimpleProcess_ExampleIV.mdl`` (examples.md
§4, docs/example4.md): one ProcTran FMU instance per transducer, with the Example IV seeds and
spans as inline parameter bindings, and the fault source FGen (NO FAULT unless a scenario is
given) wired to the blocks that use each fault (:data:`FAULT_CONNECTIONS`).

fmpy.ssp parses SSD parameter bindings but applies none of them (``simulate_ssp`` applies only
the ``parameter_set`` it is given).  So every component whose bound values differ from its
FMU's start values gets an **instance FMU** of its own, ``resources/instances/<name>.fmu``:
the FMU with those values as its start values (modelDescription.xml, and the build
information the slave takes them from; its own GUID).  :func:`check_ssp` refuses an archive
in which a binding differs from its FMU's start value.  The system then runs as bound in any
master, whether it applies the bindings (libcosim) or not (plain fmpy.ssp).

Masters (both fixed-step Jacobi: every FMU steps with the inputs of the previous
communication point):

* :func:`run_fmpy` - ``fmpy.ssp.simulation.simulate_ssp``, with the inline bindings also passed
  as its ``parameter_set`` (the same values; ``noise=False`` overrides EN there);
* :func:`run_libcosim` - libcosimpy's ``CosimExecution.from_ssp_file`` (libcosim's own SSP
  loader, which applies the bindings), in a child process by default.

:func:`check_ssp` validates an archive against its FMUs (missing FMU, unknown variable,
wrong causality, mismatched units, a binding its FMU does not start with) and raises
:class:`SspError` naming the culprit.
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from ..io import write_zip
from ..model.faults import PROCACT_FAULTS
from ..sim.example4 import TRANSDUCERS
from ..version import __version__
from .variables import BUILD_INFO, UNITS, signed32

__all__ = ["SspError", "COMPONENTS", "CONNECTIONS", "FAULT_CONNECTIONS", "SSP_FMUS",
           "SIGNALS", "COMM_STEP", "INSTANCE_DIR", "instance_fmu", "write_example4_ssp",
           "check_ssp", "run_fmpy", "run_libcosim"]

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
#: The reference communication step of the masters [s] (4 DABLib steps).
COMM_STEP = 0.01


class SspError(ValueError):
    """An SSP archive that does not match its FMUs (the message names the file or variable)."""


#: component name -> (FMU model, {parameter: value}).  Names are never prefixes of each other
#: (fmpy matches parameters by name prefix).
COMPONENTS: dict[str, tuple[str, dict[str, float | int]]] = {
    "Faults": ("ProcFaults", {"T1": 43.0, "Pz": 600000.0}),
    "Pipes": ("Pipes", {"P0": 3.5e6}),
    "Tank": ("Tank", {"area": 20.0, "h0": 0.9, "outflow_coefficient": 0.0013, "h_max": 2.0}),
    "Controller": ("Controller", {"SP": 0.5, "gain": 100.0, "time_constant": 0.5}),
    "ProcAct": ("ProcAct", {}),
    "ProcBV": ("ProcBV", {}),
    **{f"{n}_tran": ("ProcTran", {"scale": span, "seed": signed32(seed), "EN": 1,
                                  "fault": fault})
       for n, (span, seed, fault) in TRANSDUCERS.items()},
    "FGen": ("FGen", {}),  # the fault source: NO FAULT (FGen.fmu's defaults) unless a scenario
}
#: Where the instance FMUs of the components with their own start values are (see above).
INSTANCE_DIR = "resources/instances"
#: (start component, output) -> (end component, input).
CONNECTIONS: tuple[tuple[str, str, str, str], ...] = (
    ("Faults", "T1f", "ProcAct", "T1"), ("Faults", "T1f", "ProcBV", "T1"),
    ("Faults", "T1f", "T1_tran", "x"), ("Faults", "Pzf", "ProcAct", "Pz"),
    ("Faults", "Xb", "ProcBV", "Xb"),
    ("Pipes", "P1", "ProcAct", "P1"), ("Pipes", "P1", "ProcBV", "P1"),
    ("Pipes", "P1", "P1_tran", "x"), ("Pipes", "P2", "ProcAct", "P2"),
    ("Pipes", "P2", "ProcBV", "P2"), ("Pipes", "P2", "P2_tran", "x"),
    ("Controller", "CV", "CV_tran", "x"), ("CV_tran", "y", "ProcAct", "CV"),
    ("ProcAct", "Fv", "Tank", "Fv"), ("ProcBV", "Fv3", "Tank", "Fv3"),
    ("ProcAct", "X_meas", "X_tran", "x"), ("ProcAct", "Pz_meas", "Pz_tran", "x"),
    ("ProcAct", "CVI_meas", "CVI_tran", "x"), ("ProcAct", "Ps_meas", "Ps_tran", "x"),
    ("Tank", "h", "PV_tran", "x"), ("Tank", "h", "Pipes", "h"),
    ("Tank", "F", "F_tran", "x"), ("Tank", "F", "Pipes", "F"),
    ("PV_tran", "y", "Controller", "PV"),
)
#: The fault source of a fault scenario (write_example4_ssp(..., fault=...)): FGen.f[i] to
#: every block that uses f_i, as DABLib's FSel vector feeds every process block: ProcAct the
#: faults it takes (:data:`~dablib_fmi.model.faults.PROCACT_FAULTS`, blocks.md §15.1),
#: Proc_f7/f16/f18 (ProcFaults) and the F' transducer's sensor fault f19.  Nothing in
#: Example IV uses f17 (no Proc_f17 block).
FAULT_CONNECTIONS: tuple[tuple[str, str, str, str], ...] = (
    *(("FGen", f"f[{i}]", "ProcAct", f"f[{i}]") for i in PROCACT_FAULTS),
    *(("FGen", f"f[{i}]", "Faults", f"f[{i}]") for i in (7, 16, 18)),
    ("FGen", "f[19]", "F_tran", "f[19]"),
)
#: The FMUs the system needs.
SSP_FMUS: tuple[str, ...] = tuple(dict.fromkeys(m for m, _ in COMPONENTS.values()))
#: Recorded signals: result field -> (component, variable); fields as in example4.COLUMNS.
SIGNALS: dict[str, tuple[str, str]] = {
    "CV": ("Controller", "CV"), "CV_noisy": ("CV_tran", "y"), "X_meas": ("X_tran", "y"),
    "F_meas": ("F_tran", "y"), "PV_meas": ("PV_tran", "y"), "h": ("Tank", "h"),
    "F": ("Tank", "F"), "Fv": ("ProcAct", "Fv"), "Fv3": ("ProcBV", "Fv3"),
    "P1": ("Pipes", "P1"), "P2": ("Pipes", "P2"),
}


def _fmu_variables(fmu: Path | str, label: str) -> dict:
    from fmpy import read_model_description

    try:
        md = read_model_description(str(fmu), validate=False)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is reported the same way
        raise SspError(f"{label}: cannot read FMU {fmu}: {exc}") from None
    return {v.name: v for v in md.modelVariables}


def _connector_kinds(components: dict = COMPONENTS,
                     connections: tuple = CONNECTIONS) -> dict[tuple[str, str], str]:
    kinds: dict[tuple[str, str], str] = {}
    for a, va, b, vb in connections:
        kinds[(a, va)] = "output"
        kinds[(b, vb)] = "input"
    for c, v in SIGNALS.values():  # recorded outputs are connectors even when unwired
        kinds[(c, v)] = "output"
    for name in components:
        if name.endswith("_tran"):
            kinds[(name, "y")] = "output"  # the FDI bus: every measurement
    return kinds


def _ssd(fmu_vars: dict[str, dict], sources: dict[str, str], components: dict = COMPONENTS,
         connections: tuple = CONNECTIONS, description: str = "") -> bytes:
    for p, u in NS.items():
        ET.register_namespace(p, u)
    q = {p: (lambda t, u=u: f"{{{u}}}{t}") for p, u in NS.items()}
    ssd, ssc, ssv = q["ssd"], q["ssc"], q["ssv"]
    root = ET.Element(ssd("SystemStructureDescription"), {
        "version": "1.0", "name": "Example4", "generationTool": f"dablib-fmi {__version__}"})
    system = ET.SubElement(root, ssd("System"), {
        "name": "Example4", "description": "DABLib Example IV: tank level control loop with "
        "ProcAct, ProcBV, ProcTran and Proc_f7/f16/f18 (examples.md section 4)"
        + description})
    elements = ET.SubElement(system, ssd("Elements"))
    kinds = _connector_kinds(components, connections)
    used_units: set[str] = set()
    for name, (model, params) in components.items():
        comp = ET.SubElement(elements, ssd("Component"), {
            "name": name, "type": "application/x-fmu-sharedlibrary",
            "source": sources[name]})
        conns = ET.SubElement(comp, ssd("Connectors"))
        for (c, var), kind in kinds.items():
            if c != name:
                continue
            unit = getattr(fmu_vars[model][var], "unit", None)
            el = ET.SubElement(conns, ssd("Connector"), {"name": var, "kind": kind})
            ET.SubElement(el, ssc("Real"), {"unit": unit} if unit else {})
            if unit:
                used_units.add(unit)
        if params:
            pb = ET.SubElement(ET.SubElement(comp, ssd("ParameterBindings")),
                               ssd("ParameterBinding"))
            ps = ET.SubElement(ET.SubElement(pb, ssd("ParameterValues")), ssv("ParameterSet"),
                               {"version": "1.0", "name": name})
            plist = ET.SubElement(ps, ssv("Parameters"))
            for pname, value in params.items():
                p = ET.SubElement(plist, ssv("Parameter"), {"name": pname})
                if isinstance(value, int):
                    ET.SubElement(p, ssv("Integer"), {"value": str(value)})
                else:
                    ET.SubElement(p, ssv("Real"), {"value": repr(float(value))})
    conn_el = ET.SubElement(system, ssd("Connections"))
    for a, va, b, vb in connections:
        ET.SubElement(conn_el, ssd("Connection"), {
            "startElement": a, "startConnector": va, "endElement": b, "endConnector": vb})
    units = ET.SubElement(root, ssd("Units"))
    for uname in sorted(used_units):
        u = ET.SubElement(units, ssc("Unit"), {"name": uname})
        ET.SubElement(u, ssc("BaseUnit"), UNITS[uname])
    ET.SubElement(root, ssd("DefaultExperiment"), {"startTime": "0.0", "stopTime": "150.0"})
    ET.indent(root, "  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "utf-8") + b"\n"


def _start_values(fmu_vars: dict, params: dict[str, float | int]) -> dict[str, float | int]:
    """The bound values of ``params`` that differ from the FMU's start values."""
    out = {}
    for pname, value in params.items():
        v = fmu_vars[pname]
        start = None if v.start is None else (int(v.start) if v.type == "Integer"
                                              else float(v.start))
        if start != value or type(start) is not type(value):
            out[pname] = value
    return out


def _xml_value(value: float | int) -> str:
    """A start value as modelDescription.xml and the SSD write it (floats repr-exact)."""
    return str(value) if isinstance(value, int) else repr(float(value))


def instance_fmu(fmu: bytes, component: str, start: dict[str, float | int]) -> bytes:
    """The FMU ``fmu`` (bytes) as the instance ``component`` with the start values ``start``.

    modelDescription.xml declares them (and a GUID of its own, derived from the FMU's GUID and
    ``start``); the build information (``resources/dablib_fmi_build.json``: ``instance``,
    ``start``) gives them to the slave (:meth:`dablib_fmi.fmi.logic.SlaveLogic._instance_start`),
    and documentation/index.html says so.  Everything else is the FMU's, byte for byte.
    """
    with zipfile.ZipFile(io.BytesIO(fmu)) as zf:
        members = {n: zf.read(n) for n in zf.namelist() if not n.endswith("/")}
    root = ET.fromstring(members["modelDescription.xml"])
    guid = root.get("guid", "")
    key = json.dumps({"guid": guid, "start": start}, sort_keys=True)
    root.set("guid", "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "dablib-fmi-instance:" + key)) + "}")
    found = set()
    for sv in root.iter("ScalarVariable"):
        name = sv.get("name")
        if name in start:
            (typed,) = list(sv)
            lo, hi = typed.get("min"), typed.get("max")
            conv = int if typed.tag == "Integer" else float
            if sv.get("causality") != "parameter" or (lo is not None and start[name] < conv(lo)) \
                    or (hi is not None and start[name] > conv(hi)):
                raise SspError(f"component {component!r}: {name} = {start[name]!r} is not a "
                               f"parameter value of {root.get('modelName')} "
                               f"({lo or '-inf'} .. {hi or 'inf'})")
            typed.set("start", _xml_value(start[name]))
            found.add(name)
    if found != set(start):
        raise SspError(f"component {component!r}: its FMU has no parameter "
                       f"{sorted(set(start) - found)}")
    ET.indent(root, "  ")
    members["modelDescription.xml"] = (b'<?xml version="1.0" encoding="UTF-8"?>\n'
                                       + ET.tostring(root, "utf-8") + b"\n")
    info_name = f"resources/{BUILD_INFO}"
    info = json.loads(members[info_name])
    info.update(instance=component, start=start)
    members[info_name] = (json.dumps(info, indent=1) + "\n").encode()
    doc = "documentation/index.html"
    if doc in members:
        note = (f"<p>This is the instance <code>{component}</code> of an SSP system: it starts "
                "with " + ", ".join(f"<code>{k} = {_xml_value(v)}</code>"
                                    for k, v in start.items())
                + " (the table above gives the FMU's own start values).</p>\n</body>")
        members[doc] = members[doc].decode("utf-8").replace("</body>", note, 1).encode("utf-8")
    with tempfile.TemporaryDirectory(prefix="dablib_instance_") as tmp:
        out = Path(tmp) / f"{component}.fmu"
        write_zip(out, members, executable=("binaries/",))
        return out.read_bytes()


def write_example4_ssp(path: str | os.PathLike, fmu_dir: str | os.PathLike,
                       fault: dict[str, float | int] | None = None) -> Path:
    """Write ``Example4.ssp`` at ``path`` from the FMUs in ``fmu_dir``; returns the path.

    ``fault`` (the FGen parameters of :func:`dablib_fmi.fmi.ssp_faults.fgen_parameters`) sets
    the fault source ``FGen`` (FGen.fmu) to that scenario, as its inline parameter binding
    (default: NO FAULT, FGen's defaults).  Every component whose bound values differ from its
    FMU's start values gets an instance FMU (:func:`instance_fmu`), so that masters which
    apply no binding run the system as bound too.  Raises :class:`SspError` if an FMU is
    missing or lacks a wired variable.
    """
    fmu_dir, path = Path(fmu_dir), Path(path)
    components, connections = COMPONENTS, CONNECTIONS + FAULT_CONNECTIONS
    if fault is not None:
        components = {**COMPONENTS, "FGen": ("FGen", dict(fault))}
    f = components["FGen"][1].get("fault", 0)
    description = f"; fault source FGen: f{f}" if f else "; fault source FGen: NO FAULT"
    models = tuple(dict.fromkeys(m for m, _ in components.values()))
    fmu_vars = {}
    for model in models:
        fmu = fmu_dir / f"{model}.fmu"
        if not fmu.is_file():
            raise SspError(f"Example4.ssp needs {fmu}, which does not exist (build it with "
                           "`dablib-fmi build`)")
        fmu_vars[model] = _fmu_variables(fmu, model)
    members, sources = {}, {}
    for name, (model, params) in components.items():
        own = _start_values(fmu_vars[model], params)
        if own:
            sources[name] = f"{INSTANCE_DIR}/{name}.fmu"
            members[sources[name]] = instance_fmu((fmu_dir / f"{model}.fmu").read_bytes(),
                                                  name, dict(params))
        else:
            sources[name] = f"resources/{model}.fmu"
            members[sources[name]] = (fmu_dir / f"{model}.fmu").read_bytes()
    members["SystemStructure.ssd"] = _ssd(fmu_vars, sources, components, connections,
                                          description)
    write_zip(path, members)
    check_ssp(path)
    return path


def check_ssp(path: str | os.PathLike) -> dict[str, dict[str, str | int | float]]:
    """Validate an .ssp against its FMUs; return {component: {parameter: value}} bindings.

    Checks: the archive and every component's FMU exist; every connector and parameter names
    a variable of that FMU, connectors with the right causality and the FMU's unit; both ends
    of every connection name declared connectors with equal units.  Raises :class:`SspError`.
    """
    path = Path(path)
    if not path.is_file():
        raise SspError(f"SSP file {path} does not exist")
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
            root = ET.fromstring(zf.read("SystemStructure.ssd"))
            with tempfile.TemporaryDirectory(prefix="dablib_ssp_") as tmp:
                comps, bindings, units = {}, {}, {}
                for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
                    name, src = c.get("name"), c.get("source", "")
                    if src not in names:
                        raise SspError(f"{path.name}: component {name!r}: FMU {src!r} is not "
                                       "in the archive")
                    zf.extract(src, tmp)
                    fvars = _fmu_variables(Path(tmp) / src, f"{path.name}: component {name!r}")
                    comps[name] = {}
                    for k in c.iterfind("ssd:Connectors/ssd:Connector", NS):
                        var, kind = k.get("name"), k.get("kind")
                        v = fvars.get(var)
                        if v is None:
                            raise SspError(f"{path.name}: component {name!r} ({src}) has no "
                                           f"variable {var!r}")
                        if kind in ("input", "output") and v.causality != kind:
                            raise SspError(f"{path.name}: {name}.{var} is declared {kind} but "
                                           f"is {v.causality} in {src}")
                        real = k.find("ssc:Real", NS)
                        unit = real.get("unit") if real is not None else None
                        if (unit or None) != (v.unit or None):
                            raise SspError(f"{path.name}: {name}.{var} has unit {unit!r} in "
                                           f"the SSD but {v.unit!r} in {src}")
                        comps[name][var] = kind
                        units[(name, var)] = unit
                    bindings[name] = {}
                    for p in c.iterfind("ssd:ParameterBindings/ssd:ParameterBinding/"
                                        "ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters/"
                                        "ssv:Parameter", NS):
                        pname = p.get("name")
                        if pname not in fvars:
                            raise SspError(f"{path.name}: component {name!r} ({src}) has no "
                                           f"parameter {pname!r}")
                        (val,) = list(p)
                        text = val.get("value")
                        value = int(text) if val.tag.endswith("Integer") else float(text)
                        bindings[name][pname] = value
                        if _start_values(fvars, {pname: value}):
                            raise SspError(
                                f"{path.name}: component {name!r} binds {pname} = {text}, but "
                                f"{src} starts with {fvars[pname].start}: a master that "
                                "applies no parameter binding (fmpy.ssp) would run another "
                                "system; write the archive with write_example4_ssp")
    except zipfile.BadZipFile as exc:
        raise SspError(f"{path}: not an SSP archive ({exc})") from None
    except KeyError as exc:
        raise SspError(f"{path}: {exc}") from None
    for k in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS):
        ends = [(k.get("startElement"), k.get("startConnector")),
                (k.get("endElement"), k.get("endConnector"))]
        for comp, var in ends:
            if var not in comps.get(comp, {}):
                raise SspError(f"{path.name}: connection {ends[0][0]}.{ends[0][1]} -> "
                               f"{ends[1][0]}.{ends[1][1]} names the undeclared connector "
                               f"{comp}.{var}")
        ua, ub = units[ends[0]], units[ends[1]]
        if ua and ub and ua != ub:
            raise SspError(f"{path.name}: connection {ends[0][0]}.{ends[0][1]} [{ua}] -> "
                           f"{ends[1][0]}.{ends[1][1]} [{ub}]: units differ")
    return bindings


def _times(t_stop: float, dt: float) -> int:
    n = round(t_stop / dt)
    if not (math.isfinite(dt) and dt > 0 and abs(n * dt - t_stop) <= 1e-9 * max(1.0, t_stop)):
        raise ValueError(f"t_stop = {t_stop!r} s must be a multiple of the step {dt!r} s")
    return n


def _table(times: np.ndarray, cols: dict[str, np.ndarray]) -> np.ndarray:
    out = np.zeros(len(times), dtype=[("t", np.float64)] + [(n, np.float64) for n in SIGNALS])
    out["t"] = times
    for n in SIGNALS:
        out[n] = cols[n]
    return out


def run_fmpy(ssp: str | os.PathLike, t_stop: float = 150.0, step: float = COMM_STEP, *,
             noise: bool = True) -> np.ndarray:
    """Run the .ssp with ``fmpy.ssp.simulation.simulate_ssp`` (communication step ``step``).

    Returns a structured array (t and :data:`SIGNALS`) at t = step, 2·step, ..., t_stop (fmpy
    records the values after each step).  ``noise=False`` sets EN = 0 on every ProcTran.
    """
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    bindings = check_ssp(ssp)
    n = _times(t_stop, step)
    ps = ParameterSet(name="Example4")
    for comp, params in bindings.items():
        for pname, value in params.items():
            if pname == "EN" and not noise:
                value = 0
            ps.parameters.append(Parameter(name=f"{comp}.{pname}", type="Real", value=value))
    try:
        res = simulate_ssp(str(ssp), start_time=0.0, stop_time=t_stop - 0.5 * step,
                           step_size=step, parameter_set=ps)
    except Exception as exc:  # noqa: BLE001 - fmpy raises FMICallException and others
        raise RuntimeError(f"fmpy.ssp run of {ssp} failed: {exc} (the FMU's log message "
                           "above names the cause)") from exc
    if len(res) != n:
        raise RuntimeError(f"fmpy returned {len(res)} rows, expected {n}")
    cols = {name: res[f"{c}.{v}"] for name, (c, v) in SIGNALS.items()}
    return _table(np.arange(1, n + 1) * step, cols)


_LIBCOSIM_CHILD = """
import sys
import numpy as np
from dablib_fmi.fmi.ssp import _run_libcosim_here
np.save(sys.argv[1], _run_libcosim_here(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]),
                                        sys.argv[5] == "1"))
"""


def _run_libcosim_here(ssp: str, t_stop: float, step: float, noise: bool) -> np.ndarray:
    """libcosim in this process; the :data:`SIGNALS` recorded by a time-series observer.

    The observer watches those 11 variables only: a last-value observer would make libcosim
    read every variable of every FMU after each step, and reading it from Python per step costs
    a ctypes call per signal (together about a third of the run).  The samples are the values
    after steps 1..n, at t = k*step [s]; their step numbers and times are checked."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    n = _times(t_stop, step)
    step_ns = round(step * 1e9)
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=step_ns)
    index = {s.name.decode() if isinstance(s.name, bytes) else s.name: s.index
             for s in ex.slave_infos()}
    vrs: dict[str, dict[str, int]] = {}
    for name, i in index.items():
        vrs[name] = {(v.name.decode() if isinstance(v.name, bytes) else v.name): v.reference
                     for v in ex.slave_variables(i)}
    if not noise:
        for name, (model, _) in COMPONENTS.items():
            if model == "ProcTran":
                ex.integer_initial_value(index[name], vrs[name]["EN"], 0)
    obs = CosimObserver.create_time_series(buffer_size=n + 1)
    ex.add_observer(observer=obs)
    for c, v in SIGNALS.values():
        if not obs.start_time_series(index[c], vrs[c][v], CosimVariableType.REAL):
            raise RuntimeError(f"libcosim: cannot observe {c}.{v}")
    if not ex.step(n):
        raise RuntimeError(f"libcosim: the run of {ssp} stopped before t = {t_stop} s")
    cols: dict[str, np.ndarray] = {}
    for k, (c, v) in SIGNALS.items():
        times, steps, values = obs.time_series_real_samples(index[c], vrs[c][v], from_step=1,
                                                             sample_count=n)
        if list(steps) != list(range(1, n + 1)) or any(
                tp != k1 * step_ns for k1, tp in enumerate(times, start=1)):
            raise RuntimeError(f"libcosim: {c}.{v} sampled at other steps than 1..{n}")
        cols[k] = np.array(values, dtype=np.float64)
    return _table(np.arange(1, n + 1) * step, cols)


def run_libcosim(ssp: str | os.PathLike, t_stop: float = 150.0, step: float = COMM_STEP, *,
                 noise: bool = True, child: bool = True) -> np.ndarray:
    """Run the .ssp with libcosim (libcosimpy ``CosimExecution.from_ssp_file``).

    Fixed communication step ``step`` [s]; rows at t = step, ..., t_stop as :func:`run_fmpy`.
    ``child=True`` runs libcosim in a separate Python process (as the FMU tests do).
    """
    check_ssp(ssp)
    _times(t_stop, step)
    if not child:
        return _run_libcosim_here(str(ssp), t_stop, step, noise)
    with tempfile.TemporaryDirectory(prefix="dablib_cosim_") as tmp:
        out = Path(tmp) / "rows.npy"
        proc = subprocess.run([sys.executable, "-c", _LIBCOSIM_CHILD, str(out),
                               str(Path(ssp).resolve()), repr(float(t_stop)), repr(float(step)),
                               "1" if noise else "0"], capture_output=True, text=True)
        if proc.returncode != 0 or not out.exists():
            raise RuntimeError(f"libcosim run of {ssp} failed (exit {proc.returncode}):\n"
                               + (proc.stdout + proc.stderr)[-3000:])
        return np.load(out)

