"""Optional numba compilation.

Every kernel of dablib-fmi is plain Python written in the subset that numba's
``njit`` compiles.  When numba is importable (and ``DABLIB_FMI_JIT`` is not ``0``)
the kernels are compiled with ``cache=True`` and *without* fastmath, so that the
compiled and the interpreted path give identical bits; otherwise the decorator is
the identity and the same source runs in the interpreter (slowly).
"""

from __future__ import annotations

import os
import struct

__all__ = ["JIT", "njit", "f2i", "i2f", "cache_folder", "kernel_cache_cold", "COLD_START_S"]

JIT = os.environ.get("DABLIB_FMI_JIT", "1") != "0"
#: Why numba could not be imported (None if it was, or if DABLIB_FMI_JIT=0 switched it off).
NUMBA_ERROR: str | None = None
if JIT:
    try:
        import numba
        from numba import types
        from numba.extending import intrinsic
    except ImportError as _exc:  # exercised where numba is absent (tests/test_bundle.py)
        JIT = False
        NUMBA_ERROR = f"{type(_exc).__name__}: {_exc}"


#: The package root (``dablib_fmi/``): every module below it, in any subfolder, is ours.
_PKG_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The top-level name the package was imported under: ``dablib_fmi``, or ``_dablib_fmi_<digest>``
#: for the copy an FMU carries (fmu_src/dablib_fmi_boot.py), which keeps its own kernel cache.
_PKG_NAME = __name__.split(".")[0]


def _package_sources() -> list[tuple[str, bytes]]:
    """(path relative to the package root, bytes) of every ``.py`` file below it, sorted."""
    out = []
    for folder, dirs, files in os.walk(_PKG_DIR):
        dirs[:] = sorted(d for d in dirs if not d.startswith((".", "__pycache__")))
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                rel = os.path.relpath(path, _PKG_DIR).replace(os.sep, "/")
                with open(path, "rb") as fh:
                    out.append((rel, fh.read()))
    return sorted(out)


def _cache_key() -> str:
    """The numba cache key of all kernels: SHA-256 over the package modules that hold compiled
    code (those that import this module, in any subfolder).  Not the model digest
    (:mod:`dablib_fmi.digest`), which covers every source that affects results."""
    import hashlib

    h = hashlib.sha256()
    for rel, text in _package_sources():
        if rel == "model/_jit.py" or b"._jit import" in text:  # imports are relative
            h.update(rel.encode() + b"\0" + text)
    return h.hexdigest()[:20]


def cache_folder() -> str | None:
    """The folder numba caches the kernels in: ``$NUMBA_CACHE_DIR/<cache key>`` (default
    ``$XDG_CACHE_HOME`` or ``~/.cache``, then ``dablib-fmi/numba/<cache key>``); a bundled copy
    of the package (an FMU's) caches apart, since its machine code names its own modules.
    None when nothing is compiled (no numba)."""
    if not JIT:
        return None
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "dablib-fmi", "numba")
    sub = _DIGEST if _PKG_NAME == "dablib_fmi" else f"{_PKG_NAME}-{_DIGEST}"
    return os.path.join(base, sub)


#: CPU seconds of the kernel's first use on an empty cache (``dablib-fmi dgen --t-stop 10``
#: compiles the one entry point ``kernel._steps``; docs/model-notes.md "First use": 14.5 s
#: median); the wall time is longer on a busy machine.  Quoted by the compile notices of the
#: CLI and the FMUs.
COLD_START_S = 15


def kernel_cache_cold() -> bool:
    """True if the next simulation compiles the kernel: the cache folder holds no numba index
    file (``kernel.*.pyXY.nbi``, not counting the batch kernel's ``kernel._steps_batch-*``)
    for this Python.  A directory listing, nothing compiled."""
    import glob
    import sys

    folder = cache_folder()
    if folder is None:
        return False
    tag = f"py{sys.version_info.major}{sys.version_info.minor}"
    found = glob.glob(os.path.join(glob.escape(folder), f"kernel.*.{tag}.nbi"))
    return not [p for p in found if not os.path.basename(p).startswith("kernel._steps_batch-")]


