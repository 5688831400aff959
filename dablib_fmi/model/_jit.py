"""Optional numba compilation.

Every kernel of dablib-fmi is plain Python written in the subset that numba's
``njit`` compiles.  When numba is importable (and ``DABLIB_FMI_JIT`` is not ``0``)
the kernels are compiled with ``cache=True`` and *without* fastmath, so that the
compiled and the interpreted path give identical bits; otherwise the decorator is
the identity and the same source runs in the interpreter (slowly).

Two fallbacks keep a working install working (issue 21 item 4, issue 18 item 6):

* The fast compile (:class:`Kernel`: subroutines linked as IR, one optimisation per entry
  point) and the package-wide cache key use numba internals (a private cache locator
  class, its list of locators, the JIT code library's private attributes, the compiler's
  pass machinery).  If a numba release lacks any of them, :data:`FALLBACK` says which, and
  :func:`njit` is stock ``numba.njit`` caching into the same digest-named folder
  (:func:`cache_folder`, ``-stock`` appended): the same bits, a slower first compile.
* A kernel cache folder that cannot be written (read-only, another owner, a file in the
  way) is replaced, for this process, by a new private temporary folder seeded with what
  the unwritable one holds (a warm read-only cache stays warm), with one RuntimeWarning
  naming the folder and ``NUMBA_CACHE_DIR`` (:func:`cache_warning`).  Without any writable
  folder the kernels compile uncached.

Processes that need the same kernel at the same time on a cold cache (workbench ``--jobs``,
Dask workers, FMUs in several processes) compile it once: each kernel and signature compiles
under a file lock in the cache folder, and a process that waited loads the machine code the
other saved (:func:`_serialise_compiles`; POSIX only).
"""

from __future__ import annotations

import os
import struct

from ..digest import KERNEL_ROOTS, import_closure

__all__ = ["JIT", "njit", "direct", "f2i", "i2f", "cache_folder", "cache_warning",
           "kernel_cache_cold", "COLD_START_S", "FALLBACK", "slp_vectorized"]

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


def _cache_key() -> str:
    """The numba cache key of all kernels: SHA-256 over the sources compiled code can use, the
    import closure of the model package (:data:`dablib_fmi.digest.KERNEL_ROOTS`, without
    package ``__init__`` files).  Not the model digest (:mod:`dablib_fmi.digest`), which covers
    every source that affects results."""
    import hashlib

    h = hashlib.sha256()
    for rel in import_closure(KERNEL_ROOTS, _PKG_DIR, packages=False):
        with open(os.path.join(_PKG_DIR, rel), "rb") as fh:
            h.update(rel.encode() + b"\0" + fh.read())
    return h.hexdigest()[:20]


def configured_cache_folder() -> str | None:
    """The folder the kernels are cached in by configuration: ``$NUMBA_CACHE_DIR/<cache key>``
    (default ``$XDG_CACHE_HOME`` or ``~/.cache``; Windows: ``%LOCALAPPDATA%``, then
    ``dablib-fmi/numba/<cache key>``); a bundled copy of the package (an FMU's) caches apart,
    since its machine code names its own modules; ``-stock`` appended under :data:`FALLBACK`.
    None when nothing is compiled."""
    if not JIT:
        return None
    if os.name == "nt":  # where fmu_src/dablib_fmi_boot.py's user_cache() puts the model copy
        user = os.environ.get("LOCALAPPDATA") or os.path.join(os.path.expanduser("~"),
                                                              "AppData", "Local")
    else:
        user = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                ".cache")
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(user, "dablib-fmi", "numba")
    sub = _DIGEST if _PKG_NAME == "dablib_fmi" else f"{_PKG_NAME}-{_DIGEST}"
    return os.path.join(base, sub + ("-stock" if FALLBACK else ""))


#: configured folder -> (the folder used, whether it is writable); decided once per process.
_USABLE: dict[str, tuple[str, bool]] = {}
_WARNING: list[str] = []


def cache_folder() -> str | None:
    """The folder numba caches the kernels in: :func:`configured_cache_folder`, or, if that
    cannot be written, a private temporary folder of this process (:func:`cache_warning`).
    None when nothing is compiled (no numba)."""
    want = configured_cache_folder()
    if want is None:
        return None
    if want not in _USABLE:
        _USABLE[want] = _usable(want)
    return _USABLE[want][0]


def _cacheable() -> bool:
    """Whether compiled kernels can be cached at all (some folder is writable)."""
    return cache_folder() is not None and _USABLE[configured_cache_folder()][1]


def _writable(folder: str) -> bool:
    """Whether numba can write into ``folder``: a file can be made there, or (if it does
    not exist yet) in its nearest existing parent, which must be a folder (nothing is
    created here)."""
    import tempfile

    probe = folder
    while not os.path.lexists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            return False
        probe = parent
    if not os.path.isdir(probe):
        return False  # a file in the way
    if probe != folder:
        return os.access(probe, os.W_OK | os.X_OK)
    try:
        tempfile.TemporaryFile(dir=folder).close()
        return True
    except OSError:
        return False


