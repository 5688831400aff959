"""Process lifecycle: SIGTERM handling, workers that die with their parent, temporary files
of dead processes, and the exclusive lock of an output directory (issue 12, class 4).

* :func:`install_sigterm` (the CLI): SIGTERM raises :class:`Terminated` in the main thread, so
  every ``finally`` runs (partial files and extracted FMUs are removed); the CLI exits 143
  (128 + SIGTERM), the shell convention.
* :func:`init_worker` (pool initializer): the worker gets SIGTERM when its parent dies
  (Linux ``prctl(PR_SET_PDEATHSIG)``), watches ``getppid()`` in a thread as a fallback, and on
  SIGTERM removes its registered temporary folders and exits at once.
* Temporary names carry the writer's PID (``dablib_fmi_fmu_<pid>_...``,
  ``.<name>.pid<pid>-<host>-<random>.part``); :func:`sweep_stale_fmu_dirs` and
  :func:`sweep_stale_parts` remove those of processes that no longer exist (left by SIGKILL).
* :func:`dir_lock`: ``fcntl.flock`` on ``DIR/.lock`` holding pid, host and start time; a
  second writer gets :class:`LockedError` (a ValueError: exit 2) naming the holder.  The kernel
  releases a flock when its holder dies, so a lock is never stale (a ``.lock`` file left by a
  killed holder is simply locked again); a normal release removes the file.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

__all__ = ["Terminated", "LockedError", "install_sigterm", "terminating", "init_worker",
           "register_temp", "unregister_temp", "fmu_tmp_prefix", "sweep_stale_fmu_dirs",
           "part_prefix", "sweep_stale_parts", "pid_alive", "dir_lock", "check_unlocked",
           "file_lock", "check_file_unlocked",
           "LOCK_NAME", "EXIT_TERMINATED", "install_sigint", "interrupted"]

EXIT_TERMINATED = 128 + signal.SIGTERM  # 143
LOCK_NAME = ".lock"
FMU_TMP = "dablib_fmi_fmu_"
_FMU_DIR = re.compile(r"^dablib_fmi_fmu_(\d+)_")
_HOST = re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname()) or "host"

_terminating = threading.Event()
_temps: set[str] = set()
_temps_lock = threading.Lock()


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM (a BaseException, as KeyboardInterrupt)."""


class LockedError(ValueError):
    """The output directory is locked by another writer (the message names it)."""


def terminating() -> bool:
    """True once SIGTERM was received (an FMU may have swallowed the :class:`Terminated`)."""
    return _terminating.is_set()


def _raise_terminated(signum, frame) -> None:
    if _terminating.is_set():
        return  # a second SIGTERM must not interrupt the clean-up of the first
    _terminating.set()
    raise Terminated()


_interrupted = threading.Event()


def interrupted() -> bool:
    """True once SIGINT was received after :func:`install_sigint`: an extension module may
    have turned the KeyboardInterrupt into another exception (numpy's C code, interrupted
    while it imports ``datetime``, raises ImportError)."""
    return _interrupted.is_set()


def _raise_interrupt(signum, frame) -> None:
    _interrupted.set()
    raise KeyboardInterrupt


def install_sigint() -> None:
    """SIGINT -> KeyboardInterrupt as Python's own handler, and remembered (:func:`interrupted`,
    cleared here).  Only in the main thread and over Python's default handler (a host that
    set its own, or ignores SIGINT, keeps it)."""
    _interrupted.clear()
    if threading.current_thread() is threading.main_thread() and signal.getsignal(
            signal.SIGINT) in (signal.default_int_handler, _raise_interrupt):
        signal.signal(signal.SIGINT, _raise_interrupt)


