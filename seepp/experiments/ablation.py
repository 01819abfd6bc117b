"""The ablation: every video model on both splits (and, if asked, both modes) as DVC experiments.

`seepp ablate` queues one experiment per combination (`dvc exp run --queue -n NAME -S
model=... -S split=...`), runs the queue, saves each finished experiment's git-tracked
results under reports/runs/NAME/ (the report reads them there, so a fresh clone, which has
no experiment refs, still has every row), then runs the report stage.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from seepp.core.errors import SeeppError
from seepp.core.files import write_json
from seepp.core.paths import RUNS_DIR
from seepp.core.registry import MODELS, MODES, SPLITS
from seepp.core.tracking import tag_experiment_commit
from seepp.experiments.workspaces import git_output, run_results
from seepp.report.headline import HEADLINE_METRICS, headline
from seepp.report.runs import experiment_refs, git

# What a saved run keeps of its experiment's commit: the params and lock that made it, its
# metrics, and its showcase (a folder: every file in it)
RUN_FILES = ("params.yaml", "dvc.lock", "metrics/video.json", "metrics/video.about.json", "metrics/video_keyframes.json",
             "metrics/train.json", "metrics/train.about.json", "metrics/train_loss.json", "metrics/curves/train.json",
             "metrics/planner.json", "metrics/planner.about.json", "metrics/spell.json", "metrics/spell.about.json",
             "metrics/video_per_video.json", "metrics/headline.json", "reports/showcase")


# ecsm_copy's strict zero-shot variants (`seepp ablate --variants`): the param each sets. Not in the registry,
# which every stage imports: a variant is a setting of one model, read by the ablation and the report alone.
VARIANTS = {
    "no_unseen_glyphs": "video.copy.hidden_letters",  # its glyph prior and templates never show data.unseen_letters
    "other_fonts": "video.copy.prior_fonts",  # its glyph prior never in the scene's typeface (value: other)
}


def run_name(model: str, split: str, mode: str, train_seed: int | None = None, variant: str | None = None) -> str:
    return (f"{model}-{split}" + ("" if mode == "keyframe" else f"-{mode}") + ("" if variant is None else f"-{variant}")
            + ("" if train_seed is None else f"-seed{train_seed}"))


def variant_arguments(variant: str | None, unseen_letters: tuple[str, ...]) -> list[str]:
    """The -S arguments of one of VARIANTS (none for the model as it is)."""
    if variant is None:
        return []
    value = f"[{','.join(unseen_letters)}]" if variant == "no_unseen_glyphs" else "other"
    return ["-S", f"{VARIANTS[variant]}={value}"]


def combinations(models: list[str], splits: list[str], modes: list[str], train_seeds: list[int | None] = (None,),
                 variants: list[str | None] = (None,), unseen_letters: tuple[str, ...] = ("F", "J", "Q", "X"),
                 ) -> list[tuple[str, list[str]]]:
    """(experiment name, its -S arguments) per combination, in the order given; a training seed other than
    None (the pipeline's seed) is a run of its own (`-S train_seed=N`, named NAME-seedN), and so is a variant
    of ecsm_copy (NAME-VARIANT)."""
    named = [v for v in variants if v is not None]
    for values, known, what in ((models, MODELS, "model"), (splits, SPLITS, "split"), (modes, MODES, "mode"),
                                (named, VARIANTS, "variant")):
        unknown = [v for v in values if v not in known]
        if unknown or (not values and what != "variant"):
            raise SeeppError(f"unknown {what} {', '.join(unknown) or '(none given)'}; choose from {', '.join(known)}")
    if named and models != ["ecsm_copy"]:
        raise SeeppError(f"--variants are ecsm_copy's: give --models ecsm_copy, got {', '.join(models)}")
    # a dense run renders its dataset along the arm's path (a keyframe workspace stores keyframes alone)
    return [(run_name(model, split, mode, seed, variant),
             ["-S", f"model={model}", "-S", f"split={split}", "-S", f"video.mode={mode}",
              *(["-S", "render.dense=true"] if mode == "dense" else []),
              "-S", f"train_seed={'null' if seed is None else seed}", *variant_arguments(variant, unseen_letters)])
            for model in models for split in splits for mode in modes for variant in variants for seed in train_seeds]


def dvc_environment() -> dict:
    """Stages import the seepp of the checkout they run in (an experiment's temporary copy),
    not whichever clone the shared venv's editable install last pointed at. DVC runs each stage's
    command with `$SHELL -c`: bash replaces itself with the command (dash does not), so the stage is
    DVC's own child and its parent-death signal (seepp.core.errors.run_stage) fires when DVC dies."""
    shell = {"SHELL": "/bin/bash"} if Path("/bin/bash").is_file() else {}
    return {**os.environ, **shell, "PYTHONPATH": os.pathsep.join(filter(None, [".", os.environ.get("PYTHONPATH")]))}


ORIGIN = "saved_from.json"  # which experiment commit, on which baseline commit, a saved run was copied from


def save_run(root: Path, ref: str, out: Path) -> None:
    """Copy the experiment's RUN_FILES at its commit into `out` (replacing what was there), and its origin."""
    listed = git(root, "ls-tree", "-r", "--name-only", ref, "--", *RUN_FILES).stdout.decode().split("\n")
    if "metrics/video.json" not in listed:
        raise SeeppError(f"experiment {ref.rsplit('/', 1)[-1]} has no metrics/video.json: it never evaluated")
    partial = out.with_name(out.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    for path in filter(None, listed):
        target = partial / path
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(git(root, "show", f"{ref}:{path}").stdout)
    commit, baseline = (git(root, "rev-parse", "--verify", "-q", revision).stdout.decode().strip()
                        for revision in (ref, f"{ref}^"))
    write_json(partial / ORIGIN, {"experiment": ref.rsplit("/", 1)[-1], "ref": ref, "commit": commit,
                                  "baseline_commit": baseline or None})
    tag_experiment_commit(ref.rsplit("/", 1)[-1], commit, baseline or None)  # its MLflow runs knew only the baseline
    shutil.rmtree(out, ignore_errors=True)
    partial.replace(out)


def untracked_files(root: Path) -> list[str]:
    """Files git neither tracks nor ignores: a queued experiment is the baseline commit plus the
    changes to tracked files, so it would run without these (a saved, uncommitted run arrives half)."""
    listed = git(root, "ls-files", "--others", "--exclude-standard", "-z").stdout.decode()
    return [path for path in listed.split("\0") if path]


def run_queue(root: Path, runs: list[tuple[str, list[str]]], profile_arguments: list[str], jobs: int, echo) -> None:
    """Queue the experiments (replacing earlier ones of the same names) and run the queue."""
    left_out = untracked_files(root)
    if left_out:
        raise SeeppError(f"{len(left_out)} untracked file(s) the queued experiments would run without "
                         f"({', '.join(left_out[:3])}{', ...' if len(left_out) > 3 else ''}): commit or remove them first")
    stale = [name for name, _ in runs if name in experiment_refs(root)]
    if stale:  # a name is an experiment's identity: the new run replaces the old
        subprocess.run(["dvc", "exp", "remove", *stale], cwd=root, check=True, env=dvc_environment())
    for name, arguments in runs:
        command = ["dvc", "exp", "run", "--queue", "-n", name, *profile_arguments, *arguments]
        echo("$ " + " ".join(command))
        if subprocess.call(command, cwd=root, env=dvc_environment()):
            raise SeeppError(f"could not queue experiment {name}")
    command = ["dvc", "exp", "run", "--run-all", "--jobs", str(jobs)]
    echo("$ " + " ".join(command))
    # the queue's workers inherit this environment: failures are the experiments missing afterwards
    subprocess.call(command, cwd=root, env={**dvc_environment(), **thread_share(jobs)})


def report_stage(root: Path, echo) -> None:
    """The report as its DVC stage and that stage alone (`dvc repro --single-item report`), so dvc.lock says
    what it read: runs saved since add rows without changing a dependency, and a stale upstream stage is
    not re-run for it."""
    command = ["dvc", "repro", "--single-item", "report"]
    echo("$ " + " ".join(command))
    if subprocess.call(command, cwd=root, env=dvc_environment()):
        raise SeeppError("the report stage failed (its output above says why)")


def thread_share(jobs: int) -> dict:
    """Each of `jobs` experiments at once gets its share of the cores for torch's threads: each takes all
    of them by default, and two trainings on 2 cores then run about 6x slower each. A thread count the
    user set is kept."""
    if jobs <= 1 or "OMP_NUM_THREADS" in os.environ:
        return {}
    threads = str(max(1, len(os.sched_getaffinity(0)) // jobs))
    return {"OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads}


def save_runs(root: Path, names: list[str], echo) -> list[str]:
    """Save each named experiment under RUNS_DIR; -> the names that have no finished experiment."""
    finished = experiment_refs(root)
    for name in names:
        if name in finished:
            save_run(root, finished[name], root / RUNS_DIR / name)
            echo(f"saved {RUNS_DIR / name}")
    return [name for name in names if name not in finished]


def restore_runs(root: Path, echo) -> list[str]:
    """Each run saved under RUNS_DIR made a DVC experiment of HEAD again (refs/exps), so `dvc exp show`, `dvc
    exp diff` and `dvc plots diff` list and compare the grid in any clone: a commit on HEAD whose results
    are the saved ones alone (HEAD's other outputs left out; the headline computed from the saved files
    where the run predates it), its message naming the experiment commit it was saved from. Names already
    an experiment of HEAD are left as they are. -> the names restored."""
    head = git_output(root, "rev-parse", "HEAD")
    existing = {ref.rsplit("/", 1)[-1] for ref in git_output(
        root, "for-each-ref", "--format=%(refname)", f"refs/exps/{head[:2]}/{head[2:]}").split()}
    folders = sorted(p for p in (root / RUNS_DIR).iterdir() if p.is_dir()) if (root / RUNS_DIR).is_dir() else []
    restored = []
    for folder in folders:
        if folder.name in existing:
            echo(f"{folder.name}: already an experiment of HEAD")
            continue
        files = {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
                 if p.is_file() and p.name != ORIGIN}
        if HEADLINE_METRICS.as_posix() not in files:
            files[HEADLINE_METRICS.as_posix()] = (json.dumps(headline(folder), indent=2) + "\n").encode()
        with tempfile.TemporaryDirectory() as scratch:  # an index of its own: the clone's stays as it is
            index = {"GIT_INDEX_FILE": str(Path(scratch) / "index")}
            git_output(root, "read-tree", head, env=index)
            # every result HEAD holds goes (its plots would pass for the run's), then the run's own come in
            git_output(root, "rm", "-r", "-q", "--cached", "--ignore-unmatch", "--", *run_results(root), *RUN_FILES,
                     env=index)
            for path, data in files.items():
                blob = git_output(root, "hash-object", "-w", "--stdin", stdin=data)
                git_output(root, "update-index", "--add", "--cacheinfo", f"100644,{blob},{path}", env=index)
            tree = git_output(root, "write-tree", env=index)
        origin = json.loads((folder / ORIGIN).read_text()) if (folder / ORIGIN).is_file() else {}
        message = (f"{folder.name}: the run saved in {RUNS_DIR / folder.name}, restored as an experiment of HEAD "
                   f"(saved from experiment commit {origin.get('commit', 'unknown')}, "
                   f"baseline {origin.get('baseline_commit', 'unknown')})")
        commit = git_output(root, "-c", "user.name=seepp", "-c", "user.email=seepp@localhost",
                          "commit-tree", tree, "-p", head, "-m", message)
        git_output(root, "update-ref", f"refs/exps/{head[:2]}/{head[2:]}/{folder.name}", commit)
        echo(f"{folder.name}: restored as an experiment of HEAD ({commit[:7]})")
        restored.append(folder.name)
    return restored
