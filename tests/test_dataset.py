"""The render and manifest stages on a tiny real dataset."""

import json

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from seepp.core.errors import SeeppError
from seepp.core.params import check_params
from seepp.data import schemas
from seepp.data.manifest import FRAMES_FILE, VIDEOS_FILE, build_manifest
from seepp.data.render import render_dataset
from seepp.data.schemas import INDEX_FILE
from tests.conftest import children, outlived, start_stage_call


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, default_params):
    """The same tiny dense dataset (the arm's path) rendered with 1 and with 2 workers."""
    import copy

    params = copy.deepcopy(default_params)
    params["data"].update(n_videos=8, n_words=7)
    params["render"].update(image_size=64, frames_per_action=2, videos_per_shard=3, dense=True)
    root = tmp_path_factory.mktemp("dataset")
    out = {}
    for workers in (1, 2):
        raw, manifests = root / f"raw{workers}", root / f"manifests{workers}"
        index = render_dataset(check_params(params).data, check_params(params).render, raw, workers=workers, show_progress=False)
        metrics = build_manifest(check_params(params).data, raw, manifests)
        out[workers] = {"raw": raw, "manifests": manifests, "index": index, "metrics": metrics}
    out["params"] = params
    return out


def test_output_is_identical_for_1_and_2_workers(dataset):
    one, two = dataset[1], dataset[2]
    assert one["metrics"]["content_hash"] == two["metrics"]["content_hash"]
    assert [s["files"] for s in one["index"]["shards"]] == [s["files"] for s in two["index"]["shards"]]
    assert len(one["index"]["shards"]) == 3


def test_manifests_hold_every_video_and_frame(dataset):
    metrics, manifests = dataset[1]["metrics"], dataset[1]["manifests"]
    videos = pq.read_table(manifests / VIDEOS_FILE)
    frames = pq.read_table(manifests / FRAMES_FILE)
    assert videos.schema.equals(schemas.VIDEOS) and frames.schema.equals(schemas.FRAMES)
    assert metrics["videos"] == videos.num_rows == 8
    assert metrics["words"] == len(set(videos["word"].to_pylist())) == 7
    assert metrics["frames"] == frames.num_rows == 8 * (1 + 4 * 2)
    assert metrics["keyframes"] == 8 * 5
    for video in videos.to_pylist():
        assert video["task"] == f"Spell the word {video['word']}"
        assert len(video["objects"]) == 6 and len(video["plan"]) == len(video["plan_csm"]) == 4
        assert {(o["color"], o["letter"]) for o in video["objects"]} >= {
            tuple(c["object"].split()) for c in video["plan_csm"]}
    last = frames.filter(pa.compute.equal(frames["keyframe_index"], 4)).to_pylist()
    words = dict(zip(videos["video_id"].to_pylist(), videos["word"].to_pylist()))
    for frame in last:
        assert "".join(slot["letter"] for slot in frame["board"]) == words[frame["video_id"]]


def test_split_invariants(dataset):
    videos = pq.read_table(dataset[1]["manifests"] / VIDEOS_FILE).to_pylist()
    unseen = set(dataset["params"]["data"]["unseen_letters"])
    train_unseen = [v for v in videos if v["split_unseen"] == "train"]
    test_unseen = [v for v in videos if v["split_unseen"] == "test"]
    assert train_unseen and test_unseen
    for video in train_unseen:
        assert not unseen & {o["letter"] for o in video["objects"]}, video["video_id"]
    for video in test_unseen:
        assert unseen & set(video["word"])
    train = {v["video_id"] for v in videos if v["split_random"] == "train"}
    test = {v["video_id"] for v in videos if v["split_random"] == "test"}
    assert train and test and not train & test and len(train | test) == len(videos)
    split = dataset[1]["metrics"]["splits"]
    assert split["random"]["test"]["videos"] == len(test)
    assert split["unseen"]["test"]["videos"] == len(test_unseen)


def test_schema_round_trip(tmp_path):
    row = {"video_id": "v00000", "frame_index": 0, "keyframe_index": None, "action_index": 2,
           "action": "Pick and place the red A on the leftmost quarter of the board", "image_png": b"\x89PNG",
           "board": [{"letter": "A", "color": "red"}] + [{"letter": None, "color": None}] * 3}
    pq.write_table(pa.Table.from_pylist([row], schema=schemas.FRAMES), tmp_path / "f.parquet")
    table = pq.read_table(tmp_path / "f.parquet")
    schemas.check_schema(table, schemas.FRAMES, "frames")
    assert table.to_pylist() == [row]
    with pytest.raises(SeeppError, match="schema"):
        schemas.check_schema(table.drop(["board"]), schemas.FRAMES, "frames")


