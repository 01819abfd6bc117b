"""Writing files so that a crash never leaves a half-written one looking valid."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside `path` to write to; it replaces `path` only when the block ends
    without an error. The name is unique to each call, so parallel writers of one file (two
    ablation jobs filling one cache) never tear each other's file: the last one wins whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    os.close(handle)
    tmp = Path(name)
    try:
        yield tmp
        tmp.chmod(0o644)  # mkstemp's 0600 would make a shared cache unreadable to others
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def file_lock(path: Path, busy: str | None = None) -> Iterator[None]:
    """An exclusive lock on `path` (created) for the block: waits for it, or, given `busy`, fails
    at once with that message if another process holds it. The kernel drops the lock when its
    holder dies, so a killed writer never leaves it held."""
    from seepp.core.errors import SeeppError

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | (fcntl.LOCK_NB if busy else 0))
        except BlockingIOError:
            raise SeeppError(busy) from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def write_json(path: Path, value) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(value, indent=2) + "\n")


def about_path(path: Path | str) -> Path:
    """A metric file's sidecar: `metrics/video.json` -> `metrics/video.about.json`."""
    path = Path(path)
    return path.with_name(path.name.removesuffix(".json") + ".about.json")


def split_metrics(tree) -> tuple[object, object]:
    """(numbers, about) of a metrics tree: the numbers (bools and nulls too; "n/a" becomes null)
    where DVC shows them, and the words beside them (how each was computed, which model, a
    hash) where the tables and the README read them. A list holding any text goes to `about`."""
    if isinstance(tree, dict):
        numbers, about = {}, {}
        for key, value in tree.items():
            n, a = split_metrics(value)
            if n is not _NONE:
                numbers[key] = n
            if a is not _NONE:
                about[key] = a
        return numbers if numbers or not about else _NONE, about if about else _NONE
    if tree == "n/a":
        return None, _NONE
    if isinstance(tree, str) or (isinstance(tree, list) and _has_text(tree)):
        return _NONE, tree
    if isinstance(tree, list):
        return [split_metrics(item)[0] for item in tree], _NONE
    return tree, _NONE


_NONE = object()  # "nothing on this side", distinct from a null number


def _has_text(tree) -> bool:
    if isinstance(tree, dict):
        return any(_has_text(v) for v in tree.values())
    if isinstance(tree, list):
        return any(_has_text(v) for v in tree)
    return isinstance(tree, str) and tree != "n/a"


def merge_metrics(numbers, about):
    """The inverse of split_metrics (but for "n/a", which stays null): one tree for readers."""
    if isinstance(numbers, dict) and isinstance(about, dict):
        return {**numbers, **{k: merge_metrics(numbers.get(k), v) if k in numbers else v for k, v in about.items()}}
    return numbers if about is None else about


def write_metrics(path: Path, metrics: dict, first: tuple[str, ...] = ()) -> None:
    """`metrics` as DVC reads them, numbers only, the `first` keys (the headline) at the top,
    and their sidecar (about_path) with everything else."""
    ordered = {k: metrics[k] for k in first if k in metrics} | metrics
    numbers, about = split_metrics(ordered)
    write_json(path, {} if numbers is _NONE else numbers)
    write_json(about_path(path), {} if about is _NONE else about)


def read_metrics(path: Path) -> dict:
    """A metric file merged with its sidecar (absent: the file alone, as files written before it)."""
    sidecar = about_path(path)
    about = json.loads(sidecar.read_text()) if sidecar.is_file() else None
    return merge_metrics(json.loads(Path(path).read_text()), about)


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
