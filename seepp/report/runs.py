"""The evaluated runs the report reads: the workspace's, each DVC experiment's (read with git from its
ref) and each run `seepp ablate` saved under reports/runs/; one per (model, split, mode)."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import yaml

from seepp.core.files import about_path, merge_metrics
from seepp.core.paths import RUNS_DIR, SHOWCASE_DIR, SPELL_METRICS, TRAIN_METRICS, VIDEO_METRICS
from seepp.evaluation.records import SHOWCASE_INDEX

NAMES = {"ecsm_copy": "See-PP copy (ECSM + copy head)", "ecsm": "See-PP (ECSM)",
         "ecsm_noplan": "See-PP w/o planning", "csm": "Planning w/ CSM", "svg_lp": "SVG-LP"}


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


SOURCES = ("workspace", "experiment", "saved")  # where a run's files are read from, preferred first


@dataclass(frozen=True)
class Run:
    name: str  # "workspace", the DVC experiment's name, or the saved run's folder name
    video: dict  # its metrics/video.json
    source: str = "workspace"
    read: Callable[[str], bytes | None] = field(default=lambda path: None, compare=False, repr=False)
    folder: Path | None = None  # where its files lie on disk (the workspace, a saved run); None: only in git

    @property
    def key(self) -> tuple:
        return self.video["model"], self.video["split"], self.video.get("mode", "keyframe")

    def json(self, path: str) -> dict | None:
        return read_json(self.read, path)

    @cached_property
    def params(self) -> dict:
        return yaml.safe_load(self.read("params.yaml") or b"") or {}

    @property
    def draw(self) -> int | None:
        """Its training seed (params.yaml's train_seed): None for a run drawn from the pipeline's seed."""
        return self.params.get("train_seed")

    @property
    def variant(self) -> str | None:
        """What its model was trained without (VARIANT_LABELS); None for the model as it is by default."""
        labels = [label(dotted_get(self.params, key)) for key, label in VARIANT_LABELS.items()]
        return ", ".join(label for label in labels if label) or None

    @property
    def label(self) -> str:
        """The model's name in a table row, and its variant."""
        name = NAMES.get(self.key[0], self.key[0])
        return f"{name}: {self.variant}" if self.variant else name

    @cached_property  # read once: each figure and the gallery ask, and for a git-only run each read is a `git show`
    def showcase(self) -> dict | None:
        return self.json(f"{SHOWCASE_DIR}/{SHOWCASE_INDEX}")


def dotted_get(mapping: dict, dotted: str):
    """mapping["a"]["b"] for "a.b"; None where a key is missing."""
    node = mapping
    for key in dotted.split("."):
        node = node.get(key) if isinstance(node, dict) else None
    return node


def read_json(read: Callable[[str], bytes | None], path: str) -> dict | None:
    """A JSON file through `read`; a metric file merged with its sidecar (about_path), where it has one."""
    data = read(str(path))
    if not data:
        return None
    about = read(about_path(path).as_posix())
    return merge_metrics(json.loads(data), json.loads(about) if about else None)


def distinct_runs(runs: list[Run]) -> list[Run]:
    """One run per (model, split, mode, training seed, variant): the workspace's where it has one, else an experiment's
    (made since the ablation was saved), else the saved run's; the first of them in the order given."""
    chosen: dict[tuple, Run] = {}
    for run in runs:
        key = (*run.key, run.draw, run.variant)
        if key not in chosen or SOURCES.index(run.source) < SOURCES.index(chosen[key].source):
            chosen[key] = run
    order = list(NAMES)
    return sorted(chosen.values(), key=lambda r: (order.index(r.key[0]) if r.key[0] in order else 99, r.key[1:],
                                                  -1 if r.draw is None else r.draw))


# The label of each param a variant sets (seepp.experiments.ablation.VARIANTS) where it is not the default
VARIANT_LABELS = {
    "video.copy.hidden_letters": lambda letters: f"no {', '.join(letters)} in its prior" if letters else None,
    "video.copy.prior_fonts": lambda fonts: "its prior in other fonts" if fonts not in (None, "all") else None,
}
VARIED = ("model", "split", "video.mode", "train_seed", *VARIANT_LABELS)  # what an ablation varies; runs agree on the rest
# How many training videos are held out to watch overfitting: runs saved before it (none held out) still share
# the tables, Table I's "train videos" column saying what each trained on.
TRAINING_SET = ("video.held_out",)
OWN_PARAMS = {"ecsm_copy": ("video.copy",)}  # read by that model alone: a run of another model agrees whatever they say
# What reads a run, not what made it: a run evaluated before the judge and the fresh sides existed still shares
# the tables, marked "not re-judged" there.
READERS = ("sides", "judge")
# A dense run renders along the arm's path (its frames per action its own) and may train fewer epochs on its many
# frames: it still shares the tables with the keyframe runs, on the same test scenes, Table I saying what it trained
DENSE_OWN = ("render.dense", "render.frames_per_action", "video.epochs", "video.copy.epochs")


def shared_params(text: bytes | None, model: str | None = None, mode: str | None = None) -> dict | None:
    """A params.yaml without the VARIED keys, the params only models other than `model` read, and, for a run
    of `mode` dense, DENSE_OWN (None: no params file)."""
    if not text:
        return None
    params = yaml.safe_load(text) or {}
    ignored = (VARIED + TRAINING_SET + READERS + (DENSE_OWN if mode == "dense" else ())
               + tuple(key for owner, keys in OWN_PARAMS.items() if owner != model for key in keys))
    for dotted in ignored:
        parent, _, leaf = dotted.rpartition(".")
        node = dotted_get(params, parent) if parent else params
        if isinstance(node, dict):
            node.pop(leaf, None)
    return params


def file_reader(folder: Path) -> Callable[[str], bytes | None]:
    return lambda path: (folder / path).read_bytes() if (folder / path).is_file() else None


def git_reader(root: Path, ref: str) -> Callable[[str], bytes | None]:
    def read(path: str) -> bytes | None:
        shown = git(root, "show", f"{ref}:{path}")
        return shown.stdout if shown.returncode == 0 else None

    return read


def gather_runs(root, comparable_only: bool = True) -> list[Run]:
    """Every evaluated run at the workspace's params (but for VARIED; every run at all unless
    `comparable_only`): the workspace's own, each DVC experiment's (its files at its commit, read with
    git from refs/exps, not through DVC, so this also works inside a running `dvc repro`, which holds
    DVC's lock), and each run `seepp ablate` saved under reports/runs/ (which a fresh clone, having no
    experiment refs, still has)."""
    root = Path(root)
    candidates = [("workspace", "workspace", file_reader(root), root)]
    saved = sorted(p.name for p in (root / RUNS_DIR).iterdir() if p.is_dir()) if (root / RUNS_DIR).is_dir() else []
    for name, ref in experiment_refs(root).items():
        if name not in saved:  # a saved experiment is read from its saved copy
            candidates.append((name, "experiment", git_reader(root, ref), None))
    candidates += [(name, "saved", file_reader(root / RUNS_DIR / name), root / RUNS_DIR / name) for name in saved]
    workspace = file_reader(root)("params.yaml")
    runs = []
    for name, source, read, folder in candidates:
        metrics = read_json(read, VIDEO_METRICS)
        if not metrics:  # no evaluate stage run: no metrics
            continue
        if "model" not in metrics:  # its sidecar is missing (a half-copied run): one run left out, not the report
            print(f"report: left out run {name} ({source}): {VIDEO_METRICS} names no model "
                  f"(no {about_path(VIDEO_METRICS).as_posix()} beside it)", file=sys.stderr)
            continue
        own = metrics.get("model"), metrics.get("mode")
        if not comparable_only or shared_params(read("params.yaml"), *own) == shared_params(workspace, *own):
            runs.append(Run(name, metrics, source, read, folder))
    return runs


def final_keyframe(scores: dict | None, key: str = "both"):
    per_keyframe = (scores or {}).get("per_keyframe")
    return per_keyframe[-1].get(key) if isinstance(per_keyframe, list) and per_keyframe else None


def final_board(scores: dict | None, reader: str):
    """Letter & color on the final board read by `reader` ("judge" or "ocr"), every test item counted;
    None for a run evaluated before the judge (the OCR's then from its last keyframe)."""
    board = (scores or {}).get("final_board", {}).get(f"by_{reader}", {}).get("both")
    return final_keyframe(scores) if board is None and reader == "ocr" else board


def headline(run: Run) -> dict:
    """A run's few numbers that say how it did, for `seepp exps`: one row of a terminal-wide table. The
    judge's reading leads (None where the run was not re-judged); the OCR's, the loop's reader, beside it."""
    model, split, mode = run.key
    train = run.json(str(TRAIN_METRICS)) or {}
    held = train.get("held_out", {})
    spell = run.json(str(SPELL_METRICS)) or {}
    checked = f"imagined_k{max(spell['checks'])}" if spell else None
    return {"run": run.name, "source": run.source, "model": model, "split": split, "mode": mode,
            "ssim": run.video["image_vs_truth"]["mean_over_samples"].get("ssim"),
            "copy_initial_ssim": run.video.get("copy_initial", {}).get("image_vs_truth", {}).get(
                "mean_over_samples", {}).get("ssim"),
            "final_letter": run.video.get("final_frame_letter", {}).get("accuracy"),
            "judge_both": final_board(run.video.get("ocr_vs_plan"), "judge"),
            "ocr_both": final_board(run.video.get("ocr_vs_plan"), "ocr"),
            "train_videos": train.get("train_videos"),
            "held_out_imagined_mse": held.get("rollout_mse"), "held_out_copy_initial_mse": held.get("copy_initial_mse"),
            "spelled_imagination_checked": spell["success"][checked]["success"] if spell else None,
            "spelled_free_plan": spell["success"]["free_plan"]["success"] if spell else None}
