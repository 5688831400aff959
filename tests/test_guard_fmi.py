"""The guard, round 2 (issue 21 item 6): the FMI layer and the SSP files.

* the unit definitions of the modelDescription (interface.md §2: units declared in
  UnitDefinitions): degC = K with offset 273.15, t/h = kg/s with factor 1000/3600;
* DGen's outputs: the six measurements held 1 s (variability discrete), f not held;
* the GUID is derived from the variables: changing one changes it, nothing else does;
* SSP: FGen's f[i] goes to every block that uses f_i (ProcAct f1-f6, f8-f15, blocks.md §15.1;
  Proc_f7/f16/f18; ProcTran F' f19); values *and types* of Example4.ssp's bindings (the seeds
  and spans of examples.md §4) and of the .ssv writer (Integer for fault, direction, seed);
* through ACT.fmu (two FMU tests): output F is valve + bypass flow (f18), and a state restore
  brings back the variable values.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from collections import defaultdict
from types import SimpleNamespace

import pytest

from dablib_fmi.fmi import build
from dablib_fmi.fmi.ssp import COMPONENTS, CONNECTIONS, FAULT_CONNECTIONS, NS, _ssd
from dablib_fmi.fmi.ssp_faults import fgen_parameters, ssv_bytes
from dablib_fmi.fmi.variables import FMUS


def _md(name: str) -> ET.Element:
    return ET.fromstring(build.model_description(FMUS[name], "{00000000-guard}"))


def _units(root: ET.Element) -> dict[str, dict[str, str]]:
    return {u.get("name"): dict(u.find("BaseUnit").attrib)
            for u in root.iterfind("UnitDefinitions/Unit")}


@pytest.mark.requires("pythonfmu")  # the modelDescription is pythonfmu's
@pytest.mark.parametrize("name", ["ACT", "ExtAct", "ProcAct"])
def test_unit_definitions(name):
    """SI base units: degC is K + 273.15 (T[K] = T[degC] + 273.15); 1 t/h = 1000 kg / 3600 s;
    Pa = kg m^-1 s^-2 (FMI 2.0 §2.2.2: value_SI = factor*value + offset)."""
    u = _units(_md(name))
    assert u["degC"] == {"K": "1", "offset": "273.15"}
    t_h = dict(u["t/h"])
    assert float(t_h.pop("factor")) == 1000.0 / 3600.0
    assert t_h == {"kg": "1", "s": "-1"}
    assert u["Pa"] == {"kg": "1", "m": "-1", "s": "-2"}
    assert u["s"] == {"s": "1"}
    # every unit a variable uses is defined
    used = {v.unit for v in FMUS[name].variables if v.unit}
    assert used <= set(u)


@pytest.mark.requires("pythonfmu")  # the modelDescription is pythonfmu's
def test_unit_definitions_of_the_bypass():
    """ProcBV's Fv3 [m3/h]: 1 m3/h = 1/3600 m3/s."""
    u = _units(_md("ProcBV"))
    m3h = dict(u["m3/h"])
    assert float(m3h.pop("factor")) == 1.0 / 3600.0
    assert m3h == {"m": "3", "s": "-1"}


@pytest.mark.requires("pythonfmu")  # the modelDescription is pythonfmu's
def test_dgen_output_variability():
    """interface.md §2: DGen's CV, P1', P2', X', F', T1' are held at 1 s (DGen's ZOH): discrete;
    f is not held: continuous; parameters fixed."""
    root = _md("DGen")
    var = {sv.get("name"): (sv.get("causality"), sv.get("variability"), sv[0].tag)
           for sv in root.iterfind("ModelVariables/ScalarVariable")}
    for n in ("CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas"):
        assert var[n] == ("output", "discrete", "Real"), n
    assert var["f"] == ("output", "continuous", "Real")
    assert var["fault"] == ("parameter", "fixed", "Integer")
    assert var["mode"] == ("parameter", "fixed", "Integer")
    assert var["noise_seed"] == ("parameter", "fixed", "Integer")


