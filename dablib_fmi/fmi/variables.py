"""FMU variable tables of dablib-fmi (interface.md §2; the plant FMUs: docs/example4.md).

:data:`FMUS` lists, per FMU (``ACT``, ``ExtAct``, ``ProcAct``, ``DGen`` and the Example IV plant
FMUs of :data:`PLANT_FMUS`), every variable with its causality, type, unit, range, start value
and description.  The build (:mod:`dablib_fmi.fmi.build`) writes the modelDescription.xml from
it, and the slave runtime (:mod:`dablib_fmi.fmi.slave`) registers the same variables in the same
order (so the value references agree).  This module needs no pythonfmu.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model import kernel as K
from ..model.faults import N_FAULTS, NEVER_FMU
from ..parsers import SEED_MAX, STEP_MAX, STEP_MIN
from ..sim.engine import DEFAULT_SEEDS
from ..sim.scenarios import MODES

__all__ = ["Var", "FmuSpec", "FMUS", "PLANT_FMUS", "BUILD_INFO", "UNITS", "DISPLAY_UNITS",
           "FMI3_TYPES", "TIME_DESCRIPTION", "signed32"]

#: Build information file in every FMU's resources/ (written by dablib_fmi.fmi.build).
BUILD_INFO = "dablib_fmi_build.json"


#: FMI unit definitions of the units in :data:`FMUS` (and the SSP): name -> BaseUnit attributes.
UNITS = {
    "1": {},
    "s": {"s": "1"},
    "Pa": {"kg": "1", "m": "-1", "s": "-2"},
    "degC": {"K": "1", "offset": "273.15"},
    "t/h": {"kg": "1", "s": "-1", "factor": repr(1000.0 / 3600.0)},
    "m": {"m": "1"},
    "m2": {"m": "2"},
    "m3/h": {"m": "3", "s": "-1", "factor": repr(1.0 / 3600.0)},
}
#: FMI 2.0 type of a Var -> the FMI 3.0 element of the FMI 3.0 FMUs (interface.md §2.2).
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
#: Description of the FMI 3.0 independent variable ``time`` (value reference: after the table).
TIME_DESCRIPTION = "simulation time"
#: Display units offered for a unit: (name, factor).
DISPLAY_UNITS = {"Pa": (("kPa", "0.001"), ("MPa", "1e-06"), ("bar", "1e-05"))}


@dataclass(frozen=True)
class Var:
    """One FMU variable (FMI 2.0 ScalarVariable)."""

    name: str
    type: str  # "Real" | "Integer" | "Boolean"
    causality: str  # "input" | "output" | "parameter"
    start: float | int | bool | None
    description: str
    unit: str | None = None
    min: float | int | None = None
    max: float | int | None = None
    nominal: float | None = None
    variability: str | None = None  # default: continuous (Real in/out), discrete, fixed (param)
    out: int | None = None  # output: index into dablib_fmi.model.kernel.OUT_NAMES

    @property
    def fmi_variability(self) -> str:
        """The FMI variability attribute."""
        if self.variability:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: model identifier, the dablib_fmi block it wraps, its variables."""

    name: str
    block: str  # Engine block, or "DGen"
    module: str  # slave module in fmu_src/ (unique per FMU)
    description: str
    variables: tuple[Var, ...]

    def var(self, name: str) -> Var:
        """The variable called ``name``."""
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)


def signed32(value: int) -> int:
    """``value`` reduced modulo 2**32 and stored as a signed 32-bit integer."""
    v = int(value) % (1 << 32)
    return v - (1 << 32) if v >= (1 << 31) else v


_OUT = {n: i for i, n in enumerate(K.OUT_NAMES)}


def _inputs(pz: bool) -> list[Var]:
    vs = [
        Var("CV", "Real", "input", 0.5, "controller output (valve set point), 0..1", "1", 0.0, 1.0),
        Var("P1", "Real", "input", 3.5e6, "valve inlet pressure", "Pa", 0.0, None, 1e6),
        Var("P2", "Real", "input", 2.6e6, "valve outlet pressure", "Pa", 0.0, None, 1e6),
        Var("T1", "Real", "input", 20.0, "medium temperature", "degC", nominal=100.0),
    ]
    if pz:
        vs.append(Var("Pz", "Real", "input", K.PZ_ACT, "positioner supply pressure", "Pa",
                      0.0, None, 1e6))
    vs += [
        Var(f"f[{i}]", "Real", "input", 0.0,
            f"external fault f{i} strength (added to the scheduled fault), -1..1", "1", -1.0, 1.0)
        for i in range(1, N_FAULTS + 1)
    ]
    return vs


