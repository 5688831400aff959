"""The FMI-version-independent slave runtime of the dablib-fmi FMUs (interface.md §2).

:class:`SlaveLogic` is everything a dablib-fmi slave does (variables of
:data:`dablib_fmi.fmi.variables.FMUS` in their order, so the value references agree with the
modelDescription.xml; parameter checks, the model in :class:`dablib_fmi.sim.engine.Engine`,
state save/restore, error handling) on no FMI library: the FMI 2.0 slaves
(:mod:`dablib_fmi.fmi.slave`, pythonfmu) and the FMI 3.0 slaves (:mod:`dablib_fmi.fmi.slave3`,
pythonfmu3) put it in front of their library's base class and name the library's variable
classes and status enum (:attr:`SlaveLogic.VARIABLES`, ``CAUSALITY``, ``VARIABILITY``,
``STATUS``).  This module imports neither library, so an FMI 3.0 FMU (which carries pythonfmu3
only) can run it.

Robustness rules of the slave (pythonfmu 0.7.0 and pythonfmu3 turn every Python exception
into a fatal status and, on that path, release their instance twice):

* no callback ever raises: errors are logged with status Error and the call returns
  normally; the FMU's native shim (``fmu_src/dablib_fmi_shim.c``, ``dablib_fmi_shim3.c``)
  turns a call that logged an error into the return value fmi2Error/fmi3Error;
* bad parameters are refused at ExitInitializationMode, a communication step that is
  not a multiple of ``step_size`` (or too long) is refused at DoStep and changes nothing;
  a failed initialisation or step puts the instance in error (kept by the shim);
* DeSerializeFMUstate refuses bytes that are not a state of this FMU build (format tag,
  model identifier, GUID, version, array shapes) with an error and leaves the instance as
  it was.

Inside an FMU this module is part of the FMU's own dablib_fmi copy, imported under the
private name ``_dablib_fmi_<digest>`` (fmu_src/dablib_fmi_boot.py, interface.md §2.1).
"""

from __future__ import annotations

import gc
import json
import math
import os
import re
import sys
import weakref
from math import isfinite
from typing import Any, ClassVar

import numpy as np

from ..model import COLD_START_S, kernel_cache_cold
from ..model import kernel as K
from ..model._jit import JIT, NUMBA_ERROR, cache_warning
from ..model.faults import N_FAULTS, FaultSchedule
from ..model.noise import GEN_STATE_MAX, GEN_STATE_MIN
from ..sim.engine import Engine, check_step
from ..sim.scenarios import MODES, scenario
from ..version import __version__
from .variables import BUILD_INFO, FMUS, Var

__all__ = ["SlaveLogic", "DGenLogic", "INTERPRETED_SLOWDOWN", "MAX_STEPS", "REFUSED",
           "STATE_FORMAT", "FMI2_CALLS", "FMI3_CALLS", "accessors", "guarded", "printable"]

#: Log category of a refused call (state unchanged); the native shim reports it as
#: fmi2Error with the category logStatusError and keeps the instance usable.
REFUSED = "dablibRefused"
#: Most solver steps in one fmi2DoStep: far above any real communication step (62 days at
#: 0.0025 s); a larger one (1e20 s) would reach the numba kernel as a type error.
MAX_STEPS = 2**31 - 1
#: The FMI 2.0 / FMI 3.0 functions named in log messages (SlaveLogic.CALLS).
FMI2_CALLS = {"reset": "fmi2Reset", "do_step": "fmi2DoStep", "set_state": "fmi2SetFMUstate",
              "deserialize": "fmi2DeSerializeFMUstate", "terminate": "fmi2Terminate",
              "exit_init": "fmi2ExitInitializationMode", "set": "fmi2Set{}"}
FMI3_CALLS = {"reset": "fmi3Reset", "do_step": "fmi3DoStep", "set_state": "fmi3SetFMUState",
              "deserialize": "fmi3DeserializeFMUState", "terminate": "fmi3Terminate",
              "exit_init": "fmi3ExitInitializationMode", "set": "fmi3Set{}"}
#: Format tag of the serialised FMU states (fmi2SerializeFMUstate).
STATE_FORMAT = "dablib-fmi FMU state 1"
#: The top-level name of this copy of the package (``_dablib_fmi_<digest>`` inside an FMU).
_PKG = __name__.split(".")[0]
#: Wall-time factor of the interpreted model against the numba kernel, rounded down: Act,
#: ode4, noise on, 1 s held steps of 0.0025 s: 170 ms against 0.395 ms per simulated second,
#: 430x (2026-12-17, docs/fmu.md).
INTERPRETED_SLOWDOWN = 400


