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
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, wait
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


# The stop signals a stage turns into exceptions (SIGTERM's SystemExit, Ctrl-C's KeyboardInterrupt)
_STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)
_POLL_SECONDS = 0.1  # how long a held stop signal may wait to be delivered


def _signals_held(call: Callable):
    """call(), with SIGTERM and SIGINT held back and delivered once it returns or raises.

    A Python signal handler runs at whatever bytecode the main thread is on. Raised inside
    concurrent.futures' lock code (a future's condition lock taken, its `with` not yet entered), a
    SystemExit left that lock held: the pool's manager thread blocked on it, and the interpreter's exit
    waited on that thread forever (docs/faults.md). Held, the exception is raised here instead, in code
    that holds no lock. Outside the main thread no Python handler can run, so nothing is held."""
    if threading.current_thread() is not threading.main_thread():
        return call()
    held = []
    previous = {signum: signal.getsignal(signum) for signum in _STOP_SIGNALS}
    holdable = [signum for signum, handler in previous.items() if handler not in (None, signal.SIG_IGN)]
    for signum in holdable:
        signal.signal(signum, lambda signum, frame: held.append(signum))
    try:
        return call()
    finally:
        for signum in holdable:
            signal.signal(signum, previous[signum])
        for signum in dict.fromkeys(held):
            signal.raise_signal(signum)  # the handler this process had: SystemExit, KeyboardInterrupt, death


@contextmanager
def worker_pool(workers: int, context, initializer: Callable[[], None]) -> Iterator[ProcessPoolExecutor]:
    """A process pool whose workers are killed, not waited for, when the block is left by an exception (a
    SIGTERM's SystemExit, a failed item): ProcessPoolExecutor's own exit would first run every item still
    queued, so a stopped stage would run on for minutes. Use it through pool_map, which holds the stop
    signals while the pool's own code runs."""
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=initializer)
    try:
        yield pool
    except BaseException:
        processes = list(pool._processes.values())  # no public kill before Python 3.14's kill_workers()
        _signals_held(lambda: pool.shutdown(wait=False, cancel_futures=True))
        for process in processes:
            process.kill()
            process.join()
        raise
    _signals_held(pool.shutdown)


def pool_map(pool: ProcessPoolExecutor, function: Callable, argument_lists: list[tuple],
             done: Callable[[int], None] = lambda i: None) -> list:
    """[function(*arguments) for arguments in argument_lists] on the pool, in order; done(i) once the i-th
    result is in. The stop signals are held inside the pool's code and delivered between short waits, so a
    stopped stage stops within a tenth of a second and never inside a lock."""
    futures = _signals_held(lambda: [pool.submit(function, *arguments) for arguments in argument_lists])
    results = []
    for i, future in enumerate(futures):
        while not _signals_held(lambda: wait([future], timeout=_POLL_SECONDS).done):
            pass
        results.append(_signals_held(future.result))
        _signals_held(lambda: done(i))  # a progress bar's locks, too
    return results


_task: Callable | None = None  # the forked workers' task: inherited, so it need not be picklable


def _start_worker() -> None:
    die_with_parent()
    # forked while pool_map held the stop signals: a worker gets a fresh interpreter's handlers, as a spawned one has
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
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
            return pool_map(pool, _run, [(i,) for i in range(n)], lambda i: advance())
    finally:
        _task = None