def _meas(name: str, what: str) -> Var:
    return Var(name, "Real", "output", None, f"{what}, normalised 0..1", "1", 0.0, 1.0,
               out=_OUT[name])


_F = Var("F", "Real", "output", None,
         "physical flow through control valve and bypass (noise-free, without f19)", "t/h",
         nominal=10.0, out=_OUT["F"])
_FV = Var("Fv", "Real", "output", None, "physical flow through the control valve", "t/h",
          nominal=10.0, out=_OUT["Fv"])
_ACT_MEAS = [
    _meas("P1_meas", "measured inlet pressure P1' (span 4 MPa, after f17)"),
    _meas("P2_meas", "measured outlet pressure P2' (span 4 MPa, after f17)"),
    _meas("T1_meas", "measured medium temperature T1' (span 200 degC, after f7)"),
    _meas("X_meas", "measured rod displacement X' (span 0.0381 m, after f13)"),
    _meas("F_meas", "measured flow F' (span 40 t/h, after f19)"),
]
_EXT_MEAS = [
    _meas("Pz_meas", "measured positioner supply pressure Pz' (1 = 1 MPa, after f16)"),
    _meas("CVI_meas", "internal positioner controller output CVI' (0.5*(c + 1))"),
    _meas("Ps_meas", "measured servo-motor chamber pressure Ps' (1 = 1 MPa, after f14)"),
]


def _fault_params() -> list[Var]:
    return [
        Var("fault", "Integer", "parameter", 0,
            "scheduled fault number 1..19 (FSel), 0 = no scheduled fault", min=0, max=N_FAULTS),
        Var("fault_strength", "Real", "parameter", 0.5,
            "maximum fault strength MFS (FGen), 0..1", "1", 0.0, 1.0),
        Var("fault_start", "Real", "parameter", 300.0, "fault start time From (FGen)", "s", 0.0),
        Var("fault_end", "Real", "parameter", NEVER_FMU,
            "fault end time To (FGen): the fault vanishes abruptly; 1e30 = never", "s", 0.0),
        Var("fault_development_time", "Real", "parameter", 0.0,
            "fault development time FDT (FGen): 0 = abrupt, > 0 = linear rise", "s", 0.0),
        Var("fault_direction", "Integer", "parameter", 1, "fault direction FSD (FGen), +1 or -1",
            min=-1, max=1),
    ]


def _noise_params(channels: tuple[str, ...], default_on: bool) -> list[Var]:
    vs = [Var("noise_enabled", "Boolean", "parameter", default_on,
              "measurement disturbances on (50 Hz sine + white noise); DABLib 'Disable noise' "
              "inverted")]
    vs += [
        Var(f"seed_{ch}", "Integer", "parameter", signed32(DEFAULT_SEEDS[ch]),
            f"noise seed of the {ch} transducer (DABLib default, mod 2^32 as signed 32-bit)")
        for ch in channels
    ]
    vs.append(Var("noise_seed", "Integer", "parameter", 0,
                  "0 = the per-channel seeds; 1..2^31-1 derives all nine channel seeds from it "
                  "(numpy SeedSequence, dablib_fmi.sim.engine.channel_seeds)", min=0,
                  max=SEED_MAX))
    return vs


def _solver_params() -> list[Var]:
    return [
        Var("solver", "Integer", "parameter", 4, "fixed-step solver: 4 = ode4, 5 = ode5",
            min=4, max=5),
        Var("step_size", "Real", "parameter", 0.0025,
            "internal solver step; every communication step must be a multiple of it", "s",
            STEP_MIN, STEP_MAX),
    ]


_ACT_CH = ("CV", "P1", "P2", "T1", "X", "F")
_EXT_CH = _ACT_CH + ("Pz", "CVI", "Ps")

