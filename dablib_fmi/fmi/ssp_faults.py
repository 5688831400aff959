"""Fault scenarios of the Example IV SSP system: SSP 1.0 parameter sets for the FGen component.

DABLib's Example IV feeds every process block with one fault vector from FSel (examples.md §4);
a study with a fault puts FGen in front of FSel.  The SSP does the same with ``FGen.fmu``
(DABLib FGen + FSel, :data:`dablib_fmi.fmi.variables.PLANT_FMUS`), whose outputs ``f[i]`` are
wired to the blocks that use f_i (:data:`dablib_fmi.fmi.ssp.FAULT_CONNECTIONS`).  A scenario is
a parameter set of that one component: ``fault``, ``fault_strength``, ``fault_start``,
``fault_end``, ``fault_development_time``, ``fault_direction`` (interface.md §2 names), with
DGen's timings (blocks.md §13.4): From 900 s, To never, MFS 0.5 (abrupt-medium) or 1
(incipient, FDT 3 600 s for f17, 86 400 s for f18); a (fault, mode) pair that DGen refuses
(f7, f16 incipient; f17 abrupt-medium) is refused here too, naming the allowed modes.

* :func:`write_fault_sets` (``dablib-fmi build``) writes one ``.ssv`` (SSP 1.0
  SystemStructureParameterValues) per scenario of :data:`SCENARIOS`, a parameter set of the
  system ``Example4.ssp`` (names ``FGen.fault``, ...: relative to the system, the form
  ``fmpy.ssp.simulate_ssp(..., parameter_set=fmpy.ssp.ssd.read_ssv(path))`` applies);
* :func:`write_fault_ssp` (``dablib-fmi ssp --fault F --mode M --out X.ssp``) writes the
  Example IV system with FGen set to the scenario (its inline parameter binding, and an FGen
  instance FMU that starts with those values), the form that both fmpy.ssp and libcosim run
  as it is (docs/example4.md, "Fault scenarios").
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from xml.etree import ElementTree as ET

from ..model.faults import end_to_fmu
from ..sim.scenarios import scenario
from ..version import __version__
from .ssp import COMPONENTS, NS, write_example4_ssp

__all__ = ["SCENARIOS", "FAULT_FMUS", "fgen_parameters", "ssv_bytes", "read_ssv",
           "write_fault_sets", "write_fault_ssp"]

#: The fault scenarios written by ``dablib-fmi build``: NO FAULT and the process faults f7,
#: f16, f17, f18 in the modes DGen accepts among abrupt-medium and incipient (blocks.md §13.5).
SCENARIOS: tuple[tuple[str, str], ...] = (
    ("none", "abrupt-medium"),
    ("f7", "abrupt-medium"),
    ("f16", "abrupt-medium"),
    ("f17", "incipient"),
    ("f18", "abrupt-medium"),
    ("f18", "incipient"),
)
#: The FMU of the fault source.
FAULT_FMUS = ("FGen",)
#: The fault source's component in Example4.ssp.
FGEN = next(name for name, (model, _) in COMPONENTS.items() if model == "FGen")


def fgen_parameters(fault: int | str | None, mode: int | str,
                    start: float | None = None) -> dict[str, float | int]:
    """FGen.fmu parameter values of the DGen scenario (fault, mode) (blocks.md §13.4).

    ``start`` [s] replaces FGen From (default DGen's 900 s), e.g. to see the fault in a short
    run.  Raises ``ValueError`` for a pair DGen refuses (the message names the allowed modes)
    or a start outside [0, inf).
    """
    sc = scenario(fault, mode)
    s = sc.schedule
    t_from = float(s.start if start is None else start)
    if not (math.isfinite(t_from) and t_from >= 0.0):
        raise ValueError(f"fault start must be a finite time >= 0 s, got {start!r}")
    return {"fault": int(s.fault), "fault_strength": float(s.strength),
            "fault_start": t_from if s.fault else float(s.start),
            "fault_end": end_to_fmu(s.end),
            "fault_development_time": float(s.development_time),
            "fault_direction": int(s.direction)}


def ssv_bytes(name: str, params: dict[str, float | int]) -> bytes:
    """An SSP 1.0 parameter-values file (.ssv) of ``params`` (names as given)."""
    ET.register_namespace("ssv", NS["ssv"])
    q = f"{{{NS['ssv']}}}"
    root = ET.Element(q + "ParameterSet", {"version": "1.0", "name": name,
                                           "generationTool": f"dablib-fmi {__version__}"})
    plist = ET.SubElement(root, q + "Parameters")
    for pname, value in params.items():
        p = ET.SubElement(plist, q + "Parameter", {"name": pname})
        if isinstance(value, int):
            ET.SubElement(p, q + "Integer", {"value": str(value)})
        else:
            ET.SubElement(p, q + "Real", {"value": repr(float(value))})
    ET.indent(root, "  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "utf-8") + b"\n"


def read_ssv(path: str | os.PathLike) -> dict[str, float | int]:
    """The parameters of an .ssv written by :func:`ssv_bytes` ({name: value})."""
    root = ET.parse(path).getroot()
    out: dict[str, float | int] = {}
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        (val,) = list(p)
        text = val.get("value")
        out[p.get("name")] = int(text) if val.tag.endswith("Integer") else float(text)
    return out


def _label(fault: str, mode: str) -> str:
    return "none" if fault == "none" else f"{fault}-{mode}"


def write_fault_sets(out_dir: str | os.PathLike) -> list[Path]:
    """Write ``Example4-<scenario>.ssv`` for every :data:`SCENARIOS` entry, the FGen values
    of the scenario named relative to the system (``FGen.fault``, ...); return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fault, mode in SCENARIOS:
        label = _label(fault, mode)
        p = out / f"Example4-{label}.ssv"
        params = {f"{FGEN}.{k}": v for k, v in fgen_parameters(fault, mode).items()}
        p.write_bytes(ssv_bytes(f"Example4 {label}", params))
        paths.append(p)
    return paths


def write_fault_ssp(path: str | os.PathLike, fmu_dir: str | os.PathLike,
                    fault: int | str | None, mode: int | str,
                    start: float | None = None) -> Path:
    """Write the Example IV system with the fault source FGen set to the scenario (fault, mode).

    The FMUs come from ``fmu_dir`` (``dablib-fmi build``'s output, including FGen.fmu).
    Raises ``ValueError`` for an invalid scenario, :class:`~dablib_fmi.fmi.ssp.SspError` for a
    missing FMU.
    """
    params = fgen_parameters(fault, mode, start)
    return write_example4_ssp(path, fmu_dir, fault=params)