def _usable(want: str) -> tuple[str, bool]:
    """(folder, cacheable) for the configured folder ``want``: itself if writable, else a
    new temporary folder seeded with its content (one warning), else ``want`` uncached."""
    import atexit
    import shutil
    import tempfile
    import warnings

    if _writable(want):
        return want, True
    try:
        tmp = tempfile.mkdtemp(prefix="dablib-fmi-numba-")
    except OSError as exc:
        why = (f"no temporary folder either ({exc.strerror or exc}): the kernels compile "
               "again in every process, uncached")
        tmp = None
    else:
        atexit.register(shutil.rmtree, tmp, True)
        if os.path.isdir(want):
            try:  # a warm read-only cache stays warm: numba's files are keyed by content
                shutil.copytree(want, tmp, dirs_exist_ok=True)
            except (OSError, shutil.Error):
                pass
        why = (f"using the temporary cache {tmp} for this process (the kernels compile "
               "again in each new process)")
    _WARNING.append(f"dablib-fmi: the kernel cache folder {want} cannot be written; {why}; "
                    "set NUMBA_CACHE_DIR to a writable folder")
    warnings.warn_explicit(_WARNING[-1], RuntimeWarning, "dablib-fmi", 0)
    return (tmp, True) if tmp else (want, False)


def cache_warning() -> str | None:
    """The warning of :func:`cache_folder` if the configured folder could not be written in
    this process, else None."""
    return _WARNING[-1] if _WARNING else None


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
    # stock numba (FALLBACK) puts the index files one folder down, per source folder
    pattern = os.path.join("*", "") if FALLBACK else ""
    found = glob.glob(os.path.join(glob.escape(folder), pattern + f"kernel.*.{tag}.nbi"))
    return not [p for p in found if not os.path.basename(p).startswith("kernel._steps_batch-")]


def slp_vectorized(call):
    """``call()`` with LLVM's SLP vectoriser on for what it compiles (the lockstep batch
    kernel's entry point: docs/model-notes.md "Lane batching"), and the numba setting
    restored afterwards.  numba reads ``numba.core.config.SLP_VECTORIZE`` each time it builds
    an optimisation pipeline, so this changes no other kernel's machine code, the process's
    environment (``NUMBA_SLP_VECTORIZE`` is never set) nor any later compile.  No bit changes:
    vector instructions are the same IEEE operations (no fastmath).  ``DABLIB_FMI_SLP=0`` in
    the environment leaves the vectoriser off (for measurements; numba's cache does not tell
    the two builds apart, so use a cache folder of its own)."""
    if not JIT or os.environ.get("DABLIB_FMI_SLP", "1") == "0":
        return call()
    from numba.core import config

    before = config.SLP_VECTORIZE
    config.SLP_VECTORIZE = 1
    try:
        return call()
    finally:
        config.SLP_VECTORIZE = before


try:
    import fcntl
except ImportError:  # Windows: kernels compile without the cross-process lock
    fcntl = None

#: Seconds a process waits for another's compile of the same kernel (then compiles itself).
COMPILE_LOCK_WAIT_S = 600.0


class _file_lock:
    """An exclusive ``flock`` on ``path`` (created if missing) for a ``with`` block, waiting at
    most :data:`COMPILE_LOCK_WAIT_S`; without a lock (a file that cannot be opened, a wait
    that times out) the block runs anyway.  The kernel releases it if the holder dies."""

    def __init__(self, path: str):
        self.path = path
        self.fd = -1

    def __enter__(self):
        import time

        try:
            self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:
            return self
        deadline = time.monotonic() + COMPILE_LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return self
            except BlockingIOError:
                if time.monotonic() > deadline:
                    break
                time.sleep(0.05)
            except OSError:  # a file system without locks
                break
        os.close(self.fd)
        self.fd = -1
        return self

    def __exit__(self, *exc):
        if self.fd >= 0:
            os.close(self.fd)  # releases the lock
            self.fd = -1


def _private_api() -> str | None:
    """None if numba has every internal name :class:`Kernel` and the package cache locator
    use, else the first one missing (then :func:`njit` is stock ``numba.njit``)."""
    import importlib
    import inspect

    needed = {
        "numba.core.caching": ("_SourceFileBackedLocatorMixin", "_CacheLocator",
                               "FunctionCache._impl_class._locator_classes"),
        "numba.core.compiler": ("CompilerBase", "DefaultPassBuilder.define_nopython_pipeline"),
        "numba.core.compiler_machinery": ("register_pass", "LoweringPass"),
        "numba.core.codegen": ("JITCodeLibrary._raise_if_finalized",
                               "JITCodeLibrary._get_module_for_linking",
                               "JITCodeLibrary._finalize_dynamic_globals",
                               "JITCodeLibrary.finalize"),
        "numba.core.typed_passes": ("AnnotateTypes",),
        "numba.extending": ("overload",),
    }
    for module, names in needed.items():
        try:
            mod = importlib.import_module(module)
        except ImportError:
            return module
        for dotted in names:
            obj = mod
            for part in dotted.split("."):
                obj = getattr(obj, part, None)
                if obj is None:
                    return f"{module}.{dotted}"
    params = inspect.signature(importlib.import_module("numba.extending").overload).parameters
    for name in ("jit_options", "strict", "prefer_literal"):
        if name not in params:
            return f"numba.extending.overload({name}=...)"
    from numba.core import caching

    if not isinstance(caching.FunctionCache._impl_class._locator_classes, list):
        return "numba.core.caching.FunctionCache._impl_class._locator_classes (a list)"
    return None


