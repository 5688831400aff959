"""Result files: CSV with repr-exact floats (interface.md §1), optional Parquet; atomic writes.

A file is written to a temporary name beside its target and renamed only when complete,
so an interrupted or failed run never leaves a partial file behind.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

__all__ = ["atomic_path", "check_output_file", "check_output_dir", "write_csv", "read_csv",
           "write_table", "sha256_file", "json_safe", "write_json", "write_zip",
           "read_json_document"]


def _about(exc: OSError, target: Path, tmp: str | None = None) -> OSError:
    """``exc`` re-raised about ``target`` (the user's path, not the hidden temp file)."""
    if exc.filename in (None, tmp) or tmp is None:
        return OSError(exc.errno, exc.strerror or str(exc), str(target))
    return exc


def _hold_sigterm():
    """Block SIGTERM for this thread (``signal.pthread_sigmask``); the mask to restore, or None
    where there is no such call (Windows)."""
    import signal

    if not hasattr(signal, "pthread_sigmask"):
        return None
    return signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})


def _release_sigterm(held) -> None:
    if held is not None:
        import signal

        signal.pthread_sigmask(signal.SIG_SETMASK, held)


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
    # SIGTERM is held from before the .part file exists until the try below that removes it:
    # a SIGTERM that arrives just after mkstemp (the writer preempted there, as on a loaded
    # machine) is raised inside that try, never between the file's creation and its clean-up.
    held = _hold_sigterm()
    try:
        try:
            sweep_stale_parts(target.parent, target.name)
            fd, tmp = tempfile.mkstemp(prefix=part_prefix(target.name), suffix=".part",
                                       dir=target.parent)
        except OSError as exc:
            raise _about(exc, target) from None
        os.close(fd)
        tmp_path = Path(tmp)
    except BaseException:
        _release_sigterm(held)
        raise
    try:
        _release_sigterm(held)  # a SIGTERM that came meanwhile is raised here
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
    p = Path(path)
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
    p = Path(path)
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
    with open(path) as fh:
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
    with open(path, "rb") as fh:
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


def read_json_document(path: str | os.PathLike, format_id: str, what: str, *,
                       missing_hint: str = "") -> dict:
    """Read a dablib-fmi JSON document whose ``format`` is ``format_id`` (a manifest, an answer
    key); ValueError naming the file and ``what`` it should be otherwise."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{what} {str(path)!r} does not exist{missing_hint}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{what} {str(path)!r} is not readable JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != format_id:
        raise ValueError(f"{str(path)!r} is not a dablib-fmi {what}")
    return doc
