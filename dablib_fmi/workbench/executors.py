"""Executors of a data set: a local process pool or a Dask distributed cluster.

Each worker runs :func:`dablib_fmi.workbench.runs.execute` and returns the encoded files;
the coordinating process (:func:`dablib_fmi.workbench.manifest.generate`) writes them.
"""

from __future__ import annotations

import re
import threading

from dablib_fmi.digest import model_digest
from dablib_fmi.sim.blocks import dgen
from dablib_fmi.version import __version__
from dablib_fmi.workbench.plans import GenConfig, RunSpec
from dablib_fmi.workbench.runs import execute, worker_info

__all__ = ["run_pool", "run_dask", "check_scheduler_address"]

_QUEUE = None  # progress queue of a pool worker (set by _init_pool_worker)


def _init_pool_worker(queue) -> None:
    global _QUEUE
    _QUEUE = queue


def _pool_task(spec: RunSpec, cfg: GenConfig) -> dict:
    sink = _QUEUE.put if _QUEUE is not None else None
    return execute(spec, cfg, sink)


def _dask_task(spec: RunSpec, cfg: GenConfig, topic: str | None) -> dict:
    sink = None
    if topic:
        from distributed import get_worker

        worker = get_worker()

        def sink(item):
            worker.log_event(topic, item)

    return execute(spec, cfg, sink)



def run_pool(todo: list[RunSpec], cfg: GenConfig, n: int, commit, prog) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue() if prog.enabled else None
    if cfg.engine == "core" and any(s.kind == "dgen" for s in todo):
        dgen(0, "abrupt-small", 1.0)  # compile or load the kernel once, before the workers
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
                             initargs=(queue,))
    try:
        futs = {ex.submit(_pool_task, spec, cfg): spec for spec in todo}
        pending = set(futs)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                commit(futs[fut], fut.result())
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


def check_scheduler_address(address: str) -> None:
    if not re.match(r"^(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+$", address or ""):
        raise ValueError(f"--scheduler must be a Dask scheduler address such as "
                         f"tcp://HOST:8786, got {address!r}")
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ValueError("--scheduler needs Dask distributed (pip install 'dask[distributed]')"
                         ) from None


def run_dask(todo: list[RunSpec], cfg: GenConfig, address: str, commit, prog) -> None:
    import uuid

    from distributed import Client, as_completed

    try:
        client = Client(address, timeout="15s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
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
        for spec in todo:
            fut = client.submit(_dask_task, spec, cfg, topic, key=f"dablib-fmi-{spec.run_id}-"
                                f"{token}", pure=False, priority=int(spec.t_stop), retries=0)
            futs[fut.key] = (fut, spec)
        try:
            for fut in as_completed([f for f, _ in futs.values()], loop=client.loop):
                commit(futs[fut.key][1], fut.result())
        except BaseException:
            client.cancel([f for f, _ in futs.values()])
            raise
        if topic:
            client.unsubscribe_topic(topic)
    finally:
        client.close()

