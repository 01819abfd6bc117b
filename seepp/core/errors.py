"""The one error type a user sees: its message is the whole story, in one line."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager


class SeeppError(Exception):
    """Bad input or a broken artifact; entry points print the message and exit 2."""


@contextmanager
def sigterm_raises_exit() -> Iterator[None]:
    """For the block (in the main thread), SIGTERM raises SystemExit(143), so `except`/`finally` clean up on the
    way out: an MLflow run ends FAILED, a render's temp folders go. A stage gets SIGTERM when DVC dies (a queue's
    kill, a cluster's pre-emption); DVC may then restore it from its run-cache, running none of its code, so
    what a stage leaves behind when it dies by the signal's default action would stay for good."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, _frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_or_exit(main, *args, **kwargs):
    """Run an entry point; a SeeppError becomes one line on stderr and exit code 2."""
    try:
        return main(*args, **kwargs)
    except SeeppError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)


def run_stage(main):
    """A DVC stage's entry point: it dies with the process that runs it (Linux's parent-death signal), so a
    killed `dvc repro` or `seepp repro` leaves no stage running on; then `run_or_exit`."""
    from seepp.core.workers import die_with_parent  # not at the top: it imports this module

    die_with_parent(signal.SIGTERM)  # SIGTERM: the stage's MLflow run ends FAILED, as after any kill
    return run_or_exit(main)
