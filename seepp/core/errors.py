"""The one error type a user sees: its message is the whole story, in one line."""

from __future__ import annotations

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
