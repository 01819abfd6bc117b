"""Work spread over worker processes: how many, and a map over forked ones.

Inference over test videos (the evaluate and spell stages) is many small tensor operations
with Python between them: a second thread speeds one process up by about a quarter, a second
process on the other core by nearly double. So those stages run one process per core, each on
one thread. Training is different (a second thread gives 1.7x) and stays one process.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

from seepp.core.errors import SeeppError


def default_workers() -> int:
    """$SEEPP_WORKERS, else one per CPU core this process may use."""
    value = os.environ.get("SEEPP_WORKERS")
    if not value:
        return len(os.sched_getaffinity(0))
    if not value.isdigit() or int(value) < 1:
        raise SeeppError(f"SEEPP_WORKERS must be a whole number of processes, at least 1, got {value!r}")
    return int(value)


def die_with_parent(signum: int = signal.SIGKILL) -> None:
    """A worker's first act (Linux): the kernel sends it `signum` when its parent dies, so a SIGKILLed
    stage leaves no orphans behind."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signum)  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: workers exit when they find the pool's pipe closed
        pass


@contextmanager
def worker_pool(workers: int, context, initializer: Callable[[], None]) -> Iterator[ProcessPoolExecutor]:
    """A process pool whose workers are killed, not waited for, when the block is left by an exception (a
    SIGTERM's SystemExit, a failed item): ProcessPoolExecutor's own exit would first run every item still
    queued, so a stopped stage would run on for minutes."""
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=initializer)
    try:
        yield pool
    except BaseException:
        processes = list(pool._processes.values())  # no public kill before Python 3.14's kill_workers()
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.kill()
            process.join()
        raise
    pool.shutdown()


_task: Callable | None = None  # the forked workers' task: inherited, so it need not be picklable


def _start_worker() -> None:
    die_with_parent()
    torch = sys.modules.get("torch")  # forked after the models were loaded: torch is there if they use it
    if torch is not None:
        torch.set_num_threads(1)


def _run(i: int):
    return _task(i)


def map_forked(task: Callable[[int], object], n: int, workers: int, advance=lambda n=1: None) -> list:
    """[task(i) for i in range(n)], on `workers` processes forked from this one (one thread each).

    Forked, not spawned: the task may close over models already loaded here (and a test's fakes),
    which a worker inherits instead of loading them again. The items are handed out one at a time,
    so a slow one holds up no other. One worker (or one item): here, in this process, as it is."""
    if workers <= 1 or n <= 1:
        results = []
        for i in range(n):
            results.append(task(i))
            advance()
        return results
    global _task
    _task = task
    try:
        context = multiprocessing.get_context("fork")
        with worker_pool(min(workers, n), context, _start_worker) as pool:
            futures = [pool.submit(_run, i) for i in range(n)]
            results = []
            for future in futures:
                results.append(future.result())
                advance()
            return results
    finally:
        _task = None
