"""Where the report finds runs besides the workspace: DVC's experiment refs (read with git)."""

from __future__ import annotations

import subprocess
from pathlib import Path


def git(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=root, capture_output=True)


def experiment_refs(root: Path) -> dict[str, str]:
    """Experiment name -> its ref (refs/exps/ab/cdef.../NAME), leaving out DVC's queue internals."""
    refs = git(root, "for-each-ref", "--format=%(refname)", "refs/exps").stdout.decode().split()
    named = {}
    for ref in sorted(refs):
        parts = ref.split("/")
        if len(parts) == 5 and len(parts[2]) == 2:
            named[parts[-1]] = ref
    return named