def test_missing_or_corrupt_shard_is_named(dataset, tmp_path):
    import shutil

    raw = tmp_path / "raw"
    shutil.copytree(dataset[1]["raw"], raw)
    index = json.loads((raw / INDEX_FILE).read_text())
    victim = raw / index["shards"][1]["files"]["frames"]["file"]
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0xFF
    victim.write_bytes(bytes(data))
    with pytest.raises(SeeppError, match=f"corrupt shard .*{victim.name}"):
        build_manifest(check_params(dataset["params"]).data, raw, tmp_path / "manifests")
    victim.unlink()
    with pytest.raises(SeeppError, match=f"missing shard .*{victim.name}"):
        build_manifest(check_params(dataset["params"]).data, raw, tmp_path / "manifests")
    assert not (tmp_path / "manifests").exists()


def test_a_failure_mid_render_leaves_nothing_behind(tmp_path, tiny_params, monkeypatch):
    from seepp.data import render as render_module

    real_run = render_module.run_episode
    calls = []

    def fails_from_the_third_video(world, scene, *args, **kwargs):
        calls.append(scene.word)
        if len(calls) > 2:
            raise render_module.EpisodeFailed("arm broke")
        return real_run(world, scene, *args, **kwargs)

    monkeypatch.setattr(render_module, "run_episode", fails_from_the_third_video)
    out = tmp_path / "raw"
    with pytest.raises(SeeppError, match="episodes in a row failed"):
        render_dataset(check_params(tiny_params).data, check_params(tiny_params).render, out, workers=1, show_progress=False)
    assert len(calls) > 2  # the first shard was written before the failure
    assert not out.exists() and not list(tmp_path.glob("*.partial"))


def test_one_color_keeps_only_words_without_repeated_letters(tiny_params):
    from seepp.data.render import plan_videos

    tiny_params["data"]["colors"] = ["red"]
    words = {job.word for job in plan_videos(check_params(tiny_params).data)}
    assert len(words) == 5 and all(len(set(w)) == 4 for w in words)


@pytest.mark.parametrize("profile", ["default", "paper"])
def test_the_default_and_paper_profiles_have_the_papers_split_sizes(default_params, profile):
    """The word draw and the splits, without rendering: the paper's sizes exactly (DESIGN.md)."""
    import copy

    import yaml

    from seepp.data.manifest import assign_splits
    from seepp.data.render import plan_videos
    from tests.conftest import REPO

    params = copy.deepcopy(default_params)
    if profile == "paper":
        params["data"].update(yaml.safe_load((REPO / "profiles" / "paper.yaml").read_text())["data"])
    data = check_params(params).data
    words = [job.word for job in plan_videos(data)]
    assert len(words) == 5154 and len(set(words)) == 3368
    sizes = {}
    for name, sides in zip(("random", "unseen"), assign_splits(words, data)):
        for side in ("train", "test"):
            sizes[name, side] = (sides.count(side), len({w for w, s in zip(words, sides) if s == side}))
    assert sizes == {("random", "train"): (4688, 3178), ("random", "test"): (466, 442),
                     ("unseen", "train"): (4655, 2987), ("unseen", "test"): (499, 381)}


def test_the_random_split_of_one_video_per_word_puts_whole_words_on_the_test_side(default_params):
    """No word has a video to spare for training: every test word is a test-only word, at the sizes asked."""
    import dataclasses

    from seepp.data.manifest import random_split

    data = dataclasses.replace(check_params(default_params).data, n_videos=200, n_words=200)
    words = [f"W{i:03d}" for i in range(200)]
    sides = random_split(words, data)
    assert sides.count("test") == round(200 * data.random_test_fraction) == 18
    assert not {w for w, s in zip(words, sides) if s == "test"} & {w for w, s in zip(words, sides) if s == "train"}


def test_a_keyframe_only_render_stores_the_five_keyframes(tiny_params, tmp_path):
    """render.dense false (the default): each video is its 5 keyframes, the last spelling the word."""
    assert tiny_params["render"]["dense"] is False
    render_dataset(check_params(tiny_params).data, check_params(tiny_params).render, tmp_path / "raw", workers=1, show_progress=False)
    metrics = build_manifest(check_params(tiny_params).data, tmp_path / "raw", tmp_path / "manifests")
    frames = pq.read_table(tmp_path / "manifests" / FRAMES_FILE).to_pylist()
    assert metrics["frames"] == metrics["keyframes"] == 5 * tiny_params["data"]["n_videos"] == len(frames)
    assert [f["keyframe_index"] for f in frames[:5]] == [0, 1, 2, 3, 4]
    assert [f["action_index"] for f in frames[:5]] == [None, 0, 1, 2, 3]
    assert all(slot["letter"] for slot in frames[4]["board"])


