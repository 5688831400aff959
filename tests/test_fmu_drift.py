"""Repeated use of an FMI 2.0 FMU leaves nothing behind (issue 11, item 6; docs/fmu.md, "No
growth under repeated use").

pythonfmu 0.7.0's loader runs the slave module's text again at every fmi2Instantiate with a
separate locals dictionary, and it kept every class that text defined there for good (with a
list of the class's MRO and their reprs); it also puts the FMU's resources folder first on
``sys.path`` at every fmi2Instantiate and never removes it.  The slave modules therefore define
no class in their text (``dablib_fmi_boot.bind_slave``), and the boot takes the entry off again.

These tests count what one cycle leaves (slave classes, ``sys.path`` entries, references), not
resident memory: ``benchmarks/bench_fmu.py`` measures that (400 fmpy load/simulate/free cycles:
+1.73 MiB before, +0.24 MiB after, same machine and hour).
"""

from __future__ import annotations

import ctypes
import gc
import importlib.util
import json
import sys
import types
from pathlib import Path

import pytest
from conftest import require

FMU_SRC = Path(__file__).resolve().parents[1] / "fmu_src"
STUBS = sorted(FMU_SRC.glob("dablib_fmi_*_slave.py"))


def _boot() -> types.ModuleType:
    """A fresh copy of fmu_src/dablib_fmi_boot.py (not the one an FMU in this process uses)."""
    spec = importlib.util.spec_from_file_location("dablib_fmi_boot", FMU_SRC / "dablib_fmi_boot.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _slave_classes(module: str, name: str) -> int:
    """The number of live classes ``module.name`` in the process."""
    gc.collect()
    return sum(1 for o in gc.get_objects()
               if isinstance(o, type) and o.__name__ == name and o.__module__ == module)


def test_load_simulate_free_cycles_leave_no_class_and_no_sys_path_entry(fmus):
    """fmpy.simulate_fmu unpacks ACT.fmu into a new folder each time: a new fmi2Instantiate.

    Before the fix each cycle left one ACT class (and its MRO list and reprs) and one sys.path
    entry: 20 cycles left 20 of each."""
    fmpy = require("fmpy")
    path = str(fmus["ACT"])
    for _ in range(3):  # the first load imports the slave module and the model
        fmpy.simulate_fmu(path, stop_time=1.0, output_interval=1.0)
    classes, entries = _slave_classes("dablib_fmi_act_slave", "ACT"), list(sys.path)
    for _ in range(20):
        fmpy.simulate_fmu(path, stop_time=1.0, output_interval=1.0)
    assert sys.path == entries
    assert _slave_classes("dablib_fmi_act_slave", "ACT") <= classes


def _load_like_pythonfmu(stub: Path) -> tuple[dict, list[dict]]:
    """What pythonfmu 0.7.0's loader does with a slave module: import it once, then run its
    text again with the module's globals and new locals (once per fmi2Instantiate, twice)."""
    name = stub.stem
    module = types.ModuleType(name)
    module.__file__ = str(stub)
    code = compile(stub.read_text(encoding="utf-8"), str(stub), "exec")
    exec(code, module.__dict__)  # the import
    runs = []
    for _ in range(2):
        local: dict = {}
        exec(code, module.__dict__, local)
        runs.append((local, module.__dict__[""]))
    return module.__dict__, runs


@pytest.mark.parametrize("stub", STUBS, ids=[s.stem for s in STUBS])
@pytest.mark.parametrize("boot_kind", ["bind_slave", "older boot"])
@pytest.mark.requires("pythonfmu")
def test_slave_text_defines_no_class_in_its_namespace(stub, boot_kind, monkeypatch):
    """pythonfmu's loader keeps every class in the locals of its re-run: there must be none.

    The class it takes instead is the module attribute "" (its lookup with no class found),
    a new subclass of an Fmi2Slave for each instantiation (it tells pythonfmu's class-level
    calls which instance they serve), named after the model.  With an older dablib_fmi_boot
    (no bind_slave) imported first, the slave falls back to slave_base, with the same result.
    """
    from pythonfmu import Fmi2Slave

    boot = _boot()
    if boot_kind == "older boot":
        del boot.bind_slave
    monkeypatch.setitem(sys.modules, "dablib_fmi_boot", boot)
    globs, runs = _load_like_pythonfmu(stub)
    name = next(k for k, v in globs.items() if isinstance(v, type) and k)
    for local, cls in runs:
        assert [k for k, v in local.items() if isinstance(v, type)] == []
        assert issubclass(cls, Fmi2Slave) and cls.__name__ == name and cls.model == name
        assert cls.__module__ == stub.stem
    assert runs[0][1] is not runs[1][1] and globs[name] is globs[""] is runs[1][1]
    assert name.lower() == stub.stem.removeprefix("dablib_fmi_").removesuffix("_slave")


@pytest.fixture()
def resources(tmp_path, monkeypatch) -> Path:
    """A folder like an unpacked FMU's resources/ and a private sys.path."""
    folder = tmp_path / "resources"
    folder.mkdir()
    (folder / "x_slave.py").write_text("")
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.setattr(sys, "path_importer_cache", dict(sys.path_importer_cache))
    return folder


def _new_entry(folder: Path, pad: int = 0) -> str:
    """Put a new str object naming ``folder`` first on sys.path, as pythonfmu does; ``pad``
    appends that many "/." (the same folder, a longer text)."""
    entry = str(folder) + "/." * pad + "/"
    sys.path.insert(0, entry[:-1])
    return sys.path[0]


def _traced_after_take(boot, folder: Path, pythonfmu: str) -> tuple[int, str]:
    """Bytes traced by tracemalloc that one _take_loader_entry leaves, for an entry of 3 KB
    whose only references are sys.path's and one leaked one (pythonfmu 0.7.0's insert)."""
    import tracemalloc

    (folder / boot.BUILD_INFO).write_text(json.dumps({"pythonfmu": pythonfmu}))
    _new_entry(folder)
    boot._take_loader_entry("x_slave.py")  # once untraced: the caches it fills on first use
    tracemalloc.start()
    try:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(_new_entry(folder, 1500)))  # the leak
        before = tracemalloc.get_traced_memory()[0]
        taken = boot._take_loader_entry("x_slave.py")
        return tracemalloc.get_traced_memory()[0] - before, taken
    finally:
        tracemalloc.stop()


