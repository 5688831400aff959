"""The FMI side of dablib-fmi: FMU variable tables and the pythonfmu slave base class.

Spec: interface.md §2.  :data:`FMUS` lists, per FMU (``ACT``, ``ExtAct``, ``ProcAct``, ``DGen``
and the Example IV plant FMUs of :data:`PLANT_FMUS`, docs/example4.md), every variable with
its causality, type, unit, range, start value and description; the build
(:mod:`dablib_fmi.fmu_build`) writes the modelDescription.xml from it, and
:class:`FmuSlave` registers the same variables in the same order (so the value references
agree).  The slaves in ``fmu_src/`` are one-line subclasses; all the model is in
:class:`dablib_fmi.simulation.Engine` (plant FMUs: :mod:`dablib_fmi.fmu_plant`).

Robustness rules of the slave (pythonfmu 0.7.0 turns every Python exception into fmi2Fatal
and, on that path, releases its instance twice):

* no callback ever raises: errors are logged with status fmi2Error and the call returns
  normally; the FMU's native shim (``fmu_src/dablib_fmi_shim.c``) turns a call that logged an
  error into the return value fmi2Error;
* bad parameters are refused at fmi2ExitInitializationMode, a communication step that is
  not a multiple of ``step_size`` (or too long) is refused at fmi2DoStep and changes nothing;
  a failed initialisation or step puts the instance in error (kept by the shim).
"""

from __future__ import annotations

import ctypes
import json
import os
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

# inside an FMU this is the pythonfmu bundled in its resources/, at build time the installed one
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from dablib_fmi import __version__
from dablib_fmi import kernel as K
from dablib_fmi._jit import _package_digest
from dablib_fmi.faults import N_FAULTS, FaultSchedule
from dablib_fmi.scenarios import MODES, scenario
from dablib_fmi.simulation import DEFAULT_SEEDS, Engine, check_step

__all__ = ["Var", "FmuSpec", "FMUS", "PLANT_FMUS", "BUILD_INFO", "FmuSlave", "pin_module",
           "source_digest"]

#: Build information file in every FMU's resources/ (written by dablib_fmi.fmu_build).
BUILD_INFO = "dablib_fmi_build.json"
#: Log category of a refused call (state unchanged); the native shim reports it as
#: fmi2Error with the category logStatusError and keeps the instance usable.
REFUSED = "dablibRefused"
#: Most solver steps in one fmi2DoStep: far above any real communication step (62 days at
#: 0.0025 s); a larger one (1e20 s) would reach the numba kernel as a type error.
MAX_STEPS = 2**31 - 1


def source_digest() -> str:
    """SHA-256 prefix over the installed dablib_fmi sources (the FMU/package version check)."""
    return _package_digest()


def pin_module(module_globals: dict) -> None:
    """Hold one extra reference to a slave module's ``__dict__``.

    pythonfmu 0.7.0's native loader (``findClass``) releases the slave module's globals once
    per fmi2Instantiate although it only borrowed them; the dictionary is then freed one
    release too early during interpreter shutdown, which aborts the host process at exit
    (a use-after-free, pythonfmu issue #229).  Every slave module calls this at module level;
    the loader executes the module body once per instantiation, so each lost reference is
    replaced and the dictionary simply stays alive until the process ends.  The reference is
    a C-level one (not a container), so the cycle collector counts it as external.
    """
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(module_globals))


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
    out: int | None = None  # output: index into dablib_fmi.kernel.OUT_NAMES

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


def _signed32(value: int) -> int:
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
        Var("fault_end", "Real", "parameter", 1e30,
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
        Var(f"seed_{ch}", "Integer", "parameter", _signed32(DEFAULT_SEEDS[ch]),
            f"noise seed of the {ch} transducer (DABLib default, mod 2^32 as signed 32-bit)")
        for ch in channels
    ]
    vs.append(Var("noise_seed", "Integer", "parameter", 0,
                  "0 = the per-channel seeds; > 0 derives all nine channel seeds from it "
                  "(numpy SeedSequence, dablib_fmi.simulation.channel_seeds)", min=0))
    return vs


def _solver_params() -> list[Var]:
    return [
        Var("solver", "Integer", "parameter", 4, "fixed-step solver: 4 = ode4, 5 = ode5",
            min=4, max=5),
        Var("step_size", "Real", "parameter", 0.0025,
            "internal solver step; every communication step must be a multiple of it", "s",
            0.0, 1.0),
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
                   "0 = DABLib's channel seeds; > 0 derives all channel seeds from it", min=0)]
            + _solver_params()
        ),
    ),
}