@pytest.mark.requires("pythonfmu")  # the modelDescription is pythonfmu's
def test_guid_is_derived_from_the_variables():
    spec = FMUS["ACT"]
    g0 = build._source_uuid(spec, build.FMI2, {})
    assert build._source_uuid(spec, build.FMI2, {}) == g0  # stable
    changes = {
        "start": lambda v: dataclasses.replace(v, start=0.25) if v.name == "CV" else v,
        "unit": lambda v: dataclasses.replace(v, unit="Pa") if v.name == "T1" else v,
        "range": lambda v: dataclasses.replace(v, max=2.0) if v.name == "CV" else v,
        "name": lambda v: dataclasses.replace(v, name="CV2") if v.name == "CV" else v,
    }
    seen = {g0}
    for what, change in changes.items():
        other = dataclasses.replace(spec, variables=tuple(change(v) for v in spec.variables))
        g = build._source_uuid(other, build.FMI2, {})
        assert g not in seen, what
        seen.add(g)
    # and the resources it carries
    assert build._source_uuid(spec, build.FMI2, {"resources/x.txt": b"1"}) not in seen


# ---- SSP -----------------------------------------------------------------------------------

def test_fault_routing_to_every_block_that_uses_it():
    """blocks.md §15.1: ProcAct uses f1-f6 and f8-f15 (discards f7, f16-f19); Proc_f7, Proc_f16,
    Proc_f18 (component Faults) take f7, f16, f18; the F' ProcTran has sensor fault f19
    (examples.md §4); nothing uses f17."""
    routes = defaultdict(set)
    for a, va, b, vb in FAULT_CONNECTIONS:
        assert a == "FGen" and va == vb
        routes[b].add(int(va[2:-1]))
    assert routes["ProcAct"] == {1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 15}
    assert routes["Faults"] == {7, 16, 18}
    assert routes["F_tran"] == {19}
    assert set(routes) == {"ProcAct", "Faults", "F_tran"}


def _signed32(v: int) -> int:
    v %= 2**32
    return v - 2**32 if v >= 2**31 else v


def _bindings(xml: bytes) -> dict[str, dict[str, tuple[str, str]]]:
    root = ET.fromstring(xml)
    out = {}
    for comp in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        params = {}
        for p in comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/"
                               "ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS):
            (val,) = list(p)
            params[p.get("name")] = (val.tag.split("}")[1], val.get("value"))
        out[comp.get("name")] = params
    return out


def test_example4_ssp_bindings_values_and_types():
    """examples.md §4 'Setup' and the ProcTran table: spans Real, seeds Integer (mod 2^32 as
    signed 32-bit, blocks.md §3.3 step 1), EN and the fault selector Integer."""
    fake = defaultdict(lambda: defaultdict(lambda: SimpleNamespace(unit=None)))
    b = _bindings(_ssd(fake, {n: f"resources/{m}.fmu" for n, (m, _) in COMPONENTS.items()}))
    table = {"X": (1, 43543513, 0), "F": (40, 324125, 19), "PV": (2, 568478435, 0),
             "P1": (1, 123465, 0), "P2": (1, 143534565, 0), "T1": (1, 452543, 0),
             "Pz": (1, 65487986798, 0), "CVI": (1, 647658748, 0), "Ps": (1, 5465462, 0),
             "CV": (1, 435435431, 0)}
    for n, (span, seed, fault) in table.items():
        assert b[f"{n}_tran"] == {"scale": ("Real", repr(float(span))),
                                  "seed": ("Integer", str(_signed32(seed))),
                                  "EN": ("Integer", "1"), "fault": ("Integer", str(fault))}, n
    assert b["Pz_tran"]["seed"] == ("Integer", "1063477358")  # 65487986798 - 15*2^32
    assert b["Faults"] == {"T1": ("Real", "43.0"), "Pz": ("Real", "600000.0")}
    assert b["Pipes"] == {"P0": ("Real", "3500000.0")}
    assert b["Tank"] == {"area": ("Real", "20.0"), "h0": ("Real", "0.9"),
                         "outflow_coefficient": ("Real", "0.0013"), "h_max": ("Real", "2.0")}
    assert b["Controller"] == {"SP": ("Real", "0.5"), "gain": ("Real", "100.0"),
                               "time_constant": ("Real", "0.5")}
    conns = {(a, va, c, vc) for a, va, c, vc in CONNECTIONS}
    assert ("CV_tran", "y", "ProcAct", "CV") in conns  # the CV transducer drives ProcAct