if JIT:
    from numba.core import caching as _caching

    _DIGEST = _cache_key()

    class _PackageCacheLocator(_caching._SourceFileBackedLocatorMixin, _caching._CacheLocator):
        """Cache kernels under a key of the whole package's source.

        numba's own locators only check the stamp of the file that defines a function, so a
        change in an inlined helper of another module would silently reuse stale machine code.
        Here the cache directory and the stamp are the package digest, so any source change
        (or another installed version) compiles afresh.
        """

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = cache_folder()

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            return _DIGEST

        @classmethod
        def from_function(cls, py_func, py_file):
            if not os.path.abspath(py_file).startswith(_PKG_DIR + os.sep):
                return None  # not a module of this package (any subfolder of it)
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    _locators = _caching.FunctionCache._impl_class._locator_classes
    if _PackageCacheLocator not in _locators:
        _locators.insert(0, _PackageCacheLocator)

    from numba.core import compiler as _compiler
    from numba.core import compiler_machinery as _machinery
    from numba.core.codegen import JITCodeLibrary as _JITCodeLibrary
    from numba.core.typed_passes import AnnotateTypes as _AnnotateTypes
    from numba.extending import overload as _overload

    class _NoEnvCodegen:
        """The codegen seen by a subroutine library: it has no machine code, so there is no
        environment pointer to set (its linked copy in a caller is the caller's)."""

        def __init__(self, codegen):
            self._codegen = codegen

        def set_env(self, env_name, env):
            return None

        def __getattr__(self, name):
            return getattr(self._codegen, name)

    class _SubroutineLibrary(_JITCodeLibrary):
        """The LLVM module of a function compiled for compiled callers only.

        numba finalizes every compiled function's library on its own: it links the modules of
        all callees in, runs LLVM's module passes over the whole closure and emits machine
        code for it.  Each level of a call chain then optimises and emits everything below it
        once more (the fdlibm sine chain, ``kernel._evaluate``: about 3/4 of the first-use
        compile).  This library only collects its IR (function passes only, as numba runs
        them when IR is added) and its callees' IR; the caller that Python calls (an entry
        point, :func:`njit`'s dispatcher) links the closure, optimises it once with LLVM's
        full pipeline (inlining across functions) and emits it once.
        """

        @property
        def codegen(self):
            return _NoEnvCodegen(self._codegen)

        def finalize(self):
            self._raise_if_finalized()
            seen = set()
            for library in self._linking_libraries:
                if library not in seen:
                    seen.add(library)
                    self._reload_init.update(library._reload_init)
                    self._final_module.link_in(library._get_module_for_linking(),
                                               preserve=True)
            self._finalize_dynamic_globals()
            self._finalized = True

        def get_pointer_to_function(self, name):
            return 0  # never executed on its own: no machine code, no wrappers

    @_machinery.register_pass(mutates_CFG=False, analysis_only=True)
    class _SubroutineLibraryPass(_machinery.LoweringPass):
        """Lower into a :class:`_SubroutineLibrary` (runs just before numba's lowering)."""

        _name = "dablib_subroutine_library"

        def __init__(self):
            _machinery.LoweringPass.__init__(self)

        def run_pass(self, state):
            state.library = _SubroutineLibrary(state.targetctx.codegen(),
                                               state.func_id.func_qualname)
            return False

    class _SubroutineCompiler(_compiler.CompilerBase):
        """numba's nopython pipeline, lowering into a :class:`_SubroutineLibrary`."""

        def define_pipelines(self):
            pm = _compiler.DefaultPassBuilder.define_nopython_pipeline(self.state)
            pm.add_pass_after(_SubroutineLibraryPass, _AnnotateTypes)
            pm.finalize()
            return [pm]

    class Kernel:
        """A function of the model, compiled by numba in two roles.

        * Called from compiled code, it is a subroutine: typed and lowered per argument
          type (per literal value with ``specialise=True``), never optimised or emitted on
          its own, linked into its callers as IR (:class:`_SubroutineLibrary`).
        * Called from Python (the kernel's entry point ``kernel._steps``, and the
          component tests), a ``numba.njit`` dispatcher compiled on that first call and
          cached: it links the closure, optimises and emits it once.

        Attributes of the dispatcher (``signatures``, ``overloads``, ...) are forwarded; the
        Python source is ``py_func``.
        """

        def __init__(self, fn, options: dict, specialise: bool):
            self.py_func = fn
            self._options = options
            self._dispatcher = None
            self.__name__ = fn.__name__
            self.__qualname__ = fn.__qualname__
            self.__module__ = fn.__module__
            self.__doc__ = fn.__doc__
            self.__wrapped__ = fn
            sub = dict(options, cache=False, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                       pipeline_class=_SubroutineCompiler)

            def typer(*args, **kwargs):
                return fn

            _overload(self, jit_options=sub, strict=False, prefer_literal=specialise)(typer)

        def dispatcher(self):
            """The ``numba.njit`` dispatcher for calls from Python (created on first use)."""
            if self._dispatcher is None:
                self._dispatcher = numba.njit(**self._options)(self.py_func)
            return self._dispatcher

        def __call__(self, *args, **kwargs):
            return self.dispatcher()(*args, **kwargs)

        #: Dispatcher attributes forwarded (numba's passes probe others, e.g. ``name``,
        #: ``targetoptions``, ``_numba_type_``: those must not create or type a dispatcher).
        FORWARDED = frozenset({"signatures", "nopython_signatures", "overloads", "stats",
                               "inspect_types", "inspect_llvm", "inspect_asm", "inspect_cfg"})

        def __getattr__(self, name):
            if name not in Kernel.FORWARDED:
                raise AttributeError(name)
            return getattr(self.dispatcher(), name)

        def __repr__(self):
            return f"<dablib_fmi kernel {self.__module__}.{self.__qualname__}>"

    def njit(*args, specialise: bool = False, **kwargs):
        """``numba.njit`` with ``cache=True`` and strict IEEE semantics, as a :class:`Kernel`.

        ``specialise=True`` compiles a subroutine per literal argument value for calls from
        compiled code (for large callees whose constant flags prune branches, e.g.
        ``kernel._evaluate``'s ``major``); otherwise one compilation per argument type.
        """
        kwargs.setdefault("cache", True)
        kwargs["fastmath"] = False
        kwargs.setdefault("error_model", "numpy")
        if args and callable(args[0]) and len(args) == 1:
            return Kernel(args[0], kwargs, specialise)
        if args:
            raise TypeError("njit: no signatures (compiled per argument type on use)")
        return lambda f: Kernel(f, kwargs, specialise)

    def _bitcast(source, result):
        """An intrinsic that reinterprets the 64 bits of a ``source`` value (numba type, e.g.
        ``types.float64``) as a ``result`` value: one LLVM ``bitcast``, no arithmetic."""

        @intrinsic
        def bitcast(typingctx, x):
            if not isinstance(x, type(source)):
                return None

            def codegen(context, builder, signature, args):
                return builder.bitcast(args[0], context.get_value_type(result))

            return result(source), codegen

        return bitcast

    _bitcast_f2i = _bitcast(types.float64, types.int64)
    _bitcast_i2f = _bitcast(types.int64, types.float64)

    @njit
    def f2i(x: float) -> int:
        """The IEEE-754 bits of the double ``x`` as a signed 64-bit integer."""
        return _bitcast_f2i(x)

    @njit
    def i2f(i: int) -> float:
        """The double whose IEEE-754 bits are the signed 64-bit integer ``i``."""
        return _bitcast_i2f(i)

else:

    def njit(*args, specialise: bool = False, **kwargs):
        """Identity decorator (numba absent or disabled)."""
        if args and callable(args[0]) and len(args) == 1:
            return args[0]
        return lambda f: f

    _pack = struct.Struct("<d")
    _unpack = struct.Struct("<q")

    def f2i(x: float) -> int:
        """The IEEE-754 bits of the double ``x`` as a signed 64-bit integer."""
        return _unpack.unpack(_pack.pack(x))[0]

    def i2f(i: int) -> float:
        """The double whose IEEE-754 bits are the signed 64-bit integer ``i``."""
        return _pack.unpack(_unpack.pack(i))[0]
