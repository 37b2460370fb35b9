"""Work in chunks: in this process, in worker processes, or on Ray actors.

A job is a picklable factory ``make_worker(*args)`` returning an object with
``make_many(chunk) -> list`` (and, optionally, ``close()``); each process or actor makes its
worker once (its own GL context, its own copy of the scene) and is then handed chunks of
items. Results come back as they are made. Processes are started with spawn (a forked GL
driver is not safe) through ``concurrent.futures``; clusters go through Ray. Used by data
sets and captures alike.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

from .errors import ClusterError, ParamError, WorkerError

#: Most items a worker is handed at once: enough to write one while the next renders,
#: few enough that the progress bar moves and the workers finish together.
CHUNK_ITEMS = 8

_worker = None


def share_cores(workers: int) -> None:
    """Give this process's llvmpipe its share of the cores (it starts a thread a core): N
    processes of N threads each on N cores only take turns. No effect on a real GPU."""
    os.environ.setdefault("LP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // workers)))


def _init(make_worker, args, workers: int) -> None:
    """Start-up of a worker process: its own worker (and, on first use, its GL context)."""
    global _worker
    # Ctrl-C reaches every process of the terminal's group: the parent alone decides, and
    # ends the workers itself (a worker would otherwise break off an item mid-way)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    share_cores(workers)
    _worker = make_worker(*args)


def _make(chunk: list) -> list:
    return _worker.make_many(chunk)


def chunks(todo: list, workers: int) -> list:
    """``todo`` cut into chunks of at most CHUNK_ITEMS, about four per worker."""
    size = max(1, min(CHUNK_ITEMS, len(todo) // (4 * workers)))
    return [todo[i:i + size] for i in range(0, len(todo), size)]


def end_workers(pool) -> None:
    """End a process pool's workers at once (SIGTERM) instead of letting them finish the
    chunks they were handed. (``pool._processes``: Python 3.14 has
    ProcessPoolExecutor.terminate_workers for this.)"""
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            process.terminate()
        except (OSError, ValueError, AttributeError):  # gone already, or never started
            pass


def join_ray(address) -> bool:
    """Start a local Ray (``address`` None) or join a cluster ('auto', 'ray://host:port');
    True if this call did (and so must shut it down), False if Ray was running already.
    Raises MissingExtra without Ray, ClusterError when the cluster cannot be reached."""
    from .extras import require

    ray = require("ray")
    if ray.is_initialized():
        return False
    import logging

    where = "a local Ray" if address is None else f"the Ray cluster at {address}"
    try:
        # the package travels with the tasks when the cluster does not have it installed
        ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR,
                 runtime_env=None if address is None else {"py_modules": [str(Path(__file__).parent)]})
    except (ConnectionError, ValueError, RuntimeError, TimeoutError, OSError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ClusterError(f"cannot start or join {where}: {first}") from e
    return True


def _ray_actor():
    import ray

    @ray.remote
    class Actor:
        """One Ray worker process: a worker of its own, so one GL context per process."""

        def __init__(self, make_worker, args, workers):
            share_cores(workers)
            self.worker = make_worker(*args)

        def make(self, chunk):
            return self.worker.make_many(chunk)

    return Actor


def execute(make_worker, args: tuple, todo: list, workers: int = 1, use_ray: bool = False, what: str = "item"):
    """Yield each item's result as it is made: ``make_worker(*args).make_many(chunk)`` over
    chunks of ``todo``, here (one worker), in ``workers`` processes, or on as many Ray
    actors (``use_ray``: Ray must be running, ``join_ray``). A dead worker process is a
    WorkerError naming how many of the ``what``s were made."""
    if not todo:
        return
    if workers < 1:
        raise ParamError(f"--workers must be at least 1, not {workers}")
    if use_ray:
        from ray.util import ActorPool

        actor = _ray_actor()
        pool = ActorPool([actor.remote(make_worker, args, workers) for _ in range(min(workers, len(todo)))])
        for results in pool.map_unordered(lambda a, c: a.make.remote(c), chunks(todo, workers)):
            yield from results
        return
    if workers == 1:
        worker = make_worker(*args)
        try:
            for chunk in chunks(todo, 1):
                yield from worker.make_many(chunk)
        finally:
            getattr(worker, "close", lambda: None)()
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=multiprocessing.get_context("spawn"),
                               initializer=_init, initargs=(make_worker, args, workers))
    made = 0
    try:
        for f in as_completed([pool.submit(_make, c) for c in chunks(todo, workers)]):
            for result in f.result():
                made += 1
                yield result
    except BrokenProcessPool as e:
        raise WorkerError(f"a worker process died (killed, or out of memory) after {made} of {len(todo)} "
                          f"{what}s") from e
    except BaseException:  # Ctrl-C, SIGTERM, or this generator closed: stop now, not after the chunks
        end_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
