"""A profile's own workspace, so a non-default profile never writes over the default run's results.

`seepp repro --profile ci` and `seepp ablate --profile ci` run in outputs/profiles/ci/ (git-ignored
here): a copy of this clone's working tree (its tracked files and the untracked ones git does not
ignore) with a git repository and a DVC cache of its own. Each run first brings the copy up to date
with the clone and commits it there; the copy keeps its own results (dvc.lock, the stages' outputs,
data/ and models/), so DVC re-runs only the stages whose code or params changed since its last run.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from seepp.core.errors import SeeppError
from seepp.experiments.deps import OUTPUT_KINDS, output_paths, pipeline_stages

PROFILE_WORKSPACES = Path("outputs/profiles")


def profile_workspace(profile: str) -> Path:
    return PROFILE_WORKSPACES / profile


def git_output(root: Path, *args: str, env: dict | None = None, stdin: bytes | None = None) -> str:
    """git's output without its last newline; a failure is one line naming the command and git's last word."""
    done = subprocess.run(["git", *args], cwd=root, capture_output=True, input=stdin, env={**os.environ, **(env or {})})
    if done.returncode:
        raise SeeppError(f"git {args[0]} in {root}: {(done.stderr.decode().strip().splitlines() or ['failed'])[-1]}")
    return done.stdout.decode().rstrip("\n")


def working_tree_files(root: Path) -> list[str]:
    """The files a clone of `root` would have plus the ones not yet committed: tracked and untracked, not
    ignored, present on disk."""
    listed = git_output(root, "ls-files", "-z", "--cached", "--others", "--exclude-standard").split("\0")
    return [name for name in dict.fromkeys(listed) if name and (root / name).is_file()]


def run_results(root: Path) -> list[str]:
    """What a run writes that git tracks: dvc.lock and every stage's outputs (metrics, reports)."""
    return ["dvc.lock", *(path for stage in pipeline_stages(root).values()
                          for path in output_paths(stage, OUTPUT_KINDS))]


def _is_result(name: str, results: list[str]) -> bool:
    return any(name == result or name.startswith(result.rstrip("/") + "/") for result in results)


def sync_workspace(source: Path, target: Path) -> Path:
    """`target` made a copy of `source`'s working tree and committed there; the results of target's own
    last run are kept (source's results are the default run's, never copied). -> target."""
    source, target = Path(source).resolve(), Path(target).resolve()
    if target.is_relative_to(source) and not target.is_relative_to(source / PROFILE_WORKSPACES.parent):
        raise SeeppError(f"a profile's workspace is a folder of its own, under {PROFILE_WORKSPACES.parent}/ (which "
                         f"git ignores) or outside the clone, not {target}")
    if target.exists() and any(target.iterdir()) and not (target / ".git").is_dir():
        raise SeeppError(f"{target} holds files but no workspace (no .git): choose another folder")
    target.mkdir(parents=True, exist_ok=True)
    if not (target / ".git").is_dir():
        git_output(target, "init", "-q")
    results = run_results(source)
    wanted = [name for name in working_tree_files(source) if not _is_result(name, results)]
    for name in git_output(target, "ls-files", "-z").split("\0"):  # gone from the clone: gone here
        if name and name not in wanted and not _is_result(name, results):
            (target / name).unlink(missing_ok=True)
    for name in wanted:
        (target / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source / name, target / name)
    git_output(target, "add", "-A")
    if git_output(target, "status", "--porcelain"):
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=source, capture_output=True, text=True)
        git_output(target, "-c", "user.name=seepp", "-c", "user.email=seepp@localhost", "commit", "-qm",
             f"seepp: the working tree of {source} (at {head.stdout.strip() or 'no commit'})")
    return target