def test_ssv_writer_values_and_types():
    """An .ssv of f16 abrupt-medium (blocks.md §13.4/§13.5: From 900 s, never ends, MFS 0.5,
    abrupt, direction +1): Integer for fault and direction, Real for the rest."""
    params = fgen_parameters("f16", "abrupt-medium")
    assert [type(v) for v in params.values()] == [int, float, float, float, float, int]
    root = ET.fromstring(ssv_bytes("x", params))
    got = {p.get("name"): (p[0].tag.split("}")[1], p[0].get("value"))
           for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS)}
    assert got == {"fault": ("Integer", "16"), "fault_strength": ("Real", "0.5"),
                   "fault_start": ("Real", "900.0"), "fault_end": ("Real", "1e+30"),
                   "fault_development_time": ("Real", "0.0"),
                   "fault_direction": ("Integer", "1")}
    neg = fgen_parameters("f19", "abrupt-large")
    assert neg["fault_direction"] == -1 and type(neg["fault_direction"]) is int


# ---- through ACT.fmu ----------------------------------------------------------------------

P_OP = {"CV": 0.5, "P1": 3.5e6, "P2": 2.6e6, "T1": 20.0}


def _open(fmus_dir):
    from dablib_fmi.fmi.host import FmuSession  # fmu_dist has required fmpy

    s = FmuSession(fmus_dir / "ACT.fmu").__enter__()
    s.call("setup", s.fmu.setupExperiment, None, 0.0)
    s.call("enter", s.fmu.enterInitializationMode)
    s.fmu.setBoolean([s.vr["noise_enabled"]], [False])
    s.call("exit", s.fmu.exitInitializationMode)
    return s


def _real(s, name):
    return s.fmu.getReal([s.vr[name]])[0]


def test_act_fmu_output_f_includes_the_bypass_flow(fmu_dist):
    """interface.md §2: F = physical flow through valve + bypass.  At t = 1 s the rod has not
    moved (it starts at 2.8775 s, core-actuator.md §7.4): Fv = 359.98504 t/h (§7.1, X = 0);
    f18 = 0.5 opens the bypass to Xb = 0.5: Fv3 = 29.625 (blocks.md §17.6, not choked, so
    T1-independent).  F = 389.61004; without f18 F = Fv."""
    s = _open(fmu_dist)
    try:
        s.fmu.setReal([s.vr[n] for n in P_OP], list(P_OP.values()))
        s.fmu.setReal([s.vr["f[18]"]], [0.5])
        s.call("step", s.fmu.doStep, 0.0, 1.0)
        assert _real(s, "F") == pytest.approx(359.98504 + 29.625, abs=2e-5)
        s.fmu.setReal([s.vr["f[18]"]], [0.0])
        s.call("step", s.fmu.doStep, 1.0, 1.0)
        assert _real(s, "F") == pytest.approx(359.98504, abs=2e-5)
    finally:
        s.__exit__(None, None, None)


def test_act_fmu_state_restore_brings_back_the_variable_values(fmu_dist):
    """FMI 2.0 §2.1.8: fmi2SetFMUstate restores the complete state, variable values included:
    inputs set after the fmi2GetFMUstate are undone, so a step after the restore equals the
    step taken from the saved state with the saved inputs."""
    s = _open(fmu_dist)
    try:
        s.fmu.setReal([s.vr[n] for n in P_OP], list(P_OP.values()))
        s.fmu.setReal([s.vr["f[18]"]], [0.25])
        s.call("step", s.fmu.doStep, 0.0, 0.5)
        state = s.fmu.getFMUstate()
        s.call("step", s.fmu.doStep, 0.5, 0.5)
        want = s.fmu.getReal([s.vr[n] for n in ("F", "X_meas")])
        s.fmu.setFMUstate(state)
        s.fmu.setReal([s.vr["CV"], s.vr["f[18]"]], [0.9, 1.0])
        s.call("step", s.fmu.doStep, 0.5, 0.5)
        s.fmu.setFMUstate(state)
        assert s.fmu.getReal([s.vr["CV"], s.vr["f[18]"]]) == [0.5, 0.25]
        s.call("step", s.fmu.doStep, 0.5, 0.5)
        assert s.fmu.getReal([s.vr[n] for n in ("F", "X_meas")]) == want
        s.fmu.freeFMUstate(state)
    finally:
        s.__exit__(None, None, None)
