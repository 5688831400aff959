"""Result files: CSV with repr-exact floats (interface.md §1), optional Parquet; atomic writes.

A file is written to a temporary name beside its target and renamed only when complete,
so an interrupted or failed run never leaves a partial file behind.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import math
import os
import stat
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

__all__ = ["atomic_path", "check_output_file", "check_output_dir", "write_csv", "read_csv",
           "write_table", "sha256_file", "json_safe", "write_json", "write_zip",
           "read_json_document", "open_regular", "read_regular", "child_path", "load_json_text",
           "nonempty_path"]


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"))


def open_regular(path: str | os.PathLike, what: str, *, follow: bool = True):
    """Open ``path`` for reading (binary) if it is a regular file; ValueError naming ``what``
    and the path otherwise (missing, a FIFO, a device, a directory, unreadable).

    The one check of every file dablib-fmi reads back.  The file is opened with
    ``O_NONBLOCK`` (a FIFO without a writer cannot block) and checked with ``fstat`` on the
    open descriptor (no race between check and open); ``follow=False`` adds ``O_NOFOLLOW``
    (a symbolic link is refused: files inside a data set).
    """
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    if not follow:
        flags |= os.O_NOFOLLOW
    shown = str(path)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise ValueError(f"{what} {shown!r} does not exist") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP and not follow:
            raise ValueError(f"{what} {shown!r} is a symbolic link; refused (a data set's "
                             "files are regular files)") from None
        raise ValueError(f"{what} {shown!r} cannot be opened: {exc.strerror or exc}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = next((k for test, k in _KINDS if test(mode)), "not a regular file")
            raise ValueError(f"{what} {shown!r} is {kind}, not a regular file; refused")
        fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: str | os.PathLike, what: str, *, follow: bool = True) -> bytes:
    """The bytes of the regular file ``path`` (:func:`open_regular`); an OSError while
    reading is a ValueError naming ``what``."""
    with open_regular(path, what, follow=follow) as fh:
        try:
            return fh.read()
        except OSError as exc:
            raise ValueError(f"{what} {str(path)!r} cannot be read: {exc.strerror or exc}"
                             ) from None


def nonempty_path(path: str | os.PathLike, name: str) -> Path:
    """``Path(path)``, refusing an empty or blank text (``Path("")`` would be the current
    directory) with a ValueError naming ``name``."""
    if not str(os.fspath(path)).strip():
        raise ValueError(f"{name} is empty; give a path")
    return Path(path)


def child_path(base: str | os.PathLike, name: str, suffix: str, what: str, *,
               maximum: int | None = None) -> Path:
    """``base/<name><suffix>`` for a name that came from a file (a run id, a scenario name):
    ``name`` must pass :func:`dablib_fmi.parsers.parse_name` and the path must stay inside
    ``base`` once resolved; ValueError naming ``what`` otherwise."""
    from .parsers import RUN_ID_MAX, parse_name

    parse_name(name, what, "name", maximum or RUN_ID_MAX)
    base = Path(base)
    p = base / f"{name}{suffix}"
    root = base.resolve()
    if p.resolve().parent != root:
        raise ValueError(f"{what}: {str(p)!r} leads outside {str(root)!r}; refused")
    return p


def _about(exc: OSError, target: Path, tmp: str | None = None) -> OSError:
    """``exc`` re-raised about ``target`` (the user's path, not the hidden temp file)."""
    if exc.filename in (None, tmp) or tmp is None:
        return OSError(exc.errno, exc.strerror or str(exc), str(target))
    return exc


@contextmanager
def atomic_path(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it to ``target`` on success.

    The temporary name ``.<name>.pid<pid>-<host>-<random>.part`` names its writer; one left by
    a killed writer (SIGKILL) is removed by the next write of the same target.  On any
    exception (also SIGTERM, see :mod:`dablib_fmi.lifecycle`) it is removed at once.  Any
    OSError (read-only file system, full disk, ...) is raised with ``filename`` = ``target``.
    """
    from .lifecycle import part_prefix, sweep_stale_parts

    target = Path(target)
    if target.parent and not target.parent.exists():
        raise ValueError(f"output directory {str(target.parent)!r} does not exist")
    try:
        sweep_stale_parts(target.parent, target.name)
        fd, tmp = tempfile.mkstemp(prefix=part_prefix(target.name), suffix=".part",
                                   dir=target.parent)
    except OSError as exc:
        raise _about(exc, target) from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp creates 0600; a result file is ordinary
        os.replace(tmp_path, target)
    except OSError as exc:
        raise _about(exc, target, tmp) from None
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _probe(folder: Path, name: str) -> None:
    """Create and remove a file in ``folder``: ValueError naming ``name`` if that fails."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".dablib-fmi-probe-", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise ValueError(f"{name}: cannot create files in {str(folder)!r}: "
                         f"{exc.strerror or exc}") from None


def check_output_file(path: str | os.PathLike, name: str = "--out",
                      suffixes: tuple[str, ...] = (".csv", ".parquet")) -> Path:
    """Check, before any simulation, that the file ``path`` can be written.

    Its suffix is one of ``suffixes``, it is not a directory, and its directory exists and
    takes a new file (probed by creating one).  ValueError naming ``name`` otherwise.
    """
    p = nonempty_path(path, name)
    if suffixes and p.suffix.lower() not in suffixes:
        raise ValueError(f"{name} must end in {' or '.join(suffixes)}, got {str(path)!r}")
    if p.is_dir():
        raise ValueError(f"{name} {str(p)!r} is a directory; give a file name")
    parent = p.parent
    if not parent.exists():
        raise ValueError(f"{name}: directory {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise ValueError(f"{name}: {str(parent)!r} is not a directory")
    _probe(parent, name)
    return p


def check_output_dir(path: str | os.PathLike, name: str = "--out") -> Path:
    """Check, before anything is written, that the directory ``path`` can be used: it is a
    directory (or does not exist yet and its parent is one) and takes a new file."""
    p = nonempty_path(path, name)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{name} {str(p)!r} exists and is not a directory")
    folder = p if p.exists() else p.parent
    if not folder.is_dir():
        raise ValueError(f"{name}: parent directory {str(folder)!r} does not exist")
    _probe(folder, name)
    return p


def write_csv(path: str | os.PathLike, data: np.ndarray) -> None:
    """Write a structured array as CSV: a header of field names, values as ``repr(float)``."""
    names = data.dtype.names
    cols = [data[n].tolist() for n in names]
    with atomic_path(path) as tmp, open(tmp, "w", newline="\n") as fh:
        fh.write(",".join(names) + "\n")
        for row in zip(*cols):
            fh.write(",".join(map(repr, row)) + "\n")


def read_csv(path: str | os.PathLike) -> np.ndarray:
    """Read a CSV written by :func:`write_csv` back into a structured float array (exact)."""
    import io as _io

    with _io.TextIOWrapper(open_regular(path, "CSV file")) as fh:
        names = fh.readline().strip().split(",")
        rows = [tuple(float(v) for v in line.split(",")) for line in fh if line.strip()]
    return np.array(rows, dtype=[(n, np.float64) for n in names])


def write_table(
    path: str | os.PathLike, data: np.ndarray, units: dict[str, str] | None = None
) -> None:
    """Write ``.csv`` or ``.parquet`` (needs pyarrow; units stored as field metadata)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        write_csv(path, data)
    elif suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ValueError("writing .parquet needs pyarrow (pip install pyarrow)") from exc
        fields = [pa.field(n, pa.float64(), metadata={"unit": (units or {}).get(n, "")})
                  for n in data.dtype.names]
        table = pa.Table.from_arrays([pa.array(data[n]) for n in data.dtype.names],
                                     schema=pa.schema(fields))
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)
    else:
        raise ValueError(f"output file must end in .csv or .parquet, got {str(path)!r}")


def sha256_file(path: str | os.PathLike) -> str:
    """Hex SHA-256 of the file ``path`` (read in 1 MiB blocks)."""
    h = hashlib.sha256()
    with open_regular(path, "file") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def json_safe(obj):
    """Replace non-finite floats by strings ("inf", "-inf", "nan") for strict JSON."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return "nan" if obj != obj else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def write_json(path: str | os.PathLike, obj) -> None:
    """Write strict JSON atomically."""
    text = json.dumps(json_safe(obj), indent=1, allow_nan=False) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)


#: Time stamp of every zip member: reproducible archives (identical content, identical bytes).
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def write_zip(path: str | os.PathLike, members: dict[str, bytes], *,
              executable: tuple[str, ...] = ()) -> None:
    """Write a deflated zip archive (an FMU, an SSP) atomically, members in sorted order.

    Every member has the time stamp :data:`ZIP_DATE`; members whose name starts with one of
    ``executable`` get mode 0755, the others 0644.
    """
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(members):
            zi = zipfile.ZipInfo(name, ZIP_DATE)
            zi.compress_type = zipfile.ZIP_DEFLATED
            zi.external_attr = (0o755 if name.startswith(executable) else 0o644) << 16
            zf.writestr(zi, members[name])


def _no_constant(name: str):
    raise ValueError(f"holds {name}, which is not a number in JSON (write finite numbers)")


def load_json_text(data: bytes | str, what: str, bad: str = " is not readable JSON"):
    """Parse strict JSON: ``NaN``/``Infinity`` and integers of more than 100 digits are
    refused; every failure is a one-line ValueError naming ``what``."""
    from .parsers import INT_DIGITS_MAX

    def big_int(text: str) -> int:
        if len(text.lstrip("-")) > INT_DIGITS_MAX:
            raise ValueError(f"holds an integer of {len(text.lstrip('-'))} digits (at most "
                             f"{INT_DIGITS_MAX})")
        return int(text)

    try:
        text = data.decode("utf-8-sig") if isinstance(data, bytes) else data
        return json.loads(text, parse_constant=_no_constant, parse_int=big_int)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"{what}{bad}: {' '.join(str(exc).split())}") from None
    except ValueError as exc:
        raise ValueError(f"{what} {exc}") from None


def read_json_document(path: str | os.PathLike, format_id: str, what: str, *,
                       missing_hint: str = "") -> dict:
    """Read a dablib-fmi JSON document whose ``format`` is ``format_id`` (a manifest, an answer
    key); ValueError naming the file and ``what`` it should be otherwise."""
    path = Path(path)
    if not os.path.lexists(path):
        raise ValueError(f"{what} {str(path)!r} does not exist{missing_hint}")
    doc = load_json_text(read_regular(path, what), f"{what} {str(path)!r}")
    if not isinstance(doc, dict) or doc.get("format") != format_id:
        raise ValueError(f"{str(path)!r} is not a dablib-fmi {what}")
    return doc
