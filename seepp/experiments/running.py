"""Running DVC from `seepp repro`: in a process group of its own that stops together, and with dvc.lock
kept whole.

DVC rewrites dvc.lock in place (it truncates the file, then writes it), so a run killed at that
moment leaves it empty and every later `dvc repro` stops at DVC's validation error. `seepp repro`
keeps a copy of the last whole lock it saw and puts it back when it finds the lock torn, before it
runs DVC and after; the stages that finished in the killed run since then simply run again.

DVC also records in .dvc/tmp/rwlock which process holds each path, and refuses to start while that
process exists. A killed DVC whose exit nobody has collected yet (a zombie: reparented to a container's
init that reaps late or never) still exists to DVC, so `seepp repro` drops the entries of processes that
are gone or are zombies before it runs DVC; a live DVC's entries are left alone.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
from collections.abc import Callable
from pathlib import Path

import psutil
import yaml

from seepp.core.workers import die_with_parent

LOCK = Path("dvc.lock")
LOCK_COPY = Path(".dvc/tmp/dvc.lock.whole")  # DVC's own scratch folder, ignored by git
RWLOCK = Path(".dvc/tmp/rwlock")  # DVC's record of which process reads or writes which path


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


def _running(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False
    except psutil.Error:  # another user's: it exists
        return True


def release_dead_locks(say: Callable[[str], None]) -> None:
    """.dvc/tmp/rwlock without the entries of processes that are gone or zombies."""
    try:
        held = json.loads(RWLOCK.read_text())
        entries = [("write", path, info) for path, info in held.get("write", {}).items()] + \
                  [("read", path, info) for path, infos in held.get("read", {}).items() for info in infos]
        dead = [entry for entry in entries if not _running(int(entry[2]["pid"]))]
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return  # none, or not DVC's format: DVC says what is wrong with it
    if not dead:
        return
    kept = {"write": {}, "read": {}}
    for mode, path, info in entries:
        if (mode, path, info) not in dead:
            if mode == "write":
                kept["write"][path] = info
            else:
                kept["read"].setdefault(path, []).append(info)
    scratch = RWLOCK.with_name(RWLOCK.name + ".mended")
    scratch.write_text(json.dumps(kept))
    scratch.replace(RWLOCK)  # whole or not at all, as DVC reads it
    killed = sorted({f"{info['cmd']} (PID {info['pid']})" for _, _, info in dead})
    say(f"note: {RWLOCK} named paths held by killed runs, released: {', '.join(killed)}")


def run_stopping_together(command: list[str], env: dict, say: Callable[[str], None]) -> int:
    """Run DVC in a process group of its own, its stages with it; a SIGTERM, SIGINT or SIGHUP to this
    process is passed to that whole group, so the running stage stops too. Killed outright (SIGKILL), this
    process takes DVC with it (DVC's parent-death signal), and DVC its stage (seepp.core.errors.run_stage).
    The exit code of DVC."""
    mend_lock(say)
    release_dead_locks(say)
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