@pytest.mark.slow
def test_a_killed_render_leaves_no_workers_a_second_waits_and_the_rerun_is_identical(dataset, tmp_path):
    """SIGKILL a 2-worker render once a shard is on disk: its workers die with it; a render started
    beside it fails at once without touching its files; the re-run's dataset equals an uninterrupted one."""
    import copy
    import os
    import random
    import signal
    import time

    # more videos than the fixture's 8, so the render is still running a second after its first shard
    params = copy.deepcopy(dataset["params"])
    params["data"].update(n_videos=18, n_words=15)
    out = tmp_path / "raw"
    process = start_stage_call(f"render_dataset(p.data, p.render, {str(out)!r}, workers=2, show_progress=False)",
                               params, tmp_path, ".raw.*.partial/*.parquet")
    delay = random.uniform(0, 1.0)  # a random point after the first shard: mid-episode, mid-shard or mid-write
    time.sleep(delay)
    assert process.poll() is None, f"the render finished {delay:.2f} s after its first shard"
    with pytest.raises(SeeppError, match="another render is writing"):
        render_dataset(check_params(params).data, check_params(params).render, out, workers=1, show_progress=False)
    workers = children(process.pid)
    assert workers
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not outlived(workers), "a worker outlived the render"
    assert not out.exists() and list(tmp_path.glob(".raw.*.partial"))  # killed: nothing renamed into place
    index = render_dataset(check_params(params).data, check_params(params).render, out, workers=2, show_progress=False)
    assert not list(tmp_path.glob(".raw.*.partial"))  # the killed render's folder is cleared
    whole = render_dataset(check_params(params).data, check_params(params).render, tmp_path / "uninterrupted" / "raw", workers=1, show_progress=False)
    assert index == whole, f"killed {delay:.2f} s after the first shard"
    assert sorted(os.listdir(out)) == sorted(os.listdir(tmp_path / "uninterrupted" / "raw"))


@pytest.mark.slow
def test_a_render_stopped_by_sigterm_as_a_stage_leaves_no_temp_folder_and_no_worker(dataset, tmp_path):
    """SIGTERM (what a stage gets when DVC dies) a 2-worker render run as a stage, once a shard is on disk:
    it exits at once with its workers, and its temp folder goes with it (a run-cache restore of the stage,
    which runs no code, would leave it for good)."""
    import copy
    import signal

    params = copy.deepcopy(dataset["params"])
    params["data"].update(n_videos=18, n_words=15)
    out = tmp_path / "raw"
    process = start_stage_call(f"render_dataset(p.data, p.render, {str(out)!r}, workers=2, show_progress=False)",
                               params, tmp_path, ".raw.*.partial/*.parquet")
    workers = children(process.pid)
    assert workers
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=30) == 128 + signal.SIGTERM
    assert not outlived(workers), "a worker outlived the render"
    assert not out.exists() and not list(tmp_path.glob(".raw.*.partial"))  # nothing renamed into place, nothing left


def test_gif_frames_are_captioned_with_the_instruction_under_way(dataset, tmp_path):
    """`seepp show`'s GIF: every frame the same size, over its caption: the task on frame 0, then
    the action under way, so frames of one action share a caption and the next action's differs."""
    import numpy as np
    from PIL import Image, ImageSequence

    from seepp.data.manifest import read_frames
    from seepp.data.viz import frames_gif

    manifests = dataset[1]["manifests"]
    video = pq.read_table(manifests / VIDEOS_FILE).to_pylist()[0]
    frames = read_frames(manifests, video["video_id"])
    frames_gif(frames, tmp_path / "v.gif", tile=96, task=video["task"])
    images = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(Image.open(tmp_path / "v.gif"))]
    assert len(images) == frames.num_rows and {i.shape for i in images} == {images[0].shape}
    assert images[0].shape[0] > 96 + 20  # room for two caption lines
    captions = [image[96:] for image in images]
    actions = frames["action"].to_pylist()
    for a, b, action_a, action_b in zip(captions, captions[1:], actions, actions[1:]):
        # the text's dark pixels; each GIF frame has a palette of its own, so a few may differ anyway
        text_differs = ((a < 96).all(-1) != (b < 96).all(-1)).mean() > 0.01
        assert text_differs == (action_a != action_b), (action_a, action_b)
    assert (captions[0] < 128).any()  # text drawn
