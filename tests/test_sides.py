"""The fresh sides (validation, judge, reader): rendered from their own seeds, of the words they
promise, none of them a dataset scene; the judge picks its epoch on validation; the paired tests."""

import numpy as np
import pytest

from seepp.core.params import check_params
from seepp.core.stats import mcnemar_exact, paired_bootstrap
from seepp.data.manifest import read_frames, read_videos
from seepp.data.side_render import render_sides, side_jobs, side_words
from seepp.data.sides import SIDE_LABEL, validation_keyframes
from seepp.data.splits import train_test
from seepp.sim.scene import sample_scene
from tests.conftest import start_stage_call


@pytest.fixture(scope="module")
def sides(ci_params, ci_dataset, tmp_path_factory):
    params = check_params({**ci_params, "sides": {"validation_videos": 3, "judge_videos": 3, "reader_videos": 2}})
    out = tmp_path_factory.mktemp("sides") / "sides"
    summary = render_sides(params.data, params.render, params.sides, out, show_progress=False)
    return {"params": params, "dir": out, "summary": summary}


def _scenes(videos):
    return {tuple((o["letter"], o["color"], round(o["x"], 6), round(o["y"], 6)) for o in v["objects"]) for v in videos}


def test_sides_are_fresh_scenes_of_the_words_they_promise(sides, ci_dataset):
    dataset = read_videos(ci_dataset).to_pylist()
    words = {v["word"] for v in dataset}
    unseen = set(sides["params"].data.unseen_letters)
    rendered = {side: read_videos(sides["dir"] / side).to_pylist() for side in sides["summary"]}
    assert {side: len(v) for side, v in rendered.items()} == {
        "validation_random": 3, "validation_unseen": 3, "judge": 3, "reader": 2}
    for split in ("random", "unseen"):
        test_words = {v["word"] for v in train_test(dataset, split)[1]}
        assert {v["word"] for v in rendered[f"validation_{split}"]} <= test_words
    assert all(unseen & set(v["word"]) for v in rendered["validation_unseen"] + rendered["reader"])
    assert not {v["word"] for v in rendered["judge"] + rendered["reader"]} & words  # never a dataset word
    every = [v for videos in rendered.values() for v in videos]
    assert len({v["video_id"] for v in every} | {v["video_id"] for v in dataset}) == len(every) + len(dataset)
    assert not _scenes(every) & _scenes(dataset)  # no scene of either split's sides
    assert {v["split_random"] for v in every} == {v["split_unseen"] for v in every} == {SIDE_LABEL}
    keyframes = validation_keyframes(sides["dir"])
    assert len(keyframes) == 6 * 5 and keyframes.keyframe.all()  # keyframes only, both splits


def test_sides_render_the_same_bytes_again(sides, tmp_path):
    again = tmp_path / "sides"
    p = sides["params"]
    render_sides(p.data, p.render, p.sides, again, show_progress=False)
    for side in sides["summary"]:
        assert read_frames(again / side).equals(read_frames(sides["dir"] / side))
    assert not list(tmp_path.glob(".sides.*"))  # no temp folder left


@pytest.mark.slow
def test_the_sides_stopped_by_sigterm_leave_no_temp_folder(ci_params, tmp_path):
    """SIGTERM (what the stage gets when DVC dies) once a side's shard is on disk: the render exits with its
    temp folders removed, since the stage's next run may be a run-cache restore that runs none of its code."""
    import signal

    params = {**ci_params, "sides": {"validation_videos": 6, "judge_videos": 12, "reader_videos": 2}}
    process = start_stage_call(f"render_sides(p.data, p.render, p.sides, {str(tmp_path / 'sides')!r}, "
                               "show_progress=False)", params, tmp_path, ".sides.*.raw/*/*.parquet")
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=30) == 128 + signal.SIGTERM
    assert not (tmp_path / "sides").exists() and not list(tmp_path.glob(".sides.*"))


def test_the_judges_scenes_show_unseen_letters_among_the_distractors(ci_params):
    """The dataset keeps F, J, Q, X out of distractors; the judge's scenes do not, so it sees all 26."""
    params = check_params({**ci_params, "sides": {"judge_videos": 300}})
    unseen = frozenset(params.data.unseen_letters)
    jobs = [j for j in side_jobs("judge", side_words(params.data, params.sides)["judge"]) if not unseen & set(j.word)]
    distractors = set()
    for job in jobs:
        scene = sample_scene(job.word, params.data.colors, frozenset() if job.any_distractor else unseen,
                             np.random.default_rng([0, *job.stream, job.index, 0]))
        distractors |= {p.obj.letter for p in scene.placements} - set(job.word)
    assert unseen <= distractors


def test_training_keeps_the_epoch_that_reads_validation_best(ci_dataset, ci_params, tmp_path):
    from dataclasses import replace

    from seepp.data.keyframes import frame_set
    from seepp.ocr import model as ocr_model
    from seepp.ocr.model import OcrReader
    from seepp.ocr.train import train_ocr, validation_score

    train, test = train_test(read_videos(ci_dataset).to_pylist(), "random")
    frames = read_frames(ci_dataset)
    validation = frame_set(frames, test, keyframes_only=True)
    params = replace(check_params(ci_params).judge, epochs=4)
    summary = train_ocr(frame_set(frames, train), params, tmp_path, show_progress=False, validation=validation)
    scores = summary["validation_exact_per_epoch"]
    assert len(scores) == 4
    assert summary["epoch_kept"] == max(i + 1 for i, s in enumerate(scores) if s == max(scores))
    kept = OcrReader(tmp_path).net
    assert validation_score(kept, validation, "cpu") == max(scores)
    assert isinstance(kept, ocr_model.OcrNet)


def test_exact_mcnemar_on_the_loops_own_counts():
    """The issue's figures: 6 rescued / 3 lost (p about 0.5), 12 / 9 (about 0.66), against hand-computed binomials."""
    def outcomes(b, c, same=400):
        return [1] * b + [0] * c + [1] * same, [0] * b + [1] * c + [1] * same

    six_three = mcnemar_exact(*outcomes(6, 3))
    assert six_three["p"] == 0.508  # 2 * (1 + 9 + 36 + 84) / 2 ** 9, to 3 significant digits
    assert six_three["verdict"] == "no significant difference"
    assert mcnemar_exact(*outcomes(12, 9))["p"] == 0.664
    clear = mcnemar_exact(*outcomes(20, 2))
    assert clear["p"] == 0.000121 and clear["verdict"] == "first better"  # 2 * (1 + 22 + 231) / 2 ** 22, not 0
    assert mcnemar_exact(*outcomes(40, 0))["p"] == 1.82e-12
    assert mcnemar_exact(*outcomes(0, 0))["p"] == 1.0


def test_paired_bootstrap_resamples_videos():
    rng = np.random.default_rng(0)
    a = rng.random(200)
    same = paired_bootstrap(a, a)
    assert same["p"] == 1.0 and same["difference"] == 0
    shifted = paired_bootstrap(a + 0.1, a)
    assert shifted["p"] == 0.0002 and shifted["interval"][0] > 0 and shifted["verdict"] == "first better"  # never 0
    noisy = paired_bootstrap(a, rng.permutation(a))
    assert noisy["verdict"] == "no significant difference"
