"""The pythonfmu slave runtime of the dablib-fmi FMUs (interface.md §2).

:class:`FmuSlave` registers the variables of :data:`dablib_fmi.fmi.variables.FMUS` in their
order (so the value references agree with the modelDescription.xml).  The slaves in
``fmu_src/`` are one-line subclasses; all the model is in :class:`dablib_fmi.sim.engine.Engine`
(plant FMUs: :mod:`dablib_fmi.fmi.plant`).

Robustness rules of the slave (pythonfmu 0.7.0 turns every Python exception into fmi2Fatal
and, on that path, releases its instance twice):

* no callback ever raises: errors are logged with status fmi2Error and the call returns
  normally; the FMU's native shim (``fmu_src/dablib_fmi_shim.c``) turns a call that logged an
  error into the return value fmi2Error;
* bad parameters are refused at fmi2ExitInitializationMode, a communication step that is
  not a multiple of ``step_size`` at fmi2DoStep; after an error every further step fails.
"""

from __future__ import annotations

import ctypes
import json
import os
from typing import Any, ClassVar

import numpy as np

# inside an FMU this is the pythonfmu bundled in its resources/, at build time the installed one
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from dablib_fmi.digest import model_digest
from dablib_fmi.fmi.variables import BUILD_INFO, FMUS, Var
from dablib_fmi.model.faults import N_FAULTS, FaultSchedule
from dablib_fmi.sim.engine import Engine, check_step
from dablib_fmi.sim.scenarios import MODES, scenario
from dablib_fmi.version import __version__

__all__ = ["FmuSlave", "DGenSlave", "pin_module"]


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


def _pythonfmu_var(v: Var, getter, setter):
    cls = {"Real": Real, "Integer": Integer, "Boolean": Boolean}[v.type]
    return cls(v.name, causality=getattr(Fmi2Causality, v.causality),
               variability=getattr(Fmi2Variability, v.fmi_variability),
               description=v.description, getter=getter, setter=setter)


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
        digest = model_digest()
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
        for name, i in self._outs:
            self._v[name] = float(y[i])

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
        self._start()

    @guarded(False)
    def do_step(self, current_time: float, step_size: float) -> bool:
        """fmi2DoStep: advance by ``step_size`` [s] (a multiple of the parameter step_size)."""
        clock = self._clock()
        if clock is None:
            self._fail(self._error or "fmi2DoStep before a successful initialisation")
            return False
        if self._error:
            self._fail(self._error)
            return False
        h, now = clock
        try:
            n = check_step(h, step_size, "communication step size")
        except ValueError as exc:
            self._fail(str(exc))
            return False
        if abs(current_time - now) > 1e-9 * max(1.0, abs(current_time)):
            self._fail(f"communication point {current_time!r} s does not match the FMU time "
                       f"{now!r} s")
            return False
        self._advance(n)
        return True

    # ---- variable access: never raises (pythonfmu's own raises on a bad value reference) ----
    @guarded(lambda kind, vrs: [0] * len(vrs))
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

    @guarded(None)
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

    @guarded(lambda: {})
    def _get_fmu_state(self) -> dict:
        """fmi2GetFMUstate: variables, status and the simulation state (JSON-able)."""
        state: dict[str, Any] = {"values": dict(self._v), "error": self._error,
                                 "running": self._running}
        state.update(self._simulation_state())
        return state

    @guarded(None)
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


class DGenSlave(FmuSlave):
    """pythonfmu slave of DGen.fmu: no inputs; DGen's sources and one Step I scenario drive Act.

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

    def _restore_simulation(self, state: dict) -> None:
        super()._restore_simulation(state)
        if "engine" in state:
            self._held = np.array(state["held"], dtype=np.float64)