#: Why :func:`njit` is stock ``numba.njit`` (the numba internal that is missing), or None.
FALLBACK: str | None = None
if JIT:
    FALLBACK = _private_api()
    if FALLBACK is not None:
        FALLBACK = (f"numba {numba.__version__} lacks {FALLBACK}: compiling with stock "
                    "numba.njit (the same results, a slower first compile)")

if JIT and FALLBACK is None:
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
                options = self._options
                cached = bool(options.get("cache")) and _cacheable()
                if options.get("cache") and not cached:
                    options = dict(options, cache=False)  # no writable folder at all
                d = numba.njit(**options)(self.py_func)
                if cached:
                    _serialise_compiles(d, self.__module__ + "." + self.__qualname__)
                self._dispatcher = d
            return self._dispatcher

        def __call__(self, *args, **kwargs):
            # one Python frame per call from Python: the dispatcher is looked up, not made
            # (hot callers hold :func:`direct`'s dispatcher and skip this frame too)
            d = self._dispatcher
            if d is None:
                d = self.dispatcher()
            return d(*args, **kwargs)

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

    def _serialise_compiles(d, name: str) -> None:
        """Make the numba dispatcher ``d`` (of the kernel ``name``) compile each signature under
        an exclusive file lock in the cache folder, one per kernel and signature
        (``.<name>-<hash>.lock``): processes that need the same machine code at the same time
        (workbench ``--jobs``, Dask workers, FMUs in several processes, on a cold cache) compile
        it once; the others wait for it and load it from the cache (numba looks there first,
        under the lock).  A process waits at most :data:`COMPILE_LOCK_WAIT_S`, then compiles
        anyway.  Not where ``fcntl`` is missing (Windows), nor for a compile nested in
        another (numba's compiler lock already held: never wait on a file while holding it)."""
        from numba.core import compiler_lock

        held = getattr(compiler_lock.global_compiler_lock, "is_locked", None)
        if fcntl is None or held is None:
            return
        compile_sig = d.compile
        folder = cache_folder()

        def compile(sig):
            if sig in d.overloads or held():
                return compile_sig(sig)
            import hashlib

            key = hashlib.sha256(str(sig).encode()).hexdigest()[:16]
            with _file_lock(os.path.join(folder, f".{name}-{key}.lock")):
                return compile_sig(sig)

        d.compile = compile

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

elif JIT:  # FALLBACK: stock numba.njit, cached in the digest-named folder
    _DIGEST = _cache_key()

    def njit(*args, specialise: bool = False, **kwargs):
        """Stock ``numba.njit`` with ``cache=True`` and strict IEEE semantics (:data:`FALLBACK`):
        each function gets its own dispatcher; the cache goes to :func:`cache_folder` (numba's
        ``config.CACHE_DIR``, set while the dispatcher is made).  ``specialise`` is ignored."""
        kwargs.setdefault("cache", True)
        kwargs["fastmath"] = False
        kwargs.setdefault("error_model", "numpy")

        def decorate(fn):
            options = kwargs
            src = os.path.abspath(getattr(fn.__code__, "co_filename", ""))
            if not (options["cache"] and src.startswith(_PKG_DIR + os.sep) and _cacheable()):
                # as the package locator: only this package's functions are cached
                return numba.njit(**dict(options, cache=False))(fn)
            from numba.core import config

            before = config.CACHE_DIR
            config.CACHE_DIR = cache_folder()
            try:
                return numba.njit(**options)(fn)
            finally:
                config.CACHE_DIR = before

        if args and callable(args[0]) and len(args) == 1:
            return decorate(args[0])
        if args:
            raise TypeError("njit: no signatures (compiled per argument type on use)")
        return decorate

def direct(fn):
    """The callable that runs ``fn`` from Python with the least overhead: a :class:`Kernel`'s
    numba dispatcher (made now, compiled on its first call, as a call of the Kernel would),
    anything else (a stock dispatcher, an interpreted function) as is.  The same machine code
    as calling ``fn``; for loops that call a kernel per sample (dablib_fmi.sim.process)."""
    kernel = globals().get("Kernel")
    if kernel is not None and isinstance(fn, kernel):
        return fn.dispatcher()
    return fn


if JIT:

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