def _in_range(v: Var, value) -> bool:
    """Whether ``value`` lies in the variable's declared [min, max] (NaN never does)."""
    if v.type == "Boolean":
        return True
    if value != value:  # NaN
        return False
    return (v.min is None or value >= v.min) and (v.max is None or value <= v.max)


def _range_text(v: Var) -> str:
    lo = "-inf" if v.min is None else f"{v.min!r}"
    hi = "inf" if v.max is None else f"{v.max!r}"
    return f"{lo}..{hi}"


def printable(text: str) -> str:
    """``text`` as valid UTF-8 text: surrogate-escaped bytes (``os.fsdecode`` of a name) read as
    UTF-8, with U+FFFD for what is not UTF-8 and for any other lone surrogate; text that is
    valid already is returned as it is."""
    try:
        text.encode("utf-8")
        return text
    except UnicodeEncodeError:
        raw = b"".join(bytes([ord(c) - 0xDC00]) if "\udc80" <= c <= "\udcff"  # an escaped byte
                       else "\ufffd".encode() if "\ud800" <= c <= "\udfff"  # another surrogate
                       else c.encode() for c in text)
        return raw.decode("utf-8", "replace")


def guarded(default):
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


def accessors(kind: type, conv: type) -> tuple:
    """The get and set callbacks of one variable class ``kind`` (values converted by ``conv``):
    ``get_real, set_real = accessors(Real, float)``; they never raise (SlaveLogic._get/_set).

    Every communication step calls them once per connection, so the common case takes a
    short path on tables of value references made once per instance
    (:meth:`SlaveLogic._fast_tables`): a get of variables held in the values, a set of Real
    inputs to finite floats.  Anything else (an unknown value reference, an output, a
    parameter, a value that is not a finite float, FMI 3.0's ``time``) goes from there on
    through :meth:`SlaveLogic._get`/:meth:`SlaveLogic._set`, with their checks and messages.
    """

    def get(self, vrs: list[int]) -> list:
        if type(vrs) is list:
            try:
                names = (self._tables.get(kind) or self._fast_tables(kind))[0]
                v = self._v
                return [conv(v[names[vr]]) for vr in vrs]
            except Exception:  # noqa: BLE001 - the checked path below logs what is wrong
                pass
        return self._get(kind, vrs, conv)

    def put(self, vrs: list[int], values: list) -> None:
        i = 0
        if type(vrs) is list and type(values) is list and not self._terminated:
            try:
                inputs = (self._tables.get(kind) or self._fast_tables(kind))[1]
                v = self._v
                for vr, value in zip(vrs, values):
                    name = inputs.get(vr)
                    if name is None or type(value) is not float or not isfinite(value):
                        break
                    v[name] = value  # what the input's setter stores (float(value) is value)
                    i += 1
                else:
                    return
            except Exception:  # noqa: BLE001 - the checked path below logs what is wrong
                pass
            if i:
                vrs, values = vrs[i:], values[i:]
        self._set(kind, vrs, values)

    return get, put


