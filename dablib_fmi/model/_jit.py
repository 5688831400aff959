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
#: compiles advance and peek; docs/model-notes.md "Speed"); the wall time is longer on a busy
#: machine.  Quoted by the compile notices of the CLI and the FMUs.
COLD_START_S = 30


def kernel_cache_cold() -> bool:
    """True if the next simulation compiles the kernel: the cache folder holds no numba index
    file (``kernel.*.pyXY.nbi``) for this Python.  A directory listing, nothing compiled."""
    import glob
    import sys

    folder = cache_folder()
    if folder is None:
        return False
    tag = f"py{sys.version_info.major}{sys.version_info.minor}"
    return not glob.glob(os.path.join(glob.escape(folder), f"kernel.*.{tag}.nbi"))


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

    def _one_specialisation(disp):
        """Make compiled callers of ``disp`` use the non-literal argument types.

        numba types a constant argument of a call from compiled code as a literal
        (``Literal[int](29)``) and compiles the callee once per distinct constant: eight
        copies of ``kernel._noise``, two of each backlash and memo helper.  LLVM inlines the
        small helpers into their callers and folds the constants there anyway, so one
        specialisation per type is compiled instead.
        """
        orig = disp.get_call_template

        def get_call_template(args, kws):
            return orig(tuple(types.unliteral(a) for a in args),
                        {k: types.unliteral(v) for k, v in kws.items()})

        disp.get_call_template = get_call_template
        return disp

    def njit(*args, specialise: bool = False, **kwargs):
        """``numba.njit`` with ``cache=True`` and strict IEEE semantics.

        ``specialise=True`` keeps numba's compilation per literal argument value for calls
        from compiled code (for large callees whose constant flags prune branches, e.g.
        ``kernel._evaluate``'s ``major``); otherwise one compilation per argument type.
        """
        kwargs.setdefault("cache", True)
        kwargs["fastmath"] = False
        kwargs.setdefault("error_model", "numpy")
        wrap = (lambda d: d) if specialise else _one_specialisation
        if args and callable(args[0]) and len(args) == 1:
            return wrap(numba.njit(**kwargs)(args[0]))
        dec = numba.njit(*args, **kwargs)
        return lambda f: wrap(dec(f))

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

    @numba.njit(cache=True)
    def f2i(x: float) -> int:
        """The IEEE-754 bits of the double ``x`` as a signed 64-bit integer."""
        return _bitcast_f2i(x)

    @numba.njit(cache=True)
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
