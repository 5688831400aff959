"""Executors of a data set: a local process pool or a Dask distributed cluster.

Each worker runs :func:`dablib_fmi.workbench.runs.execute` and returns the encoded files;
the coordinating process (:func:`dablib_fmi.workbench.manifest.generate`) writes them.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading

from ..digest import model_digest
from ..model.faults import FaultSchedule
from ..model.kernel import batch_width
from ..parsers import parse_scheduler
from ..sim.blocks import dgen
from ..version import __version__
from .plans import GenConfig, RunSpec
from .runs import batchable, execute_batch, worker_info

__all__ = ["run_pool", "run_dask", "connect_dask", "check_scheduler_address", "plan_tasks",
           "batch_lanes", "CONNECT_TIMEOUT_S", "HANDSHAKE_TIMEOUT_S", "CLIENT_TIMEOUT_S",
           "NO_WORKER_S"]


def batch_lanes(batch: bool | None = None) -> int:
    """Lanes per task of a data set: :data:`dablib_fmi.sim.batch.DEFAULT_LANES` with ``batch``
    (``--batch``), 1 (every run alone) with ``batch=False`` (``--no-batch``); ``None``: batches
    unless the environment has ``DABLIB_FMI_BATCH=0`` (docs/workbench.md "Lane batching")."""
    from ..sim.batch import DEFAULT_LANES, batching_enabled

    if batch is None:
        batch = batching_enabled()
    return DEFAULT_LANES if batch else 1


def plan_tasks(todo: list[RunSpec], cfg: GenConfig, workers: int,
               lanes: int | None = None) -> list[list[RunSpec]]:
    """Group the runs into tasks: lockstep batches of up to ``lanes`` runs, or single runs.

    ``lanes`` defaults to :func:`batch_lanes` (batches of 8 unless ``DABLIB_FMI_BATCH=0``).
    Batchable runs (:func:`runs.batchable`) are first dealt to
    ``workers`` bins, longest first into the least loaded bin, so that batching keeps the
    workers as evenly loaded as single runs would; each bin is then cut, longest first, into
    batches of runs of similar length: a batch takes the next run only if that run is at least
    half as long as the batch's first (a finished lane still costs its share of every step of
    the batch, so the seven 85 500-s runs of Step I do not carry 1 500-s ones along).  A batch
    of one run is a single run.  Tasks are returned longest first.  Which runs share a batch
    changes no bit of any file (every lane equals its scalar run).
    """
    if lanes is None:
        lanes = batch_lanes()
    single = [[s] for s in todo if lanes <= 1 or not batchable(s, cfg)]
    lanes_todo = [s for s in todo if lanes > 1 and batchable(s, cfg)]
    bins: list[list[RunSpec]] = [[] for _ in range(max(1, workers))]
    load = [0.0] * len(bins)
    for s in sorted(lanes_todo, key=lambda s: -s.t_stop):
        i = min(range(len(bins)), key=lambda j: load[j])
        bins[i].append(s)
        load[i] += s.t_stop
    tasks = single
    for b in bins:
        batch: list[RunSpec] = []
        for s in b:  # longest first
            if batch and (len(batch) == lanes or 2.0 * s.t_stop < batch[0].t_stop):
                tasks.append(batch)
                batch = []
            batch.append(s)
        if batch:
            tasks.append(batch)
    return sorted(tasks, key=lambda t: -sum(s.t_stop for s in t))

_QUEUE = None  # progress queue of a pool worker (set by _init_pool_worker)


def _init_pool_worker(queue, parent_pid: int) -> None:
    """Pool initializer: the progress queue; the worker dies with its parent and removes its
    temporary folders on SIGTERM (:func:`dablib_fmi.lifecycle.init_worker`)."""
    global _QUEUE
    from ..lifecycle import init_worker

    init_worker(parent_pid)
    _QUEUE = queue


def _pool_task(specs: list[RunSpec], cfg: GenConfig) -> list[dict]:
    sink = _QUEUE.put if _QUEUE is not None else None
    return execute_batch(specs, cfg, sink)


def _dask_task(specs: list[RunSpec], cfg: GenConfig, topic: str | None) -> list[dict]:
    sink = None
    if topic:
        from distributed import get_worker

        worker = get_worker()

        def sink(item):
            worker.log_event(topic, item)

    return execute_batch(specs, cfg, sink)



def run_pool(todo: list[RunSpec], cfg: GenConfig, n: int, commit, prog,
             lanes: int = 1) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue() if prog.enabled else None
    tasks = plan_tasks(todo, cfg, n, lanes)
    if cfg.engine == "core" and any(s.kind == "dgen" for s in todo):
        dgen(0, "abrupt-small", 1.0)  # compile or load the kernel once, before the workers
    widths = {batch_width(len(t)) for t in tasks if len(t) > 1}
    if widths:
        from ..sim.batch import run_lanes

        for w in sorted(widths):  # and the batch kernel of every width the tasks use
            run_lanes([(FaultSchedule(), 1.0, 0)] * w)
    stop = threading.Event()
    drainer = None
    if queue is not None:
        def drain() -> None:
            import queue as _q

            while not stop.is_set():
                try:
                    item = queue.get(timeout=0.2)
                except (_q.Empty, OSError, EOFError, ValueError):
                    continue
                prog.update(*item)

        drainer = threading.Thread(target=drain, daemon=True)
        drainer.start()
    ex = ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_init_pool_worker,
                             initargs=(queue, os.getpid()))
    try:
        futs = {ex.submit(_pool_task, task, cfg): task for task in tasks}
        pending = set(futs)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                for spec, res in zip(futs[fut], fut.result()):
                    commit(spec, res)
    except BaseException:
        for p in list((getattr(ex, "_processes", None) or {}).values()):
            p.terminate()  # our own workers (interrupt or a failed run): stop them now
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        ex.shutdown(wait=True)
        stop.set()
        if drainer is not None:
            drainer.join(timeout=1.0)


#: Time limits of a Dask scheduler [s] (docs/validation.md): the TCP connection, its Dask
#: handshake, the client's connection and the first request (the worker list); a run with
#: no worker for NO_WORKER_S is given up (the runs committed so far stay: it resumes).
CONNECT_TIMEOUT_S = 5.0
HANDSHAKE_TIMEOUT_S = 5.0
CLIENT_TIMEOUT_S = 10.0
NO_WORKER_S = 60.0
#: Largest first message accepted from a scheduler [bytes] (Dask's handshake is ~200 bytes).
_HANDSHAKE_MAX = 1 << 16


def _recv_exact(sock, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise EOFError(len(buf))
        buf += chunk
    return buf


def check_scheduler_address(address: str, timeout: float | None = None) -> None:
    """Parse ``--scheduler`` (:func:`dablib_fmi.parsers.parse_scheduler`) and check, before any
    file of the data set is written, that a Dask scheduler answers there: the TCP connection
    (:data:`CONNECT_TIMEOUT_S`) and the scheduler's handshake, which a Dask listener sends first
    (:data:`HANDSHAKE_TIMEOUT_S`; at most 64 KiB, decoded by ``distributed.protocol``).  An HTTP
    server, a silent listener or random bytes are refused in bounded time (ValueError)."""
    import socket
    import struct
    import time

    text, host, port = parse_scheduler(address)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ValueError("--scheduler needs Dask distributed (pip install 'dask[distributed]')"
                         ) from None
    try:
        sock = socket.create_connection((host, port), timeout=timeout or CONNECT_TIMEOUT_S)
    except OSError as exc:
        raise ValueError(f"--scheduler: cannot connect to the Dask scheduler at {address}: "
                         f"{exc.strerror or exc}") from None
    if not text.lower().startswith("tcp://"):
        sock.close()  # tls/ws/ucx: the handshake is inside another protocol; Client decides
        return
    wait = timeout or HANDSHAKE_TIMEOUT_S
    not_dask = f"--scheduler: {address} is not a Dask scheduler"
    try:
        deadline = time.monotonic() + wait
        sock.settimeout(wait)
        (n,) = struct.unpack("<Q", _recv_exact(sock, 8))
        if not 8 <= n <= _HANDSHAKE_MAX:
            raise ValueError(f"{not_dask} (its first message announces {n} bytes, a Dask "
                             "handshake has a few hundred)")
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        payload = _recv_exact(sock, n)
        try:
            from distributed.protocol import loads
            from distributed.protocol.utils import unpack_frames

            info = loads(unpack_frames(payload))
        except Exception:  # noqa: BLE001 - whatever it is, it is not a Dask handshake
            info = None
        if not (isinstance(info, dict) and "pickle-protocol" in info):
            raise ValueError(f"{not_dask} (its first message is not a Dask handshake)")
    except TimeoutError:
        raise ValueError(f"{not_dask}: it sent no Dask handshake within {wait:g} s (an HTTP "
                         "server or another service?)") from None
    except EOFError:
        raise ValueError(f"{not_dask}: it closed the connection without a Dask handshake"
                         ) from None
    except OSError as exc:
        raise ValueError(f"{not_dask}: {exc.strerror or exc}") from None
    finally:
        sock.close()


def _lost(address: str, exc: BaseException) -> ConnectionError:
    """The error of a scheduler lost mid-run (an OSError: the CLI exits with code 2)."""
    why = " ".join(str(exc).split()) or "futures cancelled"  # one line
    return ConnectionError(
        f"lost the Dask scheduler at {address} during the run ({type(exc).__name__}: "
        f"{why}); the runs finished so far are committed in the data "
        "set's manifest.json: start the scheduler again (or drop --scheduler) and run the "
        "same command to resume")


_RESUME = ("the runs finished so far are committed in the data set's manifest.json; run the "
           "same command to resume")


def _quiet_logs():
    names = ("distributed.client", "distributed.comm", "distributed.core")
    return [(lg, lg.level) for lg in map(logging.getLogger, names)]


def connect_dask(address: str):
    """A ``distributed.Client`` of the scheduler at ``address`` whose workers all run this
    dablib-fmi and model digest; ValueError (nothing written yet) if it cannot connect within
    :data:`CLIENT_TIMEOUT_S`, has no workers, or a worker differs."""
    from distributed import Client

    quiet = _quiet_logs()
    for lg, _ in quiet:
        lg.setLevel(logging.CRITICAL)
    try:
        client = Client(address, timeout=f"{CLIENT_TIMEOUT_S:g}s", set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, a protocol error
        raise ValueError(f"--scheduler: cannot connect to the Dask scheduler at {address}: "
                         f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}") from None
    finally:
        for lg, level in quiet:
            lg.setLevel(level)
    try:
        try:
            info = client.run(worker_info, callback_timeout=CLIENT_TIMEOUT_S)
        except Exception as exc:  # noqa: BLE001 - a timeout, a worker that cannot import us
            raise ValueError(f"--scheduler: the Dask workers at {address} did not answer "
                             f"within {CLIENT_TIMEOUT_S:g} s ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())[:200]})") from None
        if not info:
            raise ValueError(f"--scheduler: the Dask scheduler at {address} has no workers; "
                             f"start some with 'dask worker {address}'")
        mine = (__version__, model_digest())
        bad = {w: i for w, i in info.items() if (i["version"], i["digest"]) != mine}
        if bad:
            w, i = next(iter(bad.items()))
            raise ValueError(
                f"--scheduler: Dask worker {w} on {i['host']} has dablib-fmi {i['version']} "
                f"(model {i['digest']}), this process {mine[0]} (model {mine[1]}); install the "
                "same dablib-fmi on every worker")
    except BaseException:
        client.close()
        raise
    return client


def _what(task: list[RunSpec]) -> str:
    """A task's run id, or its batch's run ids (for messages)."""
    if len(task) == 1:
        return task[0].run_id
    return "the batch of runs " + ", ".join(s.run_id for s in task)


def run_dask(todo: list[RunSpec], cfg: GenConfig, address: str, commit, prog,
             client=None, lanes: int = 1) -> None:
    """Run ``todo`` on the Dask cluster (``client`` from :func:`connect_dask`, closed here),
    as the tasks of :func:`plan_tasks` (``lanes`` runs per batch at most).

    A worker that dies mid-task (KilledWorker), a run that fails on a worker, or
    :data:`NO_WORKER_S` without any worker end the generation with one line (ValueError or
    ConnectionError); what was committed stays and resumes."""
    import time
    import uuid
    from concurrent.futures import CancelledError

    from distributed import KilledWorker, as_completed
    from distributed.comm.core import CommClosedError

    if client is None:
        client = connect_dask(address)
    # a lost scheduler is reported once, by _lost; the client's reconnect tracebacks are not
    quiet = _quiet_logs()
    for lg, _ in quiet:
        lg.setLevel(logging.CRITICAL)
    try:
        topic = None
        if prog.enabled:
            topic = f"dablib-fmi-progress-{uuid.uuid4().hex}"
            client.subscribe_topic(topic, lambda event: prog.update(*event[1]))
        token = uuid.uuid4().hex[:8]
        futs = {}
        workers = 1
        if lanes > 1:
            with contextlib.suppress(Exception):  # the polling below reports a lost cluster
                workers = sum(client.nthreads(callback_timeout=CLIENT_TIMEOUT_S).values()) or 1
        for task in plan_tasks(todo, cfg, workers, lanes):
            fut = client.submit(_dask_task, task, cfg, topic, key=f"dablib-fmi-"
                                f"{task[0].run_id}{'+' if len(task) > 1 else ''}-{token}",
                                pure=False, priority=int(sum(s.t_stop for s in task)),
                                retries=0)
            futs[fut.key] = (fut, task)
        ready = as_completed([f for f, _ in futs.values()], loop=client.loop)
        no_worker_since = None
        last_check = time.monotonic()
        try:
            while not ready.is_empty():
                finished = ready.next_batch(block=False) if ready.has_ready() else []
                if not finished:
                    time.sleep(0.1)
                    if time.monotonic() - last_check >= 2.0:  # every 2 s: any worker left?
                        last_check = time.monotonic()
                        no_worker_since = _check_workers(client, address, no_worker_since)
                    continue
                for fut in finished:
                    task = futs[fut.key][1]
                    try:
                        res = fut.result()
                    except (CancelledError, CommClosedError, TimeoutError) as exc:
                        raise _lost(address, exc) from None
                    except KilledWorker as exc:
                        raise ConnectionError(
                            f"a Dask worker died while running {_what(task)} (KilledWorker: "
                            f"{' '.join(str(exc).split())[:200]}); {_RESUME}") from None
                    except (ValueError, OSError):
                        raise
                    except Exception as exc:  # noqa: BLE001 - a failure on the worker
                        raise ConnectionError(
                            f"{'run ' * (len(task) == 1)}{_what(task)} failed on a Dask "
                            f"worker ({type(exc).__name__}:"
                            f" {' '.join(str(exc).split())[:200]}); {_RESUME}") from None
                    for spec, r in zip(task, res):
                        commit(spec, r)
        except BaseException as exc:
            if not isinstance(exc, ConnectionError) or "KilledWorker" in str(exc):
                with contextlib.suppress(Exception):
                    client.cancel([f for f, _ in futs.values()])
            raise
        if topic:
            client.unsubscribe_topic(topic)
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=CLIENT_TIMEOUT_S)
        for lg, level in quiet:
            lg.setLevel(level)



def _check_workers(client, address: str, since: float | None) -> float | None:
    """None while the cluster has workers; the time they went missing otherwise (ValueError
    after :data:`NO_WORKER_S` without any)."""
    import time

    try:
        n = len(client.nthreads(callback_timeout=CLIENT_TIMEOUT_S))
    except Exception:  # noqa: BLE001 - the scheduler itself is gone: the futures say so
        return since
    if n:
        return None
    now = time.monotonic()
    if since is None:
        return now
    if now - since >= NO_WORKER_S:
        raise ConnectionError(f"the Dask scheduler at {address} has had no workers for "
                              f"{NO_WORKER_S:g} s; {_RESUME}")
    return since