class SlaveLogic:
    """One dablib-fmi FMU slave: variables of :data:`FMUS`, model in Engine, on no FMI library.

    Put before the library's slave base class; subclasses set :attr:`model` (the FMU name).
    Outputs are evaluated after every DoStep (and at ExitInitializationMode) by
    :meth:`Engine.outputs`, with the inputs that were held over the step.
    """

    model: ClassVar[str] = ""
    #: whether the model runs :mod:`dablib_fmi.model.kernel` (the plant FMUs do not)
    uses_kernel: ClassVar[bool] = True
    #: the FMI library's variable classes by :attr:`Var.type`, its causality and variability
    #: enums and its status enum (set by the FMI 2.0 and FMI 3.0 slaves)
    VARIABLES: ClassVar[dict[str, type]] = {}
    CAUSALITY: ClassVar[Any] = None
    VARIABILITY: ClassVar[Any] = None
    STATUS: ClassVar[Any] = None
    #: the modelDescription.xml attribute that names this build (FMI 3.0: instantiationToken)
    GUID_ATTRIBUTE: ClassVar[str] = "guid"
    #: the FMI functions that log messages name, in this FMU's FMI version (:data:`FMI3_CALLS`)
    CALLS: ClassVar[dict[str, str]] = FMI2_CALLS

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.spec = FMUS[self.model]
        self.modelName = self.model  # pythonfmu names the binaries after it
        self._error: str | None = None
        self._engine: Engine | None = None
        self._running = False
        self._terminated = False
        #: ((solver step, communication step, its type), solver steps): the last step checked
        self._step_checked: tuple = (None, 0)
        self._v: dict[str, Any] = {v.name: v.start for v in self.spec.variables}
        #: value reference -> variable of :attr:`spec` (the getter reads ``_v[name]``)
        self._registered: dict[int, Var] = {}
        self._tables: dict[type, tuple[dict[int, str], dict[int, str]]] = {}
        for v in self.spec.variables:
            if v.start is None:
                self._v[v.name] = 0.0
            setter = None if v.causality == "output" else self._setter(v)
            var = self._variable(v, self._getter(v.name), setter)
            self.register_variable(var)
            self._registered[var.value_reference] = v
        self._outs = [(v.name, v.out) for v in self.spec.variables if v.out is not None]
        self._inputs = [v.name for v in self.spec.variables
                        if v.causality == "input" and not v.name.startswith("f[")]
        self._faults = [f"f[{i}]" for i in range(1, N_FAULTS + 1)]
        self._build_error = self._check_build(kwargs.get("resources"))
        start, error = self._instance_start(kwargs.get("resources"))
        self._v.update(start)
        self._build_error = self._build_error or error
        self._guid = self._read_guid(kwargs.get("resources"), self.GUID_ATTRIBUTE)
        _INSTANCES.add(self)
        if self.uses_kernel and kernel_cache_cold():
            # the first fmi2ExitInitializationMode/fmi2DoStep compiles: say so, hosts may wait.
            # A warning (FMI 2.0 §2.1.3: the host is expected to show it to the user); with
            # fmi2OK it would be debug logging, shown only with loggingOn (§2.1.5)
            self.log(f"{self.model}: compiling the model kernel, first use on this machine, "
                     f"~{COLD_START_S} s", self.STATUS.warning)
        if self.uses_kernel and cache_warning():  # an unwritable kernel cache folder
            self.log(f"{self.model}: {cache_warning()}", self.STATUS.warning)

    # ---- variables ----
    def _variable(self, v: Var, getter, setter):
        """The FMI library's variable object of ``v``."""
        return self.VARIABLES[v.type](
            v.name, causality=getattr(self.CAUSALITY, v.causality),
            variability=getattr(self.VARIABILITY, v.fmi_variability),
            description=v.description, getter=getter, setter=setter)

    def _getter(self, name: str):
        return lambda: self._v[name]

    def _fast_tables(self, kind: type) -> tuple[dict[int, str], dict[int, str]]:
        """(value reference -> name of each variable of class ``kind`` that reads its value
        from ``_v``, the same for the Real inputs among them, whose setter stores a finite
        float as it is): the short paths of :func:`accessors`, made at the first call."""
        tables = self._tables.get(kind)
        if tables is None:
            names: dict[int, str] = {}
            inputs: dict[int, str] = {}
            for vr, var in self.vars.items():
                v = self._registered.get(vr)
                if v is None or not isinstance(var, kind) or var.name != v.name:
                    continue
                names[vr] = v.name
                if v.causality == "input" and v.type == "Real" and var.setter is not None:
                    inputs[vr] = v.name
            tables = self._tables[kind] = (names, inputs)
        return tables

    def _setter(self, v: Var):
        conv = {"Real": float, "Integer": int, "Boolean": bool}[v.type]
        fixed = v.causality == "parameter"

        def set_value(value) -> None:
            if fixed and self._running:
                self._fail(f"parameter {v.name} is fixed: it cannot be changed after "
                           f"initialisation (use {self.CALLS['reset']})")
                return
            value = conv(value)
            if v.causality == "input" and v.type == "Real" and not math.isfinite(value):
                # refused where it is known, naming the input (FMI 2.0 §2.1.3: the value
                # is not taken, the instance stays usable)
                self.log(f"{self.model}: input {v.name} = {value!r} refused: it must be a "
                         f"finite number ({v.description}); the previous value "
                         f"{self._v[v.name]!r} is kept", self.STATUS.error, REFUSED)
                return
            if fixed and not _in_range(v, value):
                # the modelDescription's min/max (dablib_fmi.fmi.variables, from
                # dablib_fmi.parsers) are the slave's set check: refuse, keep the old value
                self._fail(f"parameter {v.name} = {value!r} is outside its range "
                           f"{_range_text(v)} ({v.description})")
                return
            self._v[v.name] = value

        return set_value

    def _check_build(self, resources: str | None) -> str | None:
        """None if this FMU's build information matches this copy of the package, else why.

        Inside an FMU the package is the FMU's own copy ``_dablib_fmi_<digest>`` (its digest
        was checked when it was loaded); outside one (the build) there is nothing to check.
        """
        if not _PKG.startswith("_dablib_fmi_"):
            return None
        path = os.path.join(resources or "", BUILD_INFO)
        try:
            with open(path, encoding="utf-8") as fh:
                info = json.load(fh)
        except (OSError, ValueError) as exc:
            return (f"{self.model}.fmu has no readable {BUILD_INFO} ({exc}); build the FMUs "
                    "with `dablib-fmi build`")
        if _PKG != f"_dablib_fmi_{info.get('digest')}" or info.get("model") != self.model:
            # a damaged FMU (dablib_fmi_boot.slave_base picks each FMU's own copy)
            return (f"this {info.get('model')}.fmu was built from dablib-fmi "
                    f"{info.get('version')} (sources {info.get('digest')}), but this process "
                    f"runs {self.model} from {_PKG} (loaded first, by another build of the FMU "
                    "or a damaged one); use one build per process, or rebuild the FMU with "
                    "`dablib-fmi build`")
        return None

    def _instance_start(self, resources: str | None) -> tuple[dict[str, Any], str | None]:
        """The start values of an instance FMU, and why they are refused (or None).

        An SSP system carries one instance FMU per component whose parameters differ from
        the FMU's (:func:`dablib_fmi.fmi.ssp.write_example4_ssp`): a copy whose build
        information names them (``"start"``) and whose modelDescription.xml declares them as
        start values, so that a master that applies no SSP parameter binding (fmpy.ssp) runs
        the component as bound.  Outside an FMU, or in a plain FMU: none.
        """
        if not _PKG.startswith("_dablib_fmi_"):
            return {}, None
        try:
            with open(os.path.join(resources or "", BUILD_INFO), encoding="utf-8") as fh:
                start = json.load(fh).get("start") or {}
        except (OSError, ValueError, AttributeError):
            return {}, None  # _check_build reports an unreadable file
        params = {v.name: v for v in self.spec.variables if v.causality == "parameter"}
        out: dict[str, Any] = {}
        for name, value in dict(start).items():
            v = params.get(name)
            conv = {"Real": float, "Integer": int, "Boolean": bool}.get(v.type) if v else None
            if conv is None or isinstance(value, bool) != (v.type == "Boolean") \
                    or not _in_range(v, conv(value)):
                return {}, (f"{self.model}.fmu: the start value {name} = {value!r} of its "
                            f"{BUILD_INFO} is not a parameter value of {self.model}")
            out[name] = conv(value)
        return out, None

    @staticmethod
    def _read_guid(resources: str | None, attribute: str = "guid") -> str:
        """The GUID of the FMU (FMI 3.0: ``attribute="instantiationToken"``) from
        modelDescription.xml beside resources/ ('' if unknown)."""
        try:
            with open(os.path.join(resources or "", os.pardir, "modelDescription.xml"),
                      "rb") as fh:
                head = fh.read(4096).decode("utf-8", "replace")
        except OSError:
            return ""
        m = re.search(rf'\s{attribute}="([^"]*)"', head)
        return m.group(1) if m else ""

    def log(self, msg: str, *args: Any, **kwargs: Any) -> None:
        """The FMI library's log, with ``msg`` made encodable as UTF-8: a path decoded with
        surrogates (a byte that is not UTF-8 in a folder name; any non-ASCII byte where the
        interpreter's file system encoding is ASCII) made pythonfmu's strict encode return
        NULL, which crashed the host (FMI 2.0) or failed the call (FMI 3.0).  Such bytes are
        shown as U+FFFD, valid text is passed unchanged."""
        super().log(printable(msg), *args, **kwargs)

    def _fail(self, message: str) -> None:
        """Log ``message`` with status Error (fmi2Error, fmi3Error) and remember it (the FMU
        refuses to step on)."""
        if self._error is None:
            self._error = message
        self.log(f"{self.model}: {message}", self.STATUS.error)

    # ---- the model (DGenSlave overrides these four) ----
    def _solver(self) -> str:
        """The solver name of the parameter ``solver`` (ValueError for another value)."""
        solver = {4: "ode4", 5: "ode5"}.get(self._v["solver"])
        if solver is None:
            raise ValueError(f"solver must be 4 (ode4) or 5 (ode5), got {self._v['solver']!r}")
        return solver

    def _make_engine(self) -> Engine:
        v = self._v
        solver = self._solver()
        h = v["step_size"]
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

    def _publish(self, y: np.ndarray) -> None:
        values, v = y.tolist(), self._v  # Python floats, as float(y[i])
        for name, i in self._outs:
            v[name] = values[i]

    # ---- the simulation behind the callbacks (PlantSlave and DGenSlave override these) ----
    def _create(self) -> None:
        """Build the simulation from the parameters (ValueError for a bad one)."""
        self._engine = self._make_engine()

    def _clock(self) -> tuple[float, float] | None:
        """(internal step [s], current time [s]) of the simulation; None before initialisation."""
        eng = self._engine
        return None if eng is None else (eng.step_size, eng.time)

    def _start(self) -> None:
        """The outputs at t = 0 from the initial inputs."""
        self._set_engine_inputs()
        self._publish(self._engine.outputs())

    def _advance(self, n: int) -> None:
        """One communication step of ``n`` solver steps with the inputs held over it."""
        self._set_engine_inputs()
        self._engine.do_step(n)
        self._publish(self._engine.outputs())

    # ---- FMI callbacks ----
    @guarded(None)
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        """fmi2SetupExperiment: the model starts at rest at t = 0 s."""
        if start_time != 0.0:
            self._fail(f"startTime must be 0 s (the model starts at rest at t = 0), got "
                       f"{start_time!r}")

    @guarded(None)
    def exit_initialization_mode(self) -> None:
        """fmi2ExitInitializationMode: check the parameters, create the model, outputs at 0."""
        if self._build_error:
            self._fail(self._build_error)
            return
        if self._error:
            self._fail(self._error)
            return
        try:
            self._create()
        except ValueError as exc:
            self._fail(f"invalid parameters: {exc}")
            return
        self._running = True
        if not JIT:
            self.log(f"{self.model}: {_interpreted_reason()}", self.STATUS.warning)
        self._start()

    @guarded(None)
    def terminate(self) -> None:
        """fmi2Terminate / fmi3Terminate: the simulation has ended; later steps and setters
        are refused until Reset (FMI 3.0 §4.2.5; the FMI 2.0 shim refuses steps too); the
        getters still read the last values."""
        self._terminated = True

    def _refuse(self, message: str) -> bool:
        """Log a refused call (category :data:`REFUSED`: fmi2Error/fmi3Error, the instance
        unchanged and usable); returns False."""
        self.log(f"{self.model}: {message}", self.STATUS.error, REFUSED)
        return False

    @guarded(False)
    def do_step(self, current_time: float, step_size: float) -> bool:
        """fmi2DoStep: advance by ``step_size`` [s] (a multiple of the parameter step_size)."""
        # A refused step changes nothing and the next valid step proceeds: it is logged with
        # the category REFUSED, which the native shim returns as fmi2Error without putting
        # the instance in error (the shim keeps the FMI error state, fmu_src/dablib_fmi_shim.c).
        if self._terminated:
            return self._refuse(f"{self.CALLS['do_step']} after {self.CALLS['terminate']}: "
                                f"the simulation has ended (call {self.CALLS['reset']} to start "
                                "again)")
        clock = self._clock()
        if clock is None:
            if self._error:
                self._fail(self._error)
                return False
            # refused, not an error: a later initialisation proceeds (as FMI 2.0's shim does)
            return self._refuse(f"{self.CALLS['do_step']} before a successful initialisation "
                                f"(call {self.CALLS['exit_init']} first)")
        h, now = clock
        if not (isinstance(current_time, (int, float)) and math.isfinite(current_time)):
            return self._refuse(f"{self.CALLS['do_step']}: currentCommunicationPoint = "
                                f"{current_time!r} s must be a finite number")
        key = (h, step_size, type(step_size))
        checked = self._step_checked
        if key == checked[0]:  # a fixed-step master repeats the same step (a checked one:
            n = checked[1]  # finite, of the same type)
        else:
            if not (isinstance(step_size, (int, float)) and math.isfinite(step_size)):
                return self._refuse(f"{self.CALLS['do_step']}: communicationStepSize = "
                                    f"{step_size!r} s must be a finite number")
            try:
                n = check_step(h, step_size, "communication step size")
                if n > MAX_STEPS:
                    raise ValueError(f"communication step size = {step_size!r} s is too long: "
                                     f"at most {MAX_STEPS} steps of step_size = {h!r} s "
                                     f"({MAX_STEPS * h:.6g} s) per {self.CALLS['do_step']}")
            except ValueError as exc:
                return self._refuse(str(exc))
            self._step_checked = (key, n)
        if abs(current_time - now) > 1e-9 * max(1.0, abs(current_time)):
            return self._refuse(f"communication point {current_time!r} s does not match the "
                                f"FMU time {now!r} s")
        self._advance(n)
        return True

    # ---- variable access: never raises (pythonfmu's own raises on a bad value reference) ----
    @guarded(lambda kind, vrs, conv=None: [0] * len(vrs))
    def _get(self, kind: type, vrs: list[int], conv=None) -> list:
        out = []
        for vr in vrs:
            var = self.vars.get(vr)
            if not isinstance(var, kind):
                self._fail(f"no {kind.__name__} variable has value reference {vr}")
                out.append(0)
            else:
                out.append(var.getter() if conv is None else conv(var.getter()))
        return out

    @guarded(None)
    def _set(self, kind: type, vrs: list[int], values: list) -> None:
        if self._terminated:  # FMI 2.0 §4.2.4, FMI 3.0 §4.2: no setter in state Terminated
            names = [v.name if (v := self.vars.get(vr)) is not None else str(vr) for vr in vrs]
            self._refuse(f"{self.CALLS['set'].format(kind.__name__)} of {', '.join(names)} "
                         f"after {self.CALLS['terminate']}: the simulation has ended (call "
                         f"{self.CALLS['reset']} to start again)")
            return
        for vr, value in zip(vrs, values):
            var = self.vars.get(vr)
            if not isinstance(var, kind):
                self._fail(f"no {kind.__name__} variable has value reference {vr}")
            elif var.setter is None:
                self._fail(f"{var.name} is an output: it cannot be set")
            else:
                var.setter(value)

    @guarded(lambda: {})
    def _get_fmu_state(self) -> dict:
        """fmi2GetFMUstate: variables, status and the simulation state (JSON-able), under a
        header naming the format, this FMU (model identifier, GUID) and the version."""
        state: dict[str, Any] = {"values": dict(self._v), "error": self._error,
                                 "running": self._running}
        state.update(self._simulation_state())
        return {"format": STATE_FORMAT, "model": self.model, "guid": self._guid,
                "version": __version__, "state": state}

    @guarded(None)
    def _set_fmu_state(self, doc: dict) -> None:
        """fmi2SetFMUstate: restore a state of :meth:`_get_fmu_state` bit for bit.

        A state that is not one of this FMU is refused (fmi2Error, the instance unchanged).
        """
        why = doc.get("refused") if isinstance(doc, dict) else None
        why = why or self._state_mismatch(doc)
        if why:
            self.log(f"{self.model}: {self.CALLS['set_state']} refused: {why}", self.STATUS.error,
                     REFUSED)
            return
        state = doc["state"]
        self._v.update(state["values"])
        self._error = state["error"]
        self._running = state["running"]
        self._restore_simulation(state)

    def _simulation_state(self) -> dict:
        """The engine state; empty before initialisation."""
        if self._engine is None:
            return {}
        return {"engine": [a.tolist() for a in self._engine.get_state()]}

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

    @staticmethod
    def _fmu_state_to_bytes(doc: dict) -> bytes:
        """fmi2SerializeFMUstate: JSON (floats repr-exact) of the :meth:`_get_fmu_state` doc."""
        return json.dumps(doc).encode("utf-8")

    @classmethod
    def _fmu_state_from_bytes(cls, data: bytes) -> dict:
        """fmi2DeSerializeFMUstate: the state, after checking that it is one of this FMU.

        pythonfmu calls this on the slave class, not on the instance.  Refused with fmi2Error
        (the instance is left unchanged; fmi2SetFMUstate refuses the result again): bytes that
        are not JSON, another format tag, another model identifier, GUID or dablib-fmi
        version, or arrays of other shapes.  The check and its message need the instance (its
        GUID and log): with one live instance of this FMU in the process it is made here;
        with several, which one called is unknown, and fmi2SetFMUstate makes it.
        """
        try:
            why = None
            try:
                doc = json.loads(bytes(data).decode("utf-8"))
            except (UnicodeDecodeError, ValueError):
                doc, why = None, f"not a serialised FMU state ({len(data)} bytes of garbage)"
            live = cls._live_instances()
            if why is None and len(live) == 1:
                why = live[0]._state_mismatch(doc)
            if why is None:
                return doc  # a state of this FMU, or left to fmi2SetFMUstate to check
            if len(live) == 1:
                live[0].log(f"{live[0].model}: {cls.CALLS['deserialize']} refused: {why}",
                            cls.STATUS.error, REFUSED)
            return {"refused": why}
        except Exception as exc:  # noqa: BLE001 - must not raise into the native wrapper
            return {"refused": f"{type(exc).__name__}: {exc}"}

    @classmethod
    def _live_instances(cls) -> list:
        """The live instances of this slave class in the process."""
        if sum(1 for i in list(_INSTANCES) if type(i) is cls) > 1:
            gc.collect()  # freed instances may wait in a reference cycle (hold none here)
        return [i for i in list(_INSTANCES) if type(i) is cls]

    def _state_mismatch(self, doc: Any) -> str | None:
        """Why ``doc`` (a decoded serialised state) is not a state of this FMU; None if it is.

        Every field is checked (issue 19, class 5): the header, then each variable value's type
        and range (what its setter accepts), the status fields, and each simulation array's
        length, element type, finiteness and the ranges the kernel relies on
        (:meth:`_simulation_mismatch`).  A forged state therefore never reaches a getter or the
        kernel.  Never raises.
        """
        try:
            return self._header_mismatch(doc) or self._values_mismatch(doc["state"])
        except Exception as exc:  # noqa: BLE001 - a malformed document is refused, not raised
            return f"a malformed state ({type(exc).__name__}: {exc})"

    def _header_mismatch(self, doc: Any) -> str | None:
        if not isinstance(doc, dict) or doc.get("format") != STATE_FORMAT:
            tag = doc.get("format") if isinstance(doc, dict) else None
            return f"format tag {tag!r}, expected {STATE_FORMAT!r}"
        if set(doc) != _STATE_FIELDS:
            return f"the state has the fields {sorted(doc)}, expected {sorted(_STATE_FIELDS)}"
        for key, mine in (("model", self.model), ("guid", self._guid),
                          ("version", __version__)):
            if doc.get(key) != mine:
                return (f"a state of {key} {doc.get(key)!r}, this FMU has {key} {mine!r}"
                        + (" (another FMU's state)" if key != "version" else ""))
        return None

    def _values_mismatch(self, state: Any) -> str | None:
        if not isinstance(state, dict) or not isinstance(state.get("values"), dict):
            return "the state has no variable values"
        values = state["values"]
        if set(values) != set(self._v):
            return "the state's variables are not this FMU's variables"
        for v in self.spec.variables:
            why = _value_mismatch(v, values[v.name])
            if why:
                return f"variable {v.name}: {why}"
        if "error" not in state or not (state["error"] is None or type(state["error"]) is str):
            return f"the error status {state.get('error', '(none)')!r} is not a text or null"
        if type(state.get("running")) is not bool:
            return f"the running flag {state.get('running')!r} is not true or false"
        extra = set(state) - {"values", "error", "running"}
        if extra and extra != self._SIMULATION_FIELDS:
            return (f"the simulation part has the fields {sorted(extra)}, expected "
                    f"{sorted(self._SIMULATION_FIELDS)} or none")
        if state["running"] != bool(extra):  # initialised <=> a simulation to restore
            return (f"the running flag is {state['running']} but the state "
                    f"{'has' if extra else 'has no'} simulation part")
        return self._simulation_mismatch(state) if extra else None

    #: The fields of :meth:`_simulation_state` (all present after initialisation, else none).
    _SIMULATION_FIELDS: ClassVar[frozenset] = frozenset({"engine"})

    def _simulation_mismatch(self, state: dict) -> str | None:
        """Why the engine part of ``state`` does not fit this FMU's Engine; None if it does.

        The five arrays of :meth:`Engine.get_state` (xc, ds, ist, u, f) with this block's
        lengths; floats finite; ``ist`` integers: the step counter k in 0 .. 2^53, each noise
        generator state in the generator's cycle (a state outside it never yields an accepted
        pair: the kernel would loop forever), the source-table cursor 0 (FMU engines read no
        table).
        """
        arrays = state["engine"]
        want = _ENGINE_SHAPES.get(self.spec.block)
        if want is None:
            want = _ENGINE_SHAPES[self.spec.block] = tuple(
                np.shape(a) for a in _reference_engine(self.spec.block).get_state())
        if not isinstance(arrays, list) or len(arrays) != len(want):
            return f"the engine state has not {len(want)} arrays"
        for i, (a, shape) in enumerate(zip(arrays, want)):
            why = _array_mismatch(a, shape[0], integer=i == _IST)
            if why:
                return f"engine state array {i} ({_ENGINE_ARRAYS[i]}): {why}"
        ist = arrays[_IST]
        if not 0 <= ist[K.I_STEP] <= _MAX_STEP_COUNT:
            return f"the step counter k = {ist[K.I_STEP]} is outside 0..2^53"
        for c in range(K.N_CH):
            g = ist[K.GEN + c]
            if not GEN_STATE_MIN <= g <= GEN_STATE_MAX:
                return (f"noise generator state {c} = {g} is outside "
                        f"{GEN_STATE_MIN}..{GEN_STATE_MAX}")
        if ist[K.CURSOR] != 0:
            return f"the source-table cursor {ist[K.CURSOR]} is not 0"
        return None