def install_sigterm() -> None:
    """SIGTERM -> :class:`Terminated` in the main thread (no-op outside the main thread)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_terminated)


# ---- temporary folders of this process ----

def register_temp(path: str | os.PathLike) -> None:
    """Remember a temporary folder to remove if this worker is terminated."""
    with _temps_lock:
        _temps.add(str(path))


def unregister_temp(path: str | os.PathLike) -> None:
    with _temps_lock:
        _temps.discard(str(path))


def _remove_temps() -> None:
    with _temps_lock:
        paths = list(_temps)
        _temps.clear()
    for p in paths:
        shutil.rmtree(p, ignore_errors=True)


def _worker_exit(signum=None, frame=None) -> None:
    """SIGTERM in a pool worker: remove its temporary folders and exit now.

    (The pool's worker loop catches every exception of a task, so unwinding would not end the
    process; ``os._exit`` does.)"""
    _terminating.set()
    if not _exit_lock.acquire(blocking=False):  # the signal and the watcher thread both came
        if _exit_owner[0] == threading.get_ident():
            return  # a signal during our own clean-up: let it finish
        while True:  # the other one removes the folders and ends the process
            time.sleep(60)
    _exit_owner[0] = threading.get_ident()
    _remove_temps()
    os._exit(EXIT_TERMINATED)


_exit_lock = threading.Lock()
_exit_owner = [0]


def _set_pdeathsig(sig: int) -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - no prctl
        return False


def init_worker(parent_pid: int, poll_s: float = 0.5) -> None:
    """Pool-worker initializer: die with the parent ``parent_pid``, clean up on SIGTERM.

    Ctrl-C goes to the whole process group; the parent handles it (and terminates the
    workers), so the worker ignores SIGINT.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_exit)
    _set_pdeathsig(signal.SIGTERM)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        _worker_exit()

    def watch() -> None:  # fallback where PDEATHSIG is missing (or the signal was lost)
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent_pid:
                _worker_exit()

    threading.Thread(target=watch, name="dablib-fmi-parent-watch", daemon=True).start()


# ---- stale temporary files of dead processes ----

def pid_alive(pid: int) -> bool:
    """Does process ``pid`` exist on this host (zombies count as dead)?"""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except (OSError, IndexError):
        return True


def fmu_tmp_prefix() -> str:
    """Prefix of an extracted-FMU folder of this process: ``dablib_fmi_fmu_<pid>_``."""
    return f"{FMU_TMP}{os.getpid()}_"


def sweep_stale_fmu_dirs(tmp: str | os.PathLike | None = None) -> list[Path]:
    """Remove ``dablib_fmi_fmu_<pid>_*`` folders in ``tmp`` (default: the temp dir) whose
    process is gone; returns them.  Folders of live processes are kept."""
    base = Path(tmp or tempfile.gettempdir())
    removed = []
    try:
        entries = list(base.iterdir())
    except OSError:
        return removed
    for p in entries:
        m = _FMU_DIR.match(p.name)
        if m and not pid_alive(int(m.group(1))) and p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def part_prefix(name: str) -> str:
    """Prefix of the temporary file beside ``name``: ``.<name>.pid<pid>-<host>-``."""
    return f".{name}.pid{os.getpid()}-{_HOST}-"


def sweep_stale_parts(folder: str | os.PathLike, name: str | None = None) -> list[Path]:
    """Remove ``.<name>.pid<pid>-<host>-*.part`` files in ``folder`` written on this host by a
    process that is gone (``name=None``: of any target); returns them."""
    pat = re.compile(r"^\.(?P<name>.+)\.pid(?P<pid>\d+)-(?P<host>.+)-[A-Za-z0-9_]+\.part$")
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for p in entries:
        m = pat.match(p.name)
        if not m or (name is not None and m.group("name") != name):
            continue
        if m.group("host") == _HOST and not pid_alive(int(m.group("pid"))) and p.is_file():
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
    return removed


# ---- exclusive lock of an output directory ----

def _locked_error(fd: int, folder: Path, what: str, path: Path | None = None) -> LockedError:
    holder = os.pread(fd, 512, 0).decode("utf-8", "replace").split()
    info = dict(kv.split("=", 1) for kv in holder if "=" in kv)
    who = (f"process {info.get('pid', '?')} on host {info.get('host', '?')} since "
           f"{info.get('since', '?')}" if info else "another process")
    return LockedError(f"{what} {str(folder)!r} is in use by {who} (lock file "
                       f"{str(path or folder / LOCK_NAME)!r}); wait until it has finished, or "
                       "stop it")


def check_unlocked(folder: str | os.PathLike, what: str = "--out") -> None:
    """LockedError naming the holder if another process holds ``folder``'s lock now (a
    first check, before reading the folder; creates nothing)."""
    check_file_unlocked(Path(folder) / LOCK_NAME, what, Path(folder))


