"""The one error type a user sees: its message is the whole story, in one line."""

from __future__ import annotations

import signal
import sys


class SeeppError(Exception):
    """Bad input or a broken artifact; entry points print the message and exit 2."""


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