def _value_mismatch(v: Var, value: Any) -> str | None:
    """Why ``value`` cannot be the value of variable ``v`` in a state; None if it can: the
    variable's type (Real: a float or int, Integer: an int in the 32-bit range, Boolean: a
    bool), a parameter within its declared [min, max], any other Real finite."""
    if v.type == "Boolean":
        return None if type(value) is bool else f"{value!r} is not a Boolean"
    if v.type == "Integer":
        if type(value) is not int or not -(2**31) <= value < 2**31:
            return f"{value!r} is not a 32-bit Integer"
    elif type(value) not in (float, int):
        return f"{value!r} is not a Real"
    if v.causality == "parameter":
        return None if _in_range(v, value) else f"{value!r} is outside {_range_text(v)}"
    if v.type == "Real" and not math.isfinite(value):
        return f"{value!r} is not finite"
    return None


def _array_mismatch(a: Any, length: int, *, integer: bool = False) -> str | None:
    """Why ``a`` is not a list of ``length`` finite floats (``integer``: 64-bit integers)."""
    if not isinstance(a, list) or len(a) != length:
        n = len(a) if isinstance(a, list) else type(a).__name__
        return f"{n} values, expected a list of {length}"
    for j, x in enumerate(a):
        if integer:
            if type(x) is not int or not -(2**63) <= x < 2**63:
                return f"element {j} = {x!r} is not a 64-bit integer"
        elif type(x) not in (float, int) or not math.isfinite(x):
            return f"element {j} = {x!r} is not a finite number"
    return None


