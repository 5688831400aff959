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

__all__ = ["JIT", "njit", "f2i", "i2f"]

JIT = os.environ.get("DABLIB_FMI_JIT", "1") != "0"
if JIT:
    try:
        import numba
        from numba import types
        from numba.extending import intrinsic
    except ImportError:  # pragma: no cover - exercised where numba is absent
        JIT = False


#: The package root (``dablib_fmi/``): every module below it, in any subfolder, is ours.
_PKG_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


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
        if rel == "model/_jit.py" or b"dablib_fmi.model._jit" in text:
            h.update(rel.encode() + b"\0" + text)
    return h.hexdigest()[:20]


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
            base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
                os.path.expanduser("~"), ".cache", "dablib-fmi", "numba"
            )
            self._cache_path = os.path.join(base, _DIGEST)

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

    def njit(*args, **kwargs):
        """``numba.njit`` with ``cache=True`` and strict IEEE semantics."""
        kwargs.setdefault("cache", True)
        kwargs["fastmath"] = False
        kwargs.setdefault("error_model", "numpy")
        if args and callable(args[0]) and len(args) == 1:
            return numba.njit(**kwargs)(args[0])
        return numba.njit(*args, **kwargs)

    @intrinsic
    def _bitcast_f2i(typingctx, x):
        if not isinstance(x, types.Float):
            return None
        sig = types.int64(types.float64)

        def codegen(context, builder, signature, args):
            from llvmlite import ir

            return builder.bitcast(args[0], ir.IntType(64))

        return sig, codegen

    @intrinsic
    def _bitcast_i2f(typingctx, i):
        if not isinstance(i, types.Integer):
            return None
        sig = types.float64(types.int64)

        def codegen(context, builder, signature, args):
            from llvmlite import ir

            return builder.bitcast(args[0], ir.DoubleType())

        return sig, codegen

    @numba.njit(cache=True, inline="always")
    def f2i(x: float) -> int:
        """The IEEE-754 bits of the double ``x`` as a signed 64-bit integer."""
        return _bitcast_f2i(x)

    @numba.njit(cache=True, inline="always")
    def i2f(i: int) -> float:
        """The double whose IEEE-754 bits are the signed 64-bit integer ``i``."""
        return _bitcast_i2f(i)

else:

    def njit(*args, **kwargs):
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