# ---- Example IV plant FMUs (docs/example4.md); their models are dablib_fmi.fmu_plant ----
def _r(name: str, causality: str, start, description: str, unit: str | None = None,
       lo=None, hi=None, nominal=None) -> Var:
    return Var(name, "Real", causality, start, description, unit, lo, hi, nominal)


def _f_inputs() -> list[Var]:
    return [_r(f"f[{i}]", "input", 0.0, f"fault vector element f{i}, -1..1", "1", -1.0, 1.0)
            for i in range(1, N_FAULTS + 1)]


_STEP = Var("step_size", "Real", "parameter", 0.0025,
            "internal step; every communication step must be a multiple of it", "s", 0.0, 1.0)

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
         Var("seed", "Integer", "parameter", _signed32(546547567568),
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


def _pythonfmu_var(v: Var, getter, setter):
    cls = {"Real": Real, "Integer": Integer, "Boolean": Boolean}[v.type]
    return cls(v.name, causality=getattr(Fmi2Causality, v.causality),
               variability=getattr(Fmi2Variability, v.fmi_variability),
               description=v.description, getter=getter, setter=setter)


def _guarded(default):
    """Decorator: log any exception as fmi2Error and return ``default`` (never raise)."""

    def wrap(fn):
        def inner(self, *args):
            try:
                return fn(self, *args)
            except Exception as exc:  # noqa: BLE001 - an FMU callback must never raise
                self._fail(f"{fn.__name__}: {type(exc).__name__}: {exc}")
                return default(*args) if callable(default) else default

        inner.__name__ = fn.__name__
        inner.__doc__ = fn.__doc__
        return inner

    return wrap


class FmuSlave(Fmi2Slave):
    """pythonfmu slave of one dablib-fmi FMU: variables of :data:`FMUS`, model in Engine.

    Subclasses set :attr:`model` (the FMU name).  Outputs are evaluated after every
    fmi2DoStep (and at fmi2ExitInitializationMode) by :meth:`Engine.outputs`, with the inputs
    that were held over the step.
    """

    model: ClassVar[str] = ""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.spec = FMUS[self.model]
        self.modelName = self.model  # pythonfmu names the binaries after it
        self._error: str | None = None
        self._engine: Engine | None = None
        self._running = False
        self._v: dict[str, Any] = {v.name: v.start for v in self.spec.variables}
        for v in self.spec.variables:
            if v.start is None:
                self._v[v.name] = 0.0
            setter = None if v.causality == "output" else self._setter(v)
            self.register_variable(_pythonfmu_var(v, self._getter(v.name), setter))
        self._outs = [(v.name, v.out) for v in self.spec.variables if v.out is not None]
        self._inputs = [v.name for v in self.spec.variables
                        if v.causality == "input" and not v.name.startswith("f[")]
        self._faults = [f"f[{i}]" for i in range(1, N_FAULTS + 1)]
        self._build_error = self._check_build(kwargs.get("resources"))

    # ---- variables ----
    def _getter(self, name: str):
        return lambda: self._v[name]

    def _setter(self, v: Var):
        conv = {"Real": float, "Integer": int, "Boolean": bool}[v.type]
        fixed = v.causality == "parameter"

        def set_value(value) -> None:
            if fixed and self._running:
                self._fail(f"parameter {v.name} is fixed: it cannot be changed after "
                           "initialisation (use fmi2Reset)")
                return
            self._v[v.name] = conv(value)

        return set_value

    def _check_build(self, resources: str | None) -> str | None:
        """None if this FMU was built from the installed dablib_fmi sources, else the reason."""
        path = os.path.join(resources or "", BUILD_INFO)
        try:
            with open(path, encoding="utf-8") as fh:
                info = json.load(fh)
        except (OSError, ValueError) as exc:
            return (f"{self.model}.fmu has no readable {BUILD_INFO} ({exc}); build the FMUs "
                    "with `dablib-fmi build`")
        digest = source_digest()
        if info.get("digest") != digest or info.get("model") != self.model:
            return (f"{self.model}.fmu was built from dablib-fmi {info.get('version')} "
                    f"(sources {info.get('digest')}) but this Python has dablib-fmi "
                    f"{__version__} (sources {digest}) installed; rebuild the FMU with "
                    "`dablib-fmi build` or install the dablib-fmi it was built with")
        return None

    def _fail(self, message: str) -> None:
        """Log ``message`` with fmi2Error and remember it (the FMU refuses to step on)."""
        if self._error is None:
            self._error = message
        self.log(f"{self.model}: {message}", Fmi2Status.error)

    # ---- the model ----
    def _make_engine(self) -> Engine:
        v = self._v
        solver = {4: "ode4", 5: "ode5"}.get(v["solver"])
        if solver is None:
            raise ValueError(f"solver must be 4 (ode4) or 5 (ode5), got {v['solver']!r}")
        h = v["step_size"]
        if self.spec.block == "DGen":
            try:
                sc = scenario(v["fault"], v["mode"])
            except ValueError as exc:
                raise ValueError(f"fault = {v['fault']}, mode = {v['mode']}: {exc} (mode "
                                 + ", ".join(f"{i} = {m}" for i, m in enumerate(MODES, 1))
                                 + ")") from None
            eng = Engine("Act", noise=True, schedule=sc.schedule, solver=solver, step_size=h,
                         noise_seed=v["noise_seed"], sources="dgen")
            self._per_second = check_step(h, 1.0, "DGen's 1 s sample time")
            return eng
        schedule = FaultSchedule(v["fault"], v["fault_strength"], v["fault_start"], v["fault_end"],
                                 v["fault_development_time"], v["fault_direction"])
        noise = "noise_enabled" in v
        noise_seed = v["noise_seed"] if noise else 0
        # noise_seed > 0 derives every channel seed; 0 keeps the seed_* parameters
        seeds = None if noise_seed else {n[5:]: v[n] for n in v if n.startswith("seed_")}
        return Engine(self.spec.block, noise=noise and bool(v["noise_enabled"]),
                      schedule=schedule, solver=solver, step_size=h, noise_seed=noise_seed,
                      seeds=seeds or None)

    def _set_engine_inputs(self) -> None:
        v = self._v
        kw = {n: v[n] for n in self._inputs}
        self._engine.set_inputs(f=[v[n] for n in self._faults], **kw)

    def _publish(self, y: np.ndarray, held: np.ndarray | None = None) -> None:
        for name, i in self._outs:
            src = held if held is not None and name != "f" else y
            self._v[name] = float(src[i])

    # ---- FMI callbacks ----
    @_guarded(None)
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        """fmi2SetupExperiment: the model starts at rest at t = 0 s."""
        if start_time != 0.0:
            self._fail(f"startTime must be 0 s (the model starts at rest at t = 0), got "
                       f"{start_time!r}")

    @_guarded(None)
    def exit_initialization_mode(self) -> None:
        """fmi2ExitInitializationMode: check the parameters, create the Engine, outputs at 0."""
        if self._build_error:
            self._fail(self._build_error)
            return
        if self._error:
            self._fail(self._error)
            return
        try:
            self._engine = self._make_engine()
        except ValueError as exc:
            self._fail(f"invalid parameters: {exc}")
            return
        self._running = True
        if self.spec.block != "DGen":
            self._set_engine_inputs()
            self._publish(self._engine.outputs())
        else:
            self._held = self._engine.outputs()
            self._publish(self._held, self._held)

    @_guarded(False)
    def do_step(self, current_time: float, step_size: float) -> bool:
        """fmi2DoStep: advance by ``step_size`` [s] (a multiple of the parameter step_size)."""
        eng = self._engine
        if eng is None:
            self._fail(self._error or "fmi2DoStep before a successful initialisation")
            return False
        # A refused step changes nothing and the next valid step proceeds: it is logged with
        # the category REFUSED, which the native shim returns as fmi2Error without putting
        # the instance in error (the shim keeps the FMI error state, fmu_src/dablib_fmi_shim.c).
        try:
            n = check_step(eng.step_size, step_size, "communication step size")
            if n > MAX_STEPS:
                raise ValueError(f"communication step size = {step_size!r} s is too long: at "
                                 f"most {MAX_STEPS} steps of step_size = {eng.step_size!r} s "
                                 f"({MAX_STEPS * eng.step_size:.6g} s) per fmi2DoStep")
        except ValueError as exc:
            self.log(f"{self.model}: {exc}", Fmi2Status.error, REFUSED)
            return False
        if abs(current_time - eng.time) > 1e-9 * max(1.0, abs(current_time)):
            self.log(f"{self.model}: communication point {current_time!r} s does not match the "
                     f"FMU time {eng.time!r} s", Fmi2Status.error, REFUSED)
            return False
        if self.spec.block != "DGen":
            self._set_engine_inputs()
            eng.do_step(n)
            self._publish(eng.outputs())
            return True
        per = self._per_second
        k, end = eng.steps, eng.steps + n
        while k < end:
            nxt = min(end, (k // per + 1) * per)
            eng.do_step(nxt - k)
            k = nxt
            if k % per == 0:
                self._held = eng.outputs()
        self._publish(eng.outputs(), self._held)
        return True

    # ---- variable access: never raises (pythonfmu's own raises on a bad value reference) ----
    @_guarded(lambda kind, vrs: [0] * len(vrs))
    def _get(self, kind: type, vrs: list[int]) -> list:
        out = []
        for vr in vrs:
            var = self.vars.get(vr)
            if not isinstance(var, kind):
                self._fail(f"no {kind.__name__} variable has value reference {vr}")
                out.append(0)
            else:
                out.append(var.getter())
        return out

    @_guarded(None)
    def _set(self, kind: type, vrs: list[int], values: list) -> None:
        for vr, value in zip(vrs, values):
            var = self.vars.get(vr)
            if not isinstance(var, kind):
                self._fail(f"no {kind.__name__} variable has value reference {vr}")
            elif var.setter is None:
                self._fail(f"{var.name} is an output: it cannot be set")
            else:
                var.setter(value)

    def get_real(self, vrs: list[int]) -> list[float]:
        return [float(x) for x in self._get(Real, vrs)]

    def get_integer(self, vrs: list[int]) -> list[int]:
        return [int(x) for x in self._get(Integer, vrs)]

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return [bool(x) for x in self._get(Boolean, vrs)]

    def get_string(self, vrs: list[int]) -> list[str]:
        return [str(x) for x in self._get(String, vrs)]

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._set(Real, vrs, values)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set(Integer, vrs, values)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set(Boolean, vrs, values)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set(String, vrs, values)

    @_guarded(lambda: {})
    def _get_fmu_state(self) -> dict:
        """fmi2GetFMUstate: variables, status and the simulation state (JSON-able)."""
        state: dict[str, Any] = {"values": dict(self._v), "error": self._error,
                                 "running": self._running}
        state.update(self._simulation_state())
        return state

    @_guarded(None)
    def _set_fmu_state(self, state: dict) -> None:
        """fmi2SetFMUstate: restore a state of :meth:`_get_fmu_state` bit for bit."""
        if not isinstance(state, dict) or "values" not in state:
            self._fail(f"fmi2SetFMUstate: not a state of this FMU ({state!r:.80})")
            return
        self._v.update(state["values"])
        self._error = state["error"]
        self._running = state["running"]
        self._restore_simulation(state)

    def _simulation_state(self) -> dict:
        """The engine state and DGen's held sample; empty before initialisation."""
        if self._engine is None:
            return {}
        state: dict[str, Any] = {"engine": [a.tolist() for a in self._engine.get_state()]}
        if self.spec.block == "DGen":
            state["held"] = self._held.tolist()
        return state

    def _restore_simulation(self, state: dict) -> None:
        """Rebuild the engine from :meth:`_simulation_state` (none if the state has none)."""
        if "engine" not in state:
            self._engine = None
            return
        self._engine = self._make_engine()
        xc, ds, ist, u, f = state["engine"]
        self._engine.set_state((np.array(xc, dtype=np.float64),
                                np.array(ds, dtype=np.float64),
                                np.array(ist, dtype=np.int64),
                                np.array(u, dtype=np.float64),
                                np.array(f, dtype=np.float64)))
        if self.spec.block == "DGen":
            self._held = np.array(state["held"], dtype=np.float64)

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        """fmi2SerializeFMUstate: JSON (floats are written repr-exact)."""
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict:
        """fmi2DeSerializeFMUstate; bytes that are not a state give a state that is refused."""
        try:
            return json.loads(data.decode("utf-8"))
        except Exception:  # noqa: BLE001 - must not raise into the native wrapper
            return {"invalid": True}
