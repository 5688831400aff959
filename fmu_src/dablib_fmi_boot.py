"""Loader of the dablib_fmi copy that every dablib-fmi FMU carries (interface.md §2.1).

An FMU's ``resources/`` holds, beside its slave module and this file, the dablib_fmi sources it
was built from (the model, the simulation and the FMI slave runtime) as the package folder
``_dablib_fmi_<digest>/``; ``<digest>`` is :func:`bundle_digest` of that folder, recorded in
``dablib_fmi_build.json``.  A host therefore needs only CPython >= 3.10 with numpy (and numba
for speed): no dablib-fmi install and no source checkout.

:func:`slave_base` (through :func:`bind_slave`, which each slave module calls) does, once
per process and FMU build:

1. checks that numpy can be imported; if not, the FMU's slave class only logs one fmi2Error
   (FMI 3.0 FMUs: fmi3Error) line naming the package and the command that installs it;
2. copies the bundled package, once per machine, into the user cache
   ``$XDG_CACHE_HOME/dablib-fmi/models/<digest>/`` (default ``~/.cache``), under a file lock
   (``fcntl``) so that concurrent first uses do not race, and checks the copy's digest, also
   at the first use in every later process (:func:`_verified`: a copy changed since is made
   afresh).  Hosts
   unpack an FMU into a new temporary folder each time; the fixed folder keeps numba's kernel
   cache (and Python's byte code) valid from the second instantiation on;
3. imports the copy under its private name ``_dablib_fmi_<digest>``: every import inside the
   package is relative, so it never mixes with an installed ``dablib_fmi`` of another version
   (or another FMU's copy) in the same process.

Outside an FMU (``pythonfmu`` importing the slave from ``fmu_src/`` during ``dablib-fmi
build``, where no ``dablib_fmi_build.json`` lies beside the slave), the installed dablib_fmi
is used.

This file is shipped into every FMU and may be imported by the slaves of FMUs built by
other dablib-fmi versions in the same process (the module name is fixed), so its interface
(:func:`slave_base`, :func:`pin_module`, :func:`bind_slave`, :func:`bundle_digest`) must stay
compatible; the slave modules fall back to :func:`slave_base` where an older copy without
:func:`bind_slave` was imported first.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import json
import os
import shutil
import sys
from types import ModuleType

__all__ = ["BUILD_INFO", "BUNDLE_PREFIX", "bind_slave", "bundle_digest", "cache_root",
           "digest_of", "load_bundle", "pin_module", "slave_base"]

#: Build information file beside the slave in resources/ (written by dablib_fmi.fmi.build).
BUILD_INFO = "dablib_fmi_build.json"
#: Name prefix of the bundled package folder and of its private module name.
BUNDLE_PREFIX = "_dablib_fmi_"
_COMPLETE = "COMPLETE"
_KINDS = {"FmuSlave": ("fmi.slave", "FmuSlave"), "DGenSlave": ("fmi.slave", "DGenSlave"),
          "PlantSlave": ("fmi.plant", "PlantSlave")}
#: The FMI 3.0 slave bases (pythonfmu3; the FMU carries pythonfmu3 only, not pythonfmu).
_KINDS3 = {"Fmu3Slave": ("fmi.slave3", "Fmu3Slave"), "DGen3Slave": ("fmi.slave3", "DGen3Slave")}
#: slave_base's answers, by (model sources digest, slave module, kind).
_BASES: dict[tuple[str, str, str], type] = {}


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


def digest_of(files: dict[str, bytes]) -> str:
    """SHA-256 prefix (20 hex digits) over ``{relative path: bytes}``.

    Each file contributes its ``/``-separated path, a NUL byte and its bytes, in sorted path
    order.  The build computes the digest of the files it bundles with this function.
    """
    h = hashlib.sha256()
    for rel in sorted(files):
        h.update(rel.encode() + b"\0" + files[rel])
    return h.hexdigest()[:20]


def bundle_digest(folder: str) -> str:
    """:func:`digest_of` the ``.py`` files below ``folder`` (``__pycache__`` skipped)."""
    files = {}
    for root, dirs, names in os.walk(folder):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for name in names:
            if name.endswith(".py"):
                path = os.path.join(root, name)
                with open(path, "rb") as fh:
                    files[os.path.relpath(path, folder).replace(os.sep, "/")] = fh.read()
    return digest_of(files)


def cache_root() -> str:
    """``$XDG_CACHE_HOME/dablib-fmi/models`` (default ``~/.cache/dablib-fmi/models``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "dablib-fmi", "models")