def test_loader_entry_is_taken_off_and_pythonfmus_leaked_reference_released(resources):
    """The 3 KB entry is freed: about nothing is left (its copy replaces it)."""
    boot = _boot()
    left, taken = _traced_after_take(boot, resources, "0.7.0")
    assert Path(taken).resolve() == resources.resolve() and len(taken) > 3000
    assert abs(left) < 1000
    assert all(not e.startswith(str(resources)) for e in sys.path)


def test_loader_entry_of_another_pythonfmu_keeps_its_references(resources):
    """A pythonfmu other than 0.7.0 may hold its reference on purpose: never released."""
    boot = _boot()
    left, taken = _traced_after_take(boot, resources, "0.8.0")
    assert left > 2500  # the copy, and the entry is still alive (leaked here, 3 KB)
    assert all(not e.startswith(str(resources)) for e in sys.path)


def test_loader_entry_with_another_holder_keeps_its_references(resources):
    """A reference held elsewhere besides the leaked one: nothing is released."""
    boot = _boot()
    (resources / boot.BUILD_INFO).write_text(json.dumps({"pythonfmu": "0.7.0"}))
    entry = _new_entry(resources)
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(entry))  # the leak
    before = sys.getrefcount(entry)  # sys.path's, `entry`, the argument, the leaked one
    assert before == 4
    assert boot._take_loader_entry("x_slave.py") == str(resources)
    assert all(e is not entry for e in sys.path)
    assert sys.getrefcount(entry) == before - 1  # only sys.path's reference is gone
    ctypes.pythonapi.Py_DecRef(ctypes.py_object(entry))


@pytest.mark.parametrize("case", ["no build info", "no slave", "relative"])
def test_loader_entry_of_no_fmu_is_left_alone(resources, monkeypatch, case):
    boot = _boot()
    if case != "no build info":
        (resources / boot.BUILD_INFO).write_text(json.dumps({"pythonfmu": "0.7.0"}))
    if case == "no slave":
        (resources / "x_slave.py").unlink()
    if case == "relative":
        monkeypatch.chdir(resources.parent)
        sys.path.insert(0, "resources")
    else:
        _new_entry(resources)
    entries = list(sys.path)
    assert boot._take_loader_entry("x_slave.py") is None
    assert sys.path == entries
