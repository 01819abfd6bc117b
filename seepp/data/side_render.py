"""Rendering the fresh sides (the `sides` stage): what each holds is said in seepp.data.sides."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from seepp.core.errors import SeeppError, sigterm_raises_exit
from seepp.core.params import DataParams, RenderParams, SidesParams
from seepp.data.manifest import assign_splits, write_side_manifest
from seepp.data.render import VideoJob, plan_videos, render_dataset
from seepp.data.sides import SIDE_LABEL, SIDES
from seepp.data.words import load_words

# Each side's seed stream and video-id prefix. numpy's SeedSequence reads [s, a, b] and [s, a, b, 0] alike,
# so a stream starts with a number no dataset video index reaches: (seed, STREAM, j, attempt) is never
# a dataset video's (seed, index, attempt).
STREAM_BASE = 9_000_000
STREAMS = {side: k + 1 for k, side in enumerate(SIDES)}
PREFIXES = {"validation_random": "vr", "validation_unseen": "vu", "judge": "j", "reader": "o"}


def _outside_words(data: DataParams, chosen: set[str]) -> tuple[list[str], list[str]]:
    """Words of the word list that the dataset (`chosen`) does not spell: (without an unseen letter, with one)."""
    unseen = set(data.unseen_letters)
    outside = [w for w in load_words(data.word_list) if w not in chosen
               and max(w.count(ch) for ch in w) <= len(data.colors)]
    return [w for w in outside if not unseen & set(w)], [w for w in outside if unseen & set(w)]


def side_words(data: DataParams, sides: SidesParams) -> dict[str, list[str]]:
    """Each side's word per video, in order."""
    if data.n_videos >= STREAM_BASE:
        raise SeeppError(f"params: data.n_videos must stay below {STREAM_BASE} (the sides' seed streams)")
    words = [job.word for job in plan_videos(data)]
    split_random, split_unseen = assign_splits(words, data)
    plain, unseen = _outside_words(data, set(words))  # the dataset spells every word it chose
    if not plain or not unseen:
        raise SeeppError(f"{data.word_list} has no word outside the dataset {'with' if not unseen else 'without'} "
                         "an unseen letter: the judge's and the OCR's own scenes need some")
    out = {}
    for side, sides_of in (("validation_random", split_random), ("validation_unseen", split_unseen)):
        test_words = [w for w, s in zip(words, sides_of) if s == "test"]
        rng = np.random.default_rng([data.seed, STREAM_BASE, STREAMS[side]])
        out[side] = [test_words[i] for i in rng.integers(len(test_words), size=sides.validation_videos)]
    rng = np.random.default_rng([data.seed, STREAM_BASE, STREAMS["judge"]])
    with_unseen = rng.random(sides.judge_videos) < data.unseen_word_fraction
    out["judge"] = [(unseen if u else plain)[int(rng.integers(len(unseen if u else plain)))] for u in with_unseen]
    rng = np.random.default_rng([data.seed, STREAM_BASE, STREAMS["reader"]])
    out["reader"] = [unseen[i] for i in rng.integers(len(unseen), size=sides.reader_videos)]
    return out


def side_jobs(side: str, words: list[str]) -> list[VideoJob]:
    return [VideoJob(j, word, stream=(STREAM_BASE + STREAMS[side],), prefix=PREFIXES[side],
                     any_distractor=side in ("judge", "reader")) for j, word in enumerate(words)]


def render_sides(data: DataParams, render: RenderParams, sides: SidesParams, out_dir: Path,
                 show_progress: bool = True) -> dict:
    """Render every side's keyframes into out_dir/SIDE/{videos,frames}.parquet; -> their sizes (metrics)."""
    out_dir = Path(out_dir)
    keyframes = replace(render, dense=False)  # the sides are read on keyframes only
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    for stale in [*out_dir.parent.glob(f".{out_dir.name}.*.partial"), *out_dir.parent.glob(f".{out_dir.name}.*.raw")]:
        shutil.rmtree(stale, ignore_errors=True)  # left by a run that was killed outright
    with sigterm_raises_exit():
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".partial", dir=out_dir.parent))
        raw = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".raw", dir=out_dir.parent))  # shards, locks
        summary = {}
        try:
            for side, words in side_words(data, sides).items():
                if not words:
                    continue
                index = render_dataset(data, keyframes, raw / side, show_progress=show_progress,
                                       jobs=side_jobs(side, words))
                write_side_manifest(raw / side, tmp / side, SIDE_LABEL)
                summary[side] = {"videos": index["videos"], "words": index["words"], "frames": index["frames"]}
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        finally:
            shutil.rmtree(raw, ignore_errors=True)
        tmp.chmod(0o755)
        shutil.rmtree(out_dir, ignore_errors=True)
        tmp.rename(out_dir)
    return summary
