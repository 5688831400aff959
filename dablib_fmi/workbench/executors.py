"""Executors of a data set: a local process pool or a Dask distributed cluster.

Each worker runs :func:`dablib_fmi.workbench.runs.execute` and returns the encoded files;
the coordinating process (:func:`dablib_fmi.workbench.manifest.generate`) writes them.
"""

from __future__ import annotations

import logging
import os
import threading

from ..digest import model_digest
from ..model.faults import FaultSchedule
from ..parsers import parse_scheduler
from ..sim.blocks import dgen
from ..version import __version__
from .plans import GenConfig, RunSpec
from .runs import batchable, execute_batch, worker_info

__all__ = ["run_pool", "run_dask", "check_scheduler_address", "plan_tasks", "batch_lanes"]


def batch_lanes(batch: bool | None = None) -> int:
    """Lanes per task of a data set: :data:`dablib_fmi.sim.batch.DEFAULT_LANES` with ``batch``
    (``--batch``), 1 (every run alone) without; ``None``: batches only if the environment has
    ``DABLIB_FMI_BATCH=1`` (docs/workbench.md "Lane batching")."""
    from ..sim.batch import DEFAULT_LANES

    if batch is None:
        batch = os.environ.get("DABLIB_FMI_BATCH", "") == "1"
    return DEFAULT_LANES if batch else 1


def plan_tasks(todo: list[RunSpec], cfg: GenConfig, workers: int,
               lanes: int | None = None) -> list[list[RunSpec]]:
    """Group the runs into tasks: lockstep batches of up to ``lanes`` runs, or single runs.

    ``lanes`` defaults to :func:`batch_lanes` (1, no batches, unless ``DABLIB_FMI_BATCH=1``).
    Batchable runs (:func:`runs.batchable`) are first dealt to
    ``workers`` bins, longest first into the least loaded bin, so that batching keeps the
    workers as evenly loaded as single runs would; each bin is then cut, longest first, into
    batches.  Tasks are returned longest first.  Which runs share a batch changes no bit of
    any file (every lane equals its scalar run).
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
        tasks += [b[i:i + lanes] for i in range(0, len(b), lanes)]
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
    if any(len(t) > 1 for t in tasks):
        from ..sim.batch import run_lanes

        run_lanes([(FaultSchedule(), 1.0, 0)] * 2)  # and the batch kernel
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


def check_scheduler_address(address: str, timeout: float = 5.0) -> None:
    """Parse ``--scheduler`` (:func:`dablib_fmi.parsers.parse_scheduler`) and check that
    something listens there, before any file of the data set is written."""
    import socket

    _, host, port = parse_scheduler(address)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ValueError("--scheduler needs Dask distributed (pip install 'dask[distributed]')"
                         ) from None
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(f"--scheduler: cannot connect to the Dask scheduler at {address}: "
                         f"{exc.strerror or exc}") from None


def _lost(address: str, exc: BaseException) -> ConnectionError:
    """The error of a scheduler lost mid-run (an OSError: the CLI exits with code 2)."""
    why = " ".join(str(exc).split()) or "futures cancelled"  # one line
    return ConnectionError(
        f"lost the Dask scheduler at {address} during the run ({type(exc).__name__}: "
        f"{why}); the runs finished so far are committed in the data "
        "set's manifest.json: start the scheduler again (or drop --scheduler) and run the "
        "same command to resume")


def run_dask(todo: list[RunSpec], cfg: GenConfig, address: str, commit, prog,
             lanes: int = 1) -> None:
    import uuid
    from concurrent.futures import CancelledError

    from distributed import Client, as_completed
    from distributed.comm.core import CommClosedError

    # a lost scheduler is reported once, by _lost; the client's reconnect tracebacks are not
    quiet = [logging.getLogger(n) for n in ("distributed.client", "distributed.comm",
                                              "distributed.core")]
    levels = [lg.level for lg in quiet]
    for lg in quiet:
        lg.setLevel(logging.CRITICAL)
    try:
        client = Client(address, timeout="15s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        for lg, level in zip(quiet, levels):
            lg.setLevel(level)
        raise ValueError(f"cannot connect to the Dask scheduler at {address}: {exc}") from None
    try:
        info = client.run(worker_info)
        if not info:
            raise ValueError(f"the Dask scheduler at {address} has no workers; start some with "
                             f"'dask worker {address}'")
        mine = (__version__, model_digest())
        bad = {w: i for w, i in info.items() if (i["version"], i["digest"]) != mine}
        if bad:
            w, i = next(iter(bad.items()))
            raise ValueError(
                f"Dask worker {w} on {i['host']} has dablib-fmi {i['version']} (model "
                f"{i['digest']}), this process {mine[0]} (model {mine[1]}); install the same "
                "dablib-fmi on every worker")
        topic = None
        if prog.enabled:
            topic = f"dablib-fmi-progress-{uuid.uuid4().hex}"
            client.subscribe_topic(topic, lambda event: prog.update(*event[1]))
        token = uuid.uuid4().hex[:8]
        futs = {}
        workers = sum(client.nthreads().values()) or len(info)
        for task in plan_tasks(todo, cfg, workers, lanes):
            fut = client.submit(_dask_task, task, cfg, topic, key=f"dablib-fmi-"
                                f"{task[0].run_id}{'+' if len(task) > 1 else ''}-{token}",
                                pure=False, priority=int(sum(s.t_stop for s in task)),
                                retries=0)
            futs[fut.key] = (fut, task)
        try:
            for fut in as_completed([f for f, _ in futs.values()], loop=client.loop):
                try:
                    res = fut.result()
                except (CancelledError, CommClosedError, TimeoutError) as exc:
                    raise _lost(address, exc) from None
                for spec, r in zip(futs[fut.key][1], res):
                    commit(spec, r)
        except BaseException as exc:
            if not isinstance(exc, ConnectionError):  # with the scheduler gone, nothing to do
                client.cancel([f for f, _ in futs.values()])
            raise
        if topic:
            client.unsubscribe_topic(topic)
    finally:
        client.close()
        for lg, level in zip(quiet, levels):
            lg.setLevel(level)