FMUS: dict[str, FmuSpec] = {
    "ACT": FmuSpec(
        "ACT", "Act", "dablib_fmi_act_slave",
        "DAMADICS benchmark actuator (DABLib Act): positioner, servo-motor, control and bypass "
        "valve, transducers with noise",
        tuple(_inputs(False) + [_F] + _ACT_MEAS + _fault_params()
              + _noise_params(_ACT_CH, True) + _solver_params()),
    ),
    "ExtAct": FmuSpec(
        "ExtAct", "ExtAct", "dablib_fmi_extact_slave",
        "DAMADICS extended actuator (DABLib ExtAct): Act plus Pz', CVI', Ps' measurements",
        tuple(_inputs(False) + [_F] + _ACT_MEAS + _EXT_MEAS + _fault_params()
              + _noise_params(_EXT_CH, False) + _solver_params()),
    ),
    "ProcAct": FmuSpec(
        "ProcAct", "ProcAct", "dablib_fmi_procact_slave",
        "DAMADICS process actuator (DABLib ProcAct): CoreAct with external air supply, "
        "no transducer noise",
        tuple(_inputs(True) + [_FV, _meas("X_meas", "measured rod displacement X' (after f13)")]
              + _EXT_MEAS + _fault_params() + _solver_params()),
    ),
    "DGen": FmuSpec(
        "DGen", "DGen", "dablib_fmi_dgen_slave",
        "DAMADICS benchmark data generator (DABLib DGen): Act driven by DGen's sine sources, "
        "one Step I fault scenario",
        tuple(
            [Var(n, "Real", "output", None, f"{d}, held 1 s (DGen ZOH)", "1", 0.0, 1.0,
                 variability="discrete", out=_OUT[n])
             for n, d in (("CV", "controller output CV (clean DGen source)"),
                          ("P1_meas", "measured inlet pressure P1'"),
                          ("P2_meas", "measured outlet pressure P2'"),
                          ("X_meas", "measured rod displacement X'"),
                          ("F_meas", "measured flow F'"),
                          ("T1_meas", "measured medium temperature T1'"))]
            + [Var("f", "Real", "output", None, "signed scheduled fault value (not held)", "1",
                   -1.0, 1.0, out=_OUT["f"]),
               Var("fault", "Integer", "parameter", 0, "fault number 1..19, 0 = NO FAULT",
                   min=0, max=N_FAULTS),
               Var("mode", "Integer", "parameter", 1,
                   "failure mode: " + ", ".join(f"{i} {m}" for i, m in enumerate(MODES, 1)),
                   min=1, max=len(MODES)),
               Var("noise_seed", "Integer", "parameter", 0,
                   "0 = DABLib's channel seeds; 1..2^31-1 derives all channel seeds from it",
                   min=0, max=SEED_MAX)]
            + _solver_params()
        ),
    ),
}


# ---- Example IV plant FMUs (docs/example4.md); their models are dablib_fmi.fmi.plant ----
def _r(name: str, causality: str, start, description: str, unit: str | None = None,
       lo=None, hi=None, nominal=None) -> Var:
    return Var(name, "Real", causality, start, description, unit, lo, hi, nominal)


def _f_inputs() -> list[Var]:
    return [_r(f"f[{i}]", "input", 0.0, f"fault vector element f{i}, -1..1", "1", -1.0, 1.0)
            for i in range(1, N_FAULTS + 1)]


_STEP = Var("step_size", "Real", "parameter", 0.0025,
            "internal step; every communication step must be a multiple of it", "s",
            STEP_MIN, STEP_MAX)