def _open_lock(path: Path, flags: int, what: str, owner: Path) -> int | None:
    """Open a lock file without blocking or following a link; None if it does not exist;
    ValueError if it is not a regular file (a FIFO there would block every writer)."""
    import stat

    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK)
    except (FileNotFoundError, NotADirectoryError):
        return None  # no lock file (or the owner is not a directory: the caller says so)
    except OSError as exc:
        raise ValueError(f"{what} {str(owner)!r}: cannot open the lock file {str(path)!r} "
                         f"({exc.strerror}; a symbolic link?)") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise ValueError(f"{what} {str(owner)!r}: the lock file {str(path)!r} is not a "
                         "regular file (a FIFO or a device?); remove it")
    return fd


def check_file_unlocked(path: str | os.PathLike, what: str, owner: str | os.PathLike) -> None:
    """LockedError naming the holder if another process holds the lock file ``path`` of
    ``owner`` (a directory, an answer key) now; creates nothing."""
    import fcntl

    path, owner = Path(path), Path(owner)
    with _held_lock:
        if str(path.resolve()) in _held:
            return  # this process holds it
    fd = _open_lock(path, os.O_RDONLY, what, owner)
    if fd is None:
        return  # no lock file: nobody holds it
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
    except BlockingIOError:
        raise _locked_error(fd, owner, what, path) from None
    except OSError:
        pass
    finally:
        os.close(fd)


_held: dict[str, list] = {}  # resolved dir -> [fd, depth]
_held_lock = threading.Lock()


@contextlib.contextmanager
def dir_lock(folder: str | os.PathLike, what: str = "--out") -> Iterator[Path]:
    """Hold an exclusive ``flock`` on ``folder/.lock`` (re-entrant in this process).

    ``folder`` must exist.  Raises :class:`LockedError` naming the holder (pid, host, since)
    if another process holds it.
    """
    with file_lock(Path(folder) / LOCK_NAME, what, Path(folder)) as path:
        yield path


@contextlib.contextmanager
def file_lock(path: str | os.PathLike, what: str, owner: str | os.PathLike) -> Iterator[Path]:
    """Hold an exclusive ``flock`` on the lock file ``path`` that guards ``owner`` (a
    directory, an answer key); re-entrant in this process.  LockedError naming the holder if
    another process holds it; ValueError if ``path`` is not a regular file."""
    import fcntl

    path, folder = Path(path), Path(owner)
    key = str(path.resolve())
    with _held_lock:
        if key in _held:
            _held[key][1] += 1
            reentered = True
        else:
            reentered = False
    if reentered:
        try:
            yield path
        finally:
            with _held_lock:
                _held[key][1] -= 1
        return
    for _attempt in range(50):
        fd = _open_lock(path, os.O_RDWR | os.O_CREAT, what, folder)
        if fd is None:  # pragma: no cover - O_CREAT
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            err = _locked_error(fd, folder, what, path)
            os.close(fd)
            raise err from None
        except OSError as exc:
            os.close(fd)
            raise ValueError(f"{what} {str(folder)!r}: cannot lock {str(path)!r} "
                             f"({exc.strerror})") from None
        try:  # the holder unlinks the file on release: make sure ours is still the file
            same = os.fstat(fd).st_ino == os.stat(path, follow_symlinks=False).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    else:  # pragma: no cover - 50 releases in a row between open and flock
        raise ValueError(f"{what} {str(folder)!r}: cannot lock {str(path)!r} (it keeps being "
                         "replaced)")
    fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
    since = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"pid={os.getpid()} host={socket.gethostname()} since={since}\n".encode(), 0)
    with _held_lock:
        _held[key] = [fd, 1]
    try:
        yield path
    finally:
        with _held_lock:
            del _held[key]
        with contextlib.suppress(OSError):
            path.unlink()  # while still locked; a waiting opener sees the inode change
        os.close(fd)  # releases the flock


#: The one line printed on Ctrl-C (SIGINT) by the command line.
INTERRUPTED = "dablib-fmi: interrupted; no partial output was kept"


def exit_interrupted() -> None:
    """End the process with code 130 now (the clean-up of the interrupted command has run).

    A Ctrl-C that lands inside C code which runs Python through ``PyRun_*`` (numba, llvmlite
    while the kernel loads) marks the interpreter "interrupted", and Python would then end
    the process by SIGINT (-2) although the interrupt was handled; ``os._exit`` keeps 130."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(130)