class _Lock:
    """An exclusive advisory lock on ``path`` (fcntl; no lock where fcntl is absent)."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __enter__(self) -> _Lock:
        self.fh = open(self.path, "a+b")  # noqa: SIM115 - closed in __exit__
        try:
            import fcntl

            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - not POSIX
            pass
        return self

    def __exit__(self, *exc) -> None:
        self.fh.close()  # closing releases the lock


def _materialize(src: str, digest: str) -> str:
    """Copy the bundled package ``src`` into the user cache once; returns its folder there."""
    name = BUNDLE_PREFIX + digest
    root = cache_root()
    target = os.path.join(root, digest)
    marker = os.path.join(target, _COMPLETE)
    if os.path.exists(marker) and _verified(target, digest):
        return os.path.join(target, name)
    os.makedirs(root, exist_ok=True)
    with _Lock(os.path.join(root, f"{digest}.lock")):
        if os.path.exists(marker) and _verified(target, digest):  # another process made it
            return os.path.join(target, name)
        tmp = os.path.join(root, f".{digest}.{os.getpid()}.tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(src, os.path.join(tmp, name),
                        ignore=shutil.ignore_patterns("__pycache__"))
        got = bundle_digest(os.path.join(tmp, name))
        if got != digest:
            shutil.rmtree(tmp, ignore_errors=True)
            raise RuntimeError(f"the FMU's bundled model sources are damaged (digest {got}, "
                               f"built as {digest}); rebuild the FMU with `dablib-fmi build`")
        with open(os.path.join(tmp, _COMPLETE), "w", encoding="utf-8") as fh:
            fh.write(digest + "\n")
        shutil.rmtree(target, ignore_errors=True)  # a copy left half-done by a killed process
        os.replace(tmp, target)
    return os.path.join(target, name)


def _verified(target: str, digest: str) -> bool:
    """Whether the user-cache copy ``target`` still holds exactly the sources of ``digest``.

    Checked at the first use in each process (:func:`load_bundle` imports a copy once per
    process): an edited, added, removed or replaced ``.py`` file there makes the copy be
    made afresh from the FMU, so the FMU never runs other code than it carries (issue 19,
    class 6).  Cost: one read and SHA-256 of the bundle (~0.2 MB), a few ms
    (benchmarks/bench_fmu.py, ``verify``).  Python's byte code in ``__pycache__`` is Python's
    own cache, checked by it against each source's time stamp and size.
    """
    try:
        return bundle_digest(os.path.join(target, BUNDLE_PREFIX + digest)) == digest
    except OSError:
        return False


def load_bundle(resources: str) -> ModuleType:
    """Import the dablib_fmi copy of the FMU whose resources folder is ``resources``.

    Returns the package module ``_dablib_fmi_<digest>`` (already imported: from
    ``sys.modules``).  Raises ``RuntimeError`` with the reason if the FMU is damaged.
    """
    with open(os.path.join(resources, BUILD_INFO), encoding="utf-8") as fh:
        info = json.load(fh)
    digest = str(info.get("digest", ""))
    name = BUNDLE_PREFIX + digest
    mod = sys.modules.get(name)
    if mod is not None:
        return mod
    src = os.path.join(resources, name)
    if not os.path.isfile(os.path.join(src, "__init__.py")):
        raise RuntimeError(f"{info.get('model', 'this')}.fmu carries no model sources "
                           f"resources/{name}/ (built from dablib-fmi {info.get('version')} "
                           f"(sources {digest})); rebuild the FMU with `dablib-fmi build`")
    try:
        folder = _materialize(src, digest)
    except OSError:  # no writable user cache: import from the unpacked FMU (slower re-runs)
        if bundle_digest(src) != digest:
            raise RuntimeError(f"the FMU's bundled model sources are damaged (built as "
                               f"{digest}); rebuild the FMU with `dablib-fmi build`") from None
        folder = src
    spec = importlib.util.spec_from_file_location(
        name, os.path.join(folder, "__init__.py"), submodule_search_locations=[folder])
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
            del sys.modules[key]
        raise
    return mod


def _missing_package(exc: ImportError) -> str | None:
    """The message for a missing required package, or None if ``exc`` is something else."""
    missing = (exc.name or "").split(".")[0]
    if missing not in ("numpy",):
        return None
    exe = os.path.join(sys.prefix, "bin", "python3")  # an embedded one: not sys.executable
    exe = exe if os.path.exists(exe) else "python3"
    return (f"the Python package {missing} is missing: this FMU needs CPython >= 3.10 with "
            f"numpy (and numba for speed); install it with `{exe} -m pip install {missing}` "
            f"(Python {sys.version.split()[0]} at {sys.prefix}): {exc}")


def _unavailable(model: str, message: str, fmi3: bool = False) -> type:
    """A slave class that refuses every call with ``message``: one fmi2Error (``fmi3``:
    fmi3Error) log line per call, no traceback; getters return zeros."""
    if fmi3:
        from pythonfmu3 import Fmi3Slave as Base
        from pythonfmu3.enums import Fmi3Status as Status
        from pythonfmu3.fmi3slave import Fmi3StepResult

        def failed_step():
            return Fmi3StepResult(status=Status.error)

        calls = ("enter_initialization_mode", "exit_initialization_mode", "terminate",
                 "set_float64", "set_int32", "set_boolean")
        getters = ("get_float64", "get_int32", "get_boolean")
    else:
        from pythonfmu import Fmi2Slave as Base
        from pythonfmu.enums import Fmi2Status as Status

        def failed_step():
            return False

        calls = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode",
                 "terminate", "set_real", "set_integer", "set_boolean", "set_string")
        getters = ("get_real", "get_integer", "get_boolean", "get_string")
    text = f"{model}: {message}"

    def __init__(self, **kwargs) -> None:
        Base.__init__(self, **kwargs)
        self.modelName = model

    def refuse(self, *args) -> None:
        self.log(text, Status.error)

    def zeros(self, vrs) -> list:
        refuse(self)
        return [0] * len(vrs)

    def do_step(self, current_time, step_size):
        refuse(self)
        return failed_step()

    def get_state(self) -> dict:
        refuse(self)
        return {}

    body = {"__doc__": "Stands in for the slave when the FMU cannot run in this Python.",
            "__init__": __init__, "do_step": do_step, "_get_fmu_state": get_state,
            "_set_fmu_state": refuse}
    body.update({name: refuse for name in calls})
    body.update({name: zeros for name in getters})
    return type("Unavailable3" if fmi3 else "Unavailable", (Base,), body)


def slave_base(slave_file: str, kind: str = "FmuSlave") -> type:
    """The base class for the slave module at ``slave_file`` (``kind``: ``FmuSlave``,
    ``DGenSlave`` or ``PlantSlave``; FMI 3.0: ``Fmu3Slave`` or ``DGen3Slave``).

    In an FMU (``dablib_fmi_build.json`` beside ``slave_file``) it comes from the FMU's own
    dablib_fmi copy (:func:`load_bundle`); otherwise from the installed dablib_fmi.  When the
    FMU cannot run here (numpy missing, damaged FMU) it is a class whose every call logs the
    reason as one fmi2Error line.
    """
    base = _base_in(_resources(slave_file), os.path.basename(slave_file), kind)
    return _per_fmu3(base, os.path.basename(slave_file), kind) if kind in _KINDS3 else base


def _base_in(resources: str, slave_name: str, kind: str) -> type:
    """:func:`slave_base` for the FMU whose resources folder is ``resources`` (cached)."""
    try:
        with open(os.path.join(resources, BUILD_INFO), encoding="utf-8") as fh:
            digest = str(json.load(fh).get("digest"))
    except (OSError, ValueError):
        digest = ""
    key = (digest, slave_name, kind)
    if key not in _BASES:
        _BASES[key] = _slave_base(resources, slave_name, kind)
    return _BASES[key]


#: FMI 3.0 slave classes of other FMU builds, by (their base, the slave module's class).
_OTHER3: dict[tuple[type, type], type] = {}


def _per_fmu3(base: type, slave_name: str, kind: str) -> type:
    """``base`` for an FMI 3.0 slave class, which makes each instance one of the model of the
    FMU being instantiated.

    pythonfmu3 imports a slave module once per process and never runs it again (unlike
    pythonfmu 0.7.0), so the module's class is that of the first FMU build loaded.  Its
    ``__new__`` takes the ``resources`` folder pythonfmu3 passes: for another build of the
    FMU (other sources, or a damaged one first) it returns an instance of a class with that
    FMU's own base, so each FMU file runs its own model.
    """

    class PerFmu(base):
        def __new__(cls, **kwargs):
            own = _base_in(kwargs.get("resources") or "", slave_name, kind)
            if own is base:
                return super().__new__(cls)
            sub = _OTHER3.get((own, cls))
            if sub is None:
                sub = _OTHER3[own, cls] = type(cls.__name__, (own,), {
                    "model": getattr(cls, "model", ""), "__module__": cls.__module__})
            return sub(**kwargs)

    return PerFmu


def _resources(slave_file: str) -> str:
    """The resources folder of the FMU being instantiated.

    pythonfmu imports a slave module once per process and then runs its body again at every
    fmi2Instantiate, in the module's first globals: ``__file__`` is then that of the first
    unpack (maybe deleted since, or another FMU build).  pythonfmu puts the resources folder
    of the FMU being instantiated first on ``sys.path``: that folder is taken when it holds
    this slave module.
    """
    name = os.path.basename(slave_file)
    if sys.path and os.path.isfile(os.path.join(sys.path[0], name)):
        return sys.path[0]
    return os.path.dirname(os.path.abspath(slave_file))


def bind_slave(module_globals: dict, slave_file: str, name: str, doc: str,
               kind: str = "FmuSlave") -> type:
    """Bind the slave class ``name`` of the FMU being instantiated in a slave module's globals.

    Called by each slave module (``fmu_src/dablib_fmi_<model>_slave.py``) at module level in
    place of a class statement, with its ``globals()``, ``__file__``, the class name (the
    model identifier), the class docstring ``doc`` and the base ``kind`` (:func:`slave_base`).
    The class is a new subclass of that base with ``model = name``.

    Why not a class statement: pythonfmu 0.7.0's loader (``findClass`` in its
    ``PySlaveInstance.cpp``) imports the slave module once per process and then, at every
    fmi2Instantiate, runs the module's text again with the module's globals and a separate
    locals dictionary.  Every class it finds in those locals it keeps for good: it makes a
    list of the class's MRO and the ``repr`` of each entry and never releases them (about
    5 KB per instantiation: the class with its dictionary and ABC data, the list, the
    texts).  The slave module's text therefore binds no class itself; this function
    puts the class into the module's globals, under ``name`` and under ``""``: with no class
    in the locals, that loader takes the module attribute named ``""``.  The class is made
    anew at each instantiation (pythonfmu calls ``_fmu_state_from_bytes`` on it, so it tells
    which instance that call serves) and is released with that instance.

    In the re-runs (the module is already imported), the entry pythonfmu put first on
    ``sys.path`` for this FMU is taken off again (:func:`_take_loader_entry`): pythonfmu adds
    one per fmi2Instantiate and never removes it.  Returns the class.
    """
    first_run = "" not in module_globals  # the import itself: __file__ is this FMU's
    folder = None if first_run else _take_loader_entry(os.path.basename(slave_file))
    if folder is None:
        folder = _resources(slave_file)
    base = _base_in(folder, os.path.basename(slave_file), kind)
    cls = type(name, (base,), {"__doc__": doc, "__module__": module_globals["__name__"],
                               "__qualname__": name, "model": name})
    module_globals[name] = module_globals[""] = cls
    return cls


def _take_loader_entry(slave_name: str) -> str | None:
    """Take pythonfmu's ``sys.path`` entry for the FMU being instantiated off again.

    pythonfmu 0.7.0 inserts the resources folder at ``sys.path[0]`` at every fmi2Instantiate,
    with a reference it never releases, and never removes it: 400 load/simulate/free cycles
    made ``sys.path`` 400 entries longer (each import of a module not yet loaded then
    searches them all, and ``sys.path_importer_cache`` keeps a finder for each).  The slave
    module and this file are imported by then, the model package has its own search path
    (:func:`load_bundle`), so the entry is no longer needed.

    Only an absolute entry that is an FMU's resources folder holding the slave module
    ``slave_name`` and ``dablib_fmi_build.json`` is taken.  When that file says the FMU was
    built with pythonfmu 0.7.0 and the entry's reference count shows exactly the one
    reference that pythonfmu leaked, that reference is released too.  Returns the folder (a
    copy of the entry's text), or None if ``sys.path[0]`` is no such entry.
    """
    entry = sys.path[0] if sys.path else None
    if not (type(entry) is str and os.path.isabs(entry)
            and os.path.isfile(os.path.join(entry, slave_name))
            and os.path.isfile(os.path.join(entry, BUILD_INFO))):
        return None
    folder = entry.encode("utf-8", "surrogatepass").decode("utf-8", "surrogatepass")
    del sys.path[0]
    sys.path_importer_cache.pop(entry, None)
    try:
        with open(os.path.join(folder, BUILD_INFO), encoding="utf-8") as fh:
            leaks = json.load(fh).get("pythonfmu") == "0.7.0"
    except (OSError, ValueError):
        leaks = False
    # references now: `entry` here, getrefcount's argument and pythonfmu's leaked one
    if leaks and sys.getrefcount(entry) == 3:
        ctypes.pythonapi.Py_DecRef(ctypes.py_object(entry))
    return folder


def _slave_base(resources: str, slave_name: str, kind: str) -> type:
    module, attr = _KINDS[kind] if kind in _KINDS else _KINDS3[kind]
    model = slave_name
    if not os.path.exists(os.path.join(resources, BUILD_INFO)):
        pkg = importlib.import_module("dablib_fmi." + module)  # building: the installed one
        return getattr(pkg, attr)
    try:
        with open(os.path.join(resources, BUILD_INFO), encoding="utf-8") as fh:
            model = str(json.load(fh).get("model", model))
        import numpy  # noqa: F401 - checked first: its absence gets a clear message

        pkg = load_bundle(resources)
        return getattr(importlib.import_module(f"{pkg.__name__}.{module}"), attr)
    except ImportError as exc:
        message = _missing_package(exc) or f"cannot import the model: {type(exc).__name__}: {exc}"
    except Exception as exc:  # noqa: BLE001 - the host gets the reason, never a traceback
        message = f"cannot load the model: {type(exc).__name__}: {exc}"
    return _unavailable(model, message, fmi3=kind in _KINDS3)