#: The fields of a serialised state's header (SlaveLogic._get_fmu_state).
_STATE_FIELDS = frozenset({"format", "model", "guid", "version", "state"})
#: Engine.get_state's arrays, by position; the index of the integer one.
_ENGINE_ARRAYS = ("xc", "ds", "ist", "u", "f")
_IST = 2
#: The largest step counter a state may hold: integers up to 2^53 are exact as floats.
_MAX_STEP_COUNT = 2**53


_ENGINE_SHAPES: dict[str, tuple] = {}
#: The live slave instances of this process (fmi2DeSerializeFMUstate finds its caller here).
_INSTANCES: weakref.WeakSet = weakref.WeakSet()


def _reference_engine(block: str) -> Engine:
    """A default Engine of ``block`` (Act for DGen), for the shapes of its state arrays."""
    if block == "DGen":
        return Engine("Act", noise=True, sources="dgen")
    return Engine(block)


def pip_command(package: str) -> str:
    """``PYTHON -m pip install PACKAGE`` for the Python running this code: the interpreter of
    ``sys.prefix`` (an embedded Python's ``sys.executable`` is the host program), as
    ``pip_command`` of fmu_src/dablib_fmi_boot.py (which runs before this package imports)."""
    if os.name == "nt":
        names = [os.path.join(sys.prefix, "Scripts", "python.exe"),
                 os.path.join(sys.prefix, "python.exe")]
    else:
        names = [os.path.join(sys.prefix, "bin", "python3")]
    exe = next((n for n in names if os.path.isfile(n)), "py" if os.name == "nt" else "python3")
    if " " in exe:
        exe = f'"{exe}"'
    return f"{exe} -m pip install {package}"


