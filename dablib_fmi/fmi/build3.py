"""Build the FMI 3.0 co-simulation FMUs ACT, ExtAct, ProcAct, DGen with pythonfmu3 (§2.2).

``build_all3(out_dir)`` (``dablib-fmi build --fmi 3``, ``python build_fmu.py --fmi 3``; default
``dist/fmi3/``) builds each slave of ``fmu_src/fmi3/`` with the FMI 2.0 build's
implementation (:func:`dablib_fmi.fmi.build.build_fmu` with the flavour :data:`FMI3`), so the
FMUs are as self-contained and portable as the FMI 2.0 ones:

* resources/ carries the same bundled dablib_fmi sources ``_dablib_fmi_<digest>/`` (the model,
  the simulation, the FMI slave runtime), the loader ``dablib_fmi_boot.py``,
  ``dablib_fmi_build.json`` and ``requirements.txt`` (numpy, numba) beside pythonfmu3's own
  files: a host needs CPython >= 3.10 with numpy (and numba), no dablib-fmi install;
* modelDescription.xml (FMI 3.0) is written from :data:`dablib_fmi.fmi.variables.FMUS`, the
  same table as the FMI 2.0 FMUs: the same names, order (value references), descriptions,
  units (UnitDefinitions with display units), min/max/nominal and repr-exact start values;
  Real -> Float64, Integer -> Int32; the independent variable ``time`` after them (FMI 3.0
  requires one); CoSimulation with canGetAndSetFMUState and canSerializeFMUState;
  DefaultExperiment 0..1500 s, 1 s; ModelStructure with every output (no direct
  feed-through) and every output as InitialUnknown; an instantiationToken derived from the
  FMU's sources (pythonfmu3 would write a new uuid1 at every build);
* binaries/x86_64-linux/<id>.so is the native shim ``fmu_src/dablib_fmi_shim3.c`` in front
  of pythonfmu3's wrapper (shipped beside it as libpythonfmu-export.so): it finds libpython
  for native hosts and passes a resource path pythonfmu3 cannot mangle (the code it shares
  with the FMI 2.0 shim, ``fmu_src/dablib_fmi_shim_common.h``), returns fmi3Error from the
  calls that logged an error, exports fmi3GetVersion and releases pythonfmu3's PyState first
  at exit;
* documentation/index.html describes the FMU and its host requirements.

The build fails (``RuntimeError``) if ``fmpy validate`` reports any problem.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path
from xml.etree import ElementTree as ET

from .build import (
    FMU_SRC,
    Flavour,
    add_units_and_categories,
    build_fmu,
    compile_shim,
    description_root,
    finish_xml,
    value_attributes,
)
from .variables import FMI3_TYPES, FMUS, TIME_DESCRIPTION, FmuSpec

__all__ = ["FMI3", "FMI3_NAMES", "FMU3_SRC", "model_description3", "build_all3"]

#: The FMUs built as FMI 3.0.
FMI3_NAMES = ("ACT", "ExtAct", "ProcAct", "DGen")
#: The FMI 3.0 slave modules (a source checkout: fmu_src/fmi3/).
FMU3_SRC = FMU_SRC / "fmi3"
#: The FMI 3.0 shim (fmu_src/).
SHIM3_SOURCE = "dablib_fmi_shim3.c"


def model_description3(spec: FmuSpec, token: str) -> bytes:
    """modelDescription.xml of one FMU (FMI 3.0 co-simulation) as UTF-8 bytes."""
    root = description_root(spec, FMI3, {"instantiationToken": token})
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
    add_units_and_categories(root, spec, "fmi3", {"s"})
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(spec.variables):
        attrs = {"name": v.name, "valueReference": str(vr), "description": v.description,
                 "causality": v.causality, "variability": v.fmi_variability}
        ET.SubElement(mv, FMI3_TYPES[v.type], attrs | value_attributes(v))
    ET.SubElement(mv, "Float64", {"name": "time", "valueReference": str(len(spec.variables)),
                                  "description": TIME_DESCRIPTION, "causality": "independent",
                                  "variability": "continuous", "unit": "s"})
    ms = ET.SubElement(root, "ModelStructure")
    outs = [i for i, v in enumerate(spec.variables) if v.causality == "output"]
    for vr in outs:  # computed in fmi3DoStep: no direct feed-through of inputs
        ET.SubElement(ms, "Output", {"valueReference": str(vr), "dependencies": ""})
    for vr in outs:
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr)})
    return finish_xml(root)


def _registered3(xml: bytes) -> list[tuple]:
    """(name, value reference, causality) of the variables in pythonfmu3's modelDescription."""
    mv = ET.fromstring(xml).find("ModelVariables")
    return [(el.get("name"), el.get("valueReference"), el.get("causality")) for el in mv]


#: The FMI 3.0 build: slaves fmu_src/fmi3/*_slave3.py, shim3, binaries/x86_64-linux.
FMI3 = Flavour("3", "pythonfmu3", FMU3_SRC, "3", "x86_64-linux", SHIM3_SOURCE,
               model_description3, _registered3, (("time", "independent"),), FMI3_TYPES)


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
                           "(fmu_src/fmi3/ of a checkout, or the dablib_fmi_fmu_src package)")
    out = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="dablib_fmi_build3_") as tmp:
        shim = compile_shim(Path(tmp), SHIM3_SOURCE)
        return [build_fmu(FMUS[n], out, shim, Path(tmp), validate=validate, flavour=FMI3)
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
    return main2(rest, builder=build_all3, out="dist/fmi3", names=FMI3_NAMES,
                 prog="build_fmu.py --fmi 3")
