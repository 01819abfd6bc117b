"""Damaged files and bad input, met by the library: each is one SeeppError naming the file and its fix,
never a traceback from deep inside, never a wrong answer given silently."""

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from PIL import Image

from seepp.core.errors import SeeppError
from seepp.core.params import check_params


def _damage(path, how: str) -> None:
    data = path.read_bytes()
    {"empty": lambda: path.write_bytes(b""),
     "truncated": lambda: path.write_bytes(data[: len(data) // 2]),
     "random": lambda: path.write_bytes(np.random.default_rng(0).bytes(len(data))),
     "other keys": lambda: torch.save({"weights": torch.zeros(3)}, path)}[how]()


@pytest.fixture(scope="module")
def tiny_video_model(ci_video, tmp_path_factory):
    from dataclasses import replace

    from seepp.video.conditioning import Conditioner
    from seepp.video.train import train_video

    root = tmp_path_factory.mktemp("video_model")
    params = replace(check_params({**ci_video["params"], "model": "svg_lp"}).video, epochs=1)
    train_video(params, ci_video["data"], Conditioner.build("svg_lp", ci_video["train"]), root / "model",
                show_progress=False, resume_dir=root / "resume")
    return root / "model"


@pytest.mark.parametrize("how", ["empty", "truncated", "random", "other keys", "other shapes"])
def test_a_damaged_video_model_is_named(tiny_video_model, tmp_path, how):
    import shutil

    from seepp.video.imagine import VideoPredictor

    model = tmp_path / "model"
    shutil.copytree(tiny_video_model, model)
    path = model / "video.pt"
    if how == "other shapes":
        state = torch.load(path, weights_only=True)
        state["config"]["nf"] *= 2  # the config of a wider network than the weights
        torch.save(state, path)
    else:
        _damage(path, how)
    with pytest.raises(SeeppError, match="video.pt") as error:
        VideoPredictor(model)
    assert "dvc repro train" in str(error.value) and "\n" not in str(error.value)


def test_a_saved_checkpoint_is_the_same_bytes_each_time(tmp_path):
    """Written through a temp file and renamed, yet byte-identical: DVC sees an unchanged model as unchanged."""
    from seepp.ocr.model import OcrNet, save

    torch.manual_seed(0)
    net = OcrNet(locator_width=8, glyph_width=8, hidden=16)
    assert save(net, tmp_path / "a", {}).read_bytes() == save(net, tmp_path / "b", {}).read_bytes()


@pytest.mark.parametrize("how", ["empty", "truncated", "random", "other keys", "other shapes"])
def test_a_damaged_ocr_is_named(tmp_path, how):
    from seepp.ocr.model import CHECKPOINT, OcrNet, OcrReader, save

    path = save(OcrNet(locator_width=8, glyph_width=8, hidden=16), tmp_path, {})
    if how == "other shapes":
        state = torch.load(path, weights_only=True)
        state["config"]["hidden"] = 32
        torch.save(state, path)
    else:
        _damage(path, how)
    with pytest.raises(SeeppError, match=CHECKPOINT) as error:
        OcrReader(tmp_path)
    assert "dvc repro ocr" in str(error.value)


@pytest.mark.parametrize("how", ["truncated", "random"])
def test_a_damaged_planner_is_named(tmp_path, how):
    from seepp.core.params import PlannerParams
    from seepp.planner.decoding import Planner
    from seepp.planner.train import train_planner

    from .test_planner import synthetic_videos

    params = PlannerParams(base_model=None, scene_aware=True, augment_orders=False, recolorings=0, n_layer=1,
                           n_embd=16, n_head=1, epochs=1, batch_size=16, learning_rate=1e-3, seed=0)
    train_planner(synthetic_videos(4), params, tmp_path, show_progress=False)
    [weights] = [p for p in tmp_path.iterdir() if p.suffix in (".safetensors", ".bin")]
    _damage(weights, how)
    with pytest.raises(SeeppError, match="planner_train"):
        Planner(tmp_path)


@pytest.mark.parametrize("text, fragment", [('{"name": "cl', "corrupt"), ('{"nam": "clip"}', "names no known"),
                                            ("[1, 2]", "names no known")])
def test_a_damaged_encoder_spec_is_named(tmp_path, text, fragment):
    from seepp.core.paths import SPEC_FILE
    from seepp.text.encoders import read_spec

    (tmp_path / SPEC_FILE).write_text(text)
    with pytest.raises(SeeppError, match=fragment):
        read_spec(tmp_path)


def test_a_damaged_embedding_cache_is_rebuilt(tmp_path):
    from seepp.text.encoders import OneHotEncoder

    encoder = OneHotEncoder(["red", "blue"], cache_dir=tmp_path)
    first = encoder.encode(["red"])
    [cache] = tmp_path.glob("*.pt")
    _damage(cache, "truncated")
    again = OneHotEncoder(["red", "blue"], cache_dir=tmp_path)
    assert torch.equal(again.encode(["red"]), first)  # re-encoded, and the cache written whole again
    assert torch.load(cache, weights_only=True)["texts"] == ["red"]


@pytest.mark.slow
def test_a_half_written_resume_checkpoint_is_set_aside_and_the_run_starts_over(ci_video, tmp_path):
    from dataclasses import replace

    from seepp.video.conditioning import Conditioner
    from seepp.video.train import train_video

    params = replace(check_params({**ci_video["params"], "model": "svg_lp"}).video, epochs=2, checkpoint_every=1)
    conditioner, data = Conditioner.build("svg_lp", ci_video["train"]), ci_video["data"]
    whole = train_video(params, data, conditioner, tmp_path / "whole", show_progress=False, resume_dir=tmp_path / "r1")
    assert train_video(params, data, conditioner, tmp_path / "split", show_progress=False, resume_dir=tmp_path / "r2",
                       stop_after=2) == {}
    [checkpoint] = (tmp_path / "r2").glob("*/last.pt")
    _damage(checkpoint, "truncated")
    again = train_video(params, data, conditioner, tmp_path / "split", show_progress=False, resume_dir=tmp_path / "r2")
    assert again["resumed_from"] == 0 and again["history"] == whole["history"]


def test_a_render_index_of_another_shape_is_named(tmp_path, default_params):
    from seepp.data.manifest import build_manifest
    from seepp.data.schemas import INDEX_FILE

    for text in ("[]", '{"shards": 3}', '{"shards": [{"files": {"videos": {"file": "../x"}}}]}'):
        (tmp_path / INDEX_FILE).write_text(text)
        with pytest.raises(SeeppError, match="not a render index"):
            build_manifest(check_params(default_params).data, tmp_path, tmp_path / "manifests")


def test_a_manifest_missing_a_column_or_truncated_is_named(ci_dataset, tmp_path):
    from seepp.data.manifest import FRAMES_FILE, VIDEOS_FILE, read_frames, read_videos

    table = pq.read_table(ci_dataset / VIDEOS_FILE)
    pq.write_table(table.drop(["plan"]), tmp_path / VIDEOS_FILE)
    with pytest.raises(SeeppError, match="missing or of another type: plan"):
        read_videos(tmp_path)
    data = (ci_dataset / FRAMES_FILE).read_bytes()
    (tmp_path / FRAMES_FILE).write_bytes(data[: len(data) // 2])
    with pytest.raises(SeeppError, match="not a readable Parquet"):
        read_frames(tmp_path)


@pytest.mark.parametrize("text, fragment", [
    ("ﬁve\n", "not a 4-letter word of A-Z"),  # upper-cased first, the ligature would be FIVE
    ("ıdea\n", "not a 4-letter word of A-Z"),  # and the dotless i IDEA
    ("café\n".encode("latin-1"), "not UTF-8"),
])
def test_a_word_list_outside_a_z_is_refused(tmp_path, text, fragment):
    from seepp.data.words import load_words

    path = tmp_path / "words.txt"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(SeeppError, match=fragment):
        load_words(str(path))


def test_images_that_would_read_wrong_or_exhaust_memory_are_refused(tmp_path):
    from seepp.data.frames import read_image_file

    deep = tmp_path / "gray16.png"
    Image.fromarray(np.full((64, 64), 40000, dtype=np.uint16)).save(deep)  # would clip to white, read as "BBBB"
    with pytest.raises(SeeppError, match="16-bit"):
        read_image_file(deep)
    for side in (5000, 20000):  # a few KB of PNG, 25 M and 400 M pixels decoded
        huge = tmp_path / f"huge{side}.png"
        Image.new("1", (side, side)).save(huge)
        with pytest.raises(SeeppError, match="larger than 4096 px a side"):
            read_image_file(huge)
    assert read_image_file(_rgb(tmp_path)).shape == (64, 64, 3)


def _rgb(tmp_path):
    path = tmp_path / "rgb.png"
    Image.new("RGB", (128, 128), (200, 10, 10)).save(path)
    return path


def test_seepp_workers_must_be_a_number(monkeypatch):
    from seepp.core.workers import default_workers

    for bad in ("abc", "0", "-1", "2.5"):
        monkeypatch.setenv("SEEPP_WORKERS", bad)
        with pytest.raises(SeeppError, match="SEEPP_WORKERS"):
            default_workers()
    monkeypatch.setenv("SEEPP_WORKERS", "3")
    assert default_workers() == 3


def test_a_render_refuses_to_start_beside_another_on_the_same_folder(tmp_path, tiny_params):
    from seepp.core.files import file_lock
    from seepp.data.render import render_dataset

    out = tmp_path / "raw"
    out.mkdir()
    (out / "kept").write_text("the other render's")
    with file_lock(tmp_path / ".raw.lock"), pytest.raises(SeeppError, match="another render is writing"):
        render_dataset(check_params(tiny_params).data, check_params(tiny_params).render, out, workers=1, show_progress=False)
    assert (out / "kept").read_text() == "the other render's" and not list(tmp_path.glob("*.partial"))


def test_a_lock_torn_by_a_killed_dvc_is_put_back_whole(tmp_path, monkeypatch):
    """DVC truncates dvc.lock, then writes it: killed in between, the lock is empty. seepp repro keeps the
    last whole one and puts it back, saying so; a whole lock is left as it is."""
    from seepp.experiments.running import LOCK, LOCK_COPY, mend_lock

    monkeypatch.chdir(tmp_path)
    whole = "schema: '2.0'\nstages:\n  render:\n    cmd: python -m stages.render\n"
    LOCK.write_text(whole)
    said = []
    mend_lock(said.append)
    assert LOCK_COPY.read_text() == whole and not said
    for torn in ("", "schema: '2.0'\nstages:\n  render:\n    cmd: [", "schema: '2.0'\n"):
        LOCK.write_text(torn)
        mend_lock(said.append)
        assert LOCK.read_text() == whole
    assert len(said) == 3 and "torn by a killed run" in said[0]


def test_a_dvc_lock_entry_of_a_dead_or_zombie_process_is_released_and_a_live_ones_kept(tmp_path, monkeypatch):
    """A SIGKILLed DVC left in .dvc/tmp/rwlock blocks the next `dvc repro` while its process exists, and
    a zombie (an exit no one has collected) exists to DVC: seepp repro drops both kinds, keeps a live
    process's entries, and leaves a lock it has nothing to drop untouched."""
    from seepp.experiments.running import RWLOCK, release_dead_locks

    monkeypatch.chdir(tmp_path)
    RWLOCK.parent.mkdir(parents=True)
    zombie = subprocess.Popen(["true"])
    deadline = time.time() + 10
    while Path(f"/proc/{zombie.pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z" and time.time() < deadline:
        time.sleep(0.05)
    gone = subprocess.run(["sh", "-c", "echo $$"], capture_output=True, text=True).stdout.strip()
    live = {"pid": os.getpid(), "cmd": "dvc repro train"}
    held = {"write": {"data/raw": {"pid": zombie.pid, "cmd": "dvc repro render"}, "models/video": live},
            "read": {"data/params.checked": [{"pid": zombie.pid, "cmd": "dvc repro render"}, live],
                     "data/sides": [{"pid": int(gone), "cmd": "dvc repro sides"}]}}
    RWLOCK.write_text(json.dumps(held))
    said = []
    release_dead_locks(said.append)
    assert json.loads(RWLOCK.read_text()) == {"write": {"models/video": live}, "read": {"data/params.checked": [live]}}
    assert len(said) == 1 and f"dvc repro render (PID {zombie.pid})" in said[0] and "dvc repro sides" in said[0]
    kept = RWLOCK.read_text()
    release_dead_locks(said.append)
    assert RWLOCK.read_text() == kept and len(said) == 1
    zombie.wait()