def _interpreted_reason() -> str:
    """The warning of an FMU that runs without numba."""
    why = NUMBA_ERROR or "DABLIB_FMI_JIT=0"
    return (f"numba is not available ({why}): the model runs interpreted, about "
            f"{INTERPRETED_SLOWDOWN} times slower; install it with `{pip_command('numba')}`")


class DGenLogic:
    """DGen.fmu's slave (before SlaveLogic): no inputs; DGen's sources and one Step I scenario
    drive Act.

    The outputs except ``f`` are DGen's 1 s zero-order hold of the measurements (blocks.md
    §13.7): a sample is taken at every whole second and held until the next one.
    """

    def _make_engine(self) -> Engine:
        v = self._v
        solver = self._solver()
        h = v["step_size"]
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

    def _publish_held(self, y: np.ndarray) -> None:
        """``f`` from ``y`` (not held), every other output from the held sample."""
        for name, i in self._outs:
            self._v[name] = float((y if name == "f" else self._held)[i])

    def _start(self) -> None:
        self._held = self._engine.outputs()
        self._publish_held(self._held)

    def _advance(self, n: int) -> None:
        eng = self._engine
        per = self._per_second
        k, end = eng.steps, eng.steps + n
        while k < end:
            nxt = min(end, (k // per + 1) * per)
            eng.do_step(nxt - k)
            k = nxt
            if k % per == 0:
                self._held = eng.outputs()
        self._publish_held(eng.outputs())

    def _simulation_state(self) -> dict:
        """The engine state and the held sample; empty before initialisation."""
        state = super()._simulation_state()
        if state:
            state["held"] = self._held.tolist()
        return state

    _SIMULATION_FIELDS = frozenset({"engine", "held"})

    def _simulation_mismatch(self, state: dict) -> str | None:
        """SlaveLogic's engine check, and the held sample: N_OUT finite floats."""
        why = super()._simulation_mismatch(state)
        if why is None:
            why = _array_mismatch(state["held"], K.N_OUT)
            why = why and f"DGen's held sample: {why}"
        return why

    def _restore_simulation(self, state: dict) -> None:
        super()._restore_simulation(state)
        if "engine" in state:
            self._held = np.array(state["held"], dtype=np.float64)
