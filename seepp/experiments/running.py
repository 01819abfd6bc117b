"""Running DVC from `seepp repro`: in a process group of its own that stops together, and with dvc.lock
kept whole.

DVC rewrites dvc.lock in place (it truncates the file, then writes it), so a run killed at that
moment leaves it empty and every later `dvc repro` stops at DVC's validation error. `seepp repro`
keeps a copy of the last whole lock it saw and puts it back when it finds the lock torn, before it
runs DVC and after; the stages that finished in the killed run since then simply run again.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from collections.abc import Callable
from pathlib import Path

import yaml

from seepp.core.workers import die_with_parent

LOCK = Path("dvc.lock")
LOCK_COPY = Path(".dvc/tmp/dvc.lock.whole")  # DVC's own scratch folder, ignored by git


def lock_is_whole(path: Path = LOCK) -> bool:
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and isinstance(data.get("stages"), dict)


def mend_lock(say: Callable[[str], None]) -> None:
    """A torn dvc.lock replaced by the last whole copy; a whole one copied for next time."""
    if LOCK.exists() and not lock_is_whole(LOCK) and LOCK_COPY.is_file():
        shutil.copyfile(LOCK_COPY, LOCK)
        say(f"note: {LOCK} was torn by a killed run (DVC writes it in place); put back the last whole one "
            f"({LOCK_COPY}): the stages finished since then run again")
    if lock_is_whole(LOCK):
        LOCK_COPY.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(LOCK, LOCK_COPY)


def run_stopping_together(command: list[str], env: dict, say: Callable[[str], None]) -> int:
    """Run DVC in a process group of its own, its stages with it; a SIGTERM, SIGINT or SIGHUP to this
    process is passed to that whole group, so the running stage stops too. Killed outright (SIGKILL), this
    process takes DVC with it (DVC's parent-death signal), and DVC its stage (seepp.core.errors.run_stage).
    The exit code of DVC."""
    mend_lock(say)
    process = subprocess.Popen(command, env=env, start_new_session=True,
                               preexec_fn=lambda: die_with_parent(signal.SIGTERM))

    def forward(signum, _frame):
        try:
            os.killpg(process.pid, signum)
        except ProcessLookupError:
            pass

    previous = {s: signal.signal(s, forward) for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)}
    try:
        return process.wait()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        mend_lock(say)