PLANT_FMUS: dict[str, FmuSpec] = {
    "ProcBV": FmuSpec(
        "ProcBV", "plant:ProcBV", "dablib_fmi_procbv_slave",
        "DABLib ProcBV: bypass valve flow for the relative closing Xb (1 = closed)",
        (_r("Xb", "input", 1.0, "relative bypass closing, 1 = closed (Proc_f18)", "1", 0.0, 1.0),
         _r("P1", "input", 3.5e6, "valve inlet pressure", "Pa", 0.0, None, 1e6),
         _r("P2", "input", 2.6e6, "valve outlet pressure", "Pa", 0.0, None, 1e6),
         _r("T1", "input", 20.0, "medium temperature", "degC", nominal=100.0),
         _r("Fv3", "output", None, "bypass flow", "m3/h", nominal=10.0), _STEP),
    ),
    "ProcTran": FmuSpec(
        "ProcTran", "plant:ProcTran", "dablib_fmi_proctran_slave",
        "DABLib ProcTran: measurement transducer x/scale with sensor fault f[fault], 50 Hz sine "
        "and white noise (sampled every 0.0025 s), clipped to 0..1",
        (_r("x", "input", 0.0, "physical value, in the unit of the span 'scale' (no unit "
            "declared: one FMU serves every measured quantity)"),
         *_f_inputs(),
         _r("y", "output", None, "measurement, normalised 0..1", "1", 0.0, 1.0),
         _r("scale", "parameter", 1.0, "ScFact: the span, in the physical unit of x", None, 0.0),
         Var("seed", "Integer", "parameter", signed32(546547567568),
             "noise seed Sd (mod 2^32 as signed 32-bit)"),
         Var("EN", "Integer", "parameter", 1, "Enable disturbances: 1 = on, 0 = off", min=0,
             max=1),
         Var("fault", "Integer", "parameter", 0,
             "fault selector: element of f used as sensor fault, 0 = NO FAULT", min=0,
             max=N_FAULTS),
         _STEP),
    ),
    "ProcFaults": FmuSpec(
        "ProcFaults", "plant:ProcFaults", "dablib_fmi_procfaults_slave",
        "DABLib Proc_f7, Proc_f16 and Proc_f18: medium temperature, air supply and bypass "
        "closing after the external faults f7, f16, f18",
        (*_f_inputs(),
         _r("T1f", "output", None, "medium temperature after Proc_f7", "degC", nominal=100.0),
         _r("Pzf", "output", None, "air supply pressure after Proc_f16", "Pa", 0.0, None, 1e6),
         _r("Xb", "output", None, "relative bypass closing after Proc_f18 (1 = closed)", "1",
            0.0, 1.0),
         _r("T1", "parameter", 43.0, "water temperature before Proc_f7", "degC", nominal=100.0),
         _r("Pz", "parameter", 600000.0, "air supply pressure before Proc_f16", "Pa", 0.0,
            None, 1e6),
         _STEP),
    ),
    "Tank": FmuSpec(
        "Tank", "plant:Tank", "dablib_fmi_tank_slave",
        "Example IV water tank: inflow Fv + Fv3, gravity outflow c*sqrt(2 g h), level 0..h_max",
        (_r("Fv", "input", 0.0, "control valve flow (ProcAct Fv)", "t/h", nominal=10.0),
         _r("Fv3", "input", 0.0, "bypass flow (ProcBV Fv3; 1 m3 of water = 1 t)", "m3/h",
            nominal=10.0),
         _r("h", "output", None, "tank level", "m", 0.0, None),
         _r("F", "output", None, "total inflow Fv + Fv3 held over the last step", "t/h",
            nominal=10.0),
         _r("area", "parameter", 20.0, "tank cross-section", "m2", 0.0),
         _r("h0", "parameter", 0.9, "initial level", "m", 0.0),
         _r("outflow_coefficient", "parameter", 0.0013,
            "outflow orifice coefficient c in q = c*sqrt(2 g h) [m3/s]", "m2", 0.0),
         _r("h_max", "parameter", 2.0, "upper level limit", "m", 0.0),
         _STEP),
    ),
    "Pipes": FmuSpec(
        "Pipes", "plant:Pipes", "dablib_fmi_pipes_slave",
        "Example IV pump and installations: P1 = P0 - 1000 F, P2 = 2.2 MPa + 10000 (h + 5) + "
        "100 F [Pa], F in t/h",
        (_r("F", "input", 0.0, "total flow", "t/h", nominal=10.0),
         _r("h", "input", 0.9, "tank level", "m", 0.0, None),
         _r("P1", "output", None, "valve inlet pressure", "Pa", nominal=1e6),
         _r("P2", "output", None, "valve outlet pressure", "Pa", nominal=1e6),
         _r("P0", "parameter", 3.5e6, "pump pressure", "Pa", 0.0, None, 1e6),
         _STEP),
    ),
    "FGen": FmuSpec(
        "FGen", "plant:FGen", "dablib_fmi_fgen_slave",
        "DABLib FGen + FSel: one scheduled fault (From, To, MFS, FDT, FSD) as the fault vector "
        "f[1..19] of the process blocks (blocks.md sections 11, 12)",
        (*[_r(f"f[{i}]", "output", None, f"fault vector element f{i}: the scheduled fault if "
              f"fault = {i}, else 0", "1", -1.0, 1.0) for i in range(1, N_FAULTS + 1)],
         *_fault_params(), _STEP),
    ),
    "Controller": FmuSpec(
        "Controller", "plant:Controller", "dablib_fmi_controller_slave",
        "Example IV P level controller: e = PV - SP, lag 1/(T s + 1), gain, output 0..1",
        (_r("PV", "input", 0.0, "measured level PV' (normalised)", "1", 0.0, 1.0),
         _r("CV", "output", None, "control value", "1", 0.0, 1.0),
         _r("SP", "parameter", 0.5, "set point (normalised level)", "1", 0.0, 1.0),
         _r("gain", "parameter", 100.0, "proportional gain P", "1"),
         _r("time_constant", "parameter", 0.5, "error filter time constant T", "s", 0.0),
         _STEP),
    ),
}
FMUS.update(PLANT_FMUS)
