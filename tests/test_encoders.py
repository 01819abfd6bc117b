"""The text-encoder registry: one-hot's zero vectors, the cache, MiniLM offline, CLIP from a local checkpoint."""

import os
import subprocess
import sys

import pytest
import torch

from seepp.core.errors import SeeppError
from seepp.data.manifest import read_videos
from seepp.data.splits import train_test
from seepp.text.encoders import (
    GLYPH_CLIP,
    ClipEncoder,
    MiniLMEncoder,
    OneHotEncoder,
    register_glyph_clip,
    training_concepts,
)


def test_onehot_gives_an_unseen_letter_a_zero_vector(ci_dataset):
    train, test = train_test(read_videos(ci_dataset).to_pylist(), "unseen")
    encoder = OneHotEncoder(training_concepts(train))
    unseen_objects = {label["object"] for video in test for label in video["plan_csm"]} - set(encoder.vocabulary)
    assert unseen_objects  # the unseen split's test plans name objects no training plan does
    seen = encoder.encode(["pick_place", "board", train[0]["plan_csm"][0]["object"]])
    assert torch.equal(seen.sum(1), torch.ones(3)) and len(set(seen.argmax(1).tolist())) == 3
    assert torch.equal(encoder.encode(sorted(unseen_objects)), torch.zeros(len(unseen_objects), encoder.dim))


def test_cache_hits_return_the_same_tensor_without_running_the_encoder(tmp_path):
    first = MiniLMEncoder(cache_dir=tmp_path)
    vectors = first.encode(["the purple F", "the red M", "the purple F"])
    assert vectors.shape == (3, 384) and torch.equal(vectors[0], vectors[2])
    again = MiniLMEncoder(cache_dir=tmp_path)
    assert torch.equal(again.encode(["the red M"]), vectors[1:2])
    assert again._model is None  # answered from the cache on disk


def test_a_text_encodes_the_same_whatever_it_was_missed_with(tmp_path):
    """The cache keeps what was encoded: a warm cache and a cold one must hold the same vectors."""
    texts = ["the purple F", "the red M", "Spell the word QUIZ", "the yellow Q left of the red M"]
    together = MiniLMEncoder(cache_dir=tmp_path / "together").encode(texts)
    apart = MiniLMEncoder(cache_dir=tmp_path / "apart")
    apart.encode(texts[2:3])
    assert torch.equal(apart.encode(texts), together)


@pytest.mark.slow
def test_minilm_loads_offline():
    code = ("from seepp.text.encoders import MiniLMEncoder\n"
            "v = MiniLMEncoder(cache_dir=None).encode(['the purple F', 'the violet F', 'a stock market report'])\n"
            "print(float(v[0] @ v[1]), float(v[0] @ v[2]), float(v.norm(dim=1).min()))\n")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    near, far, norm = map(float, result.stdout.split())
    assert near > far and norm == pytest.approx(1.0, abs=1e-4)


def test_clip_loads_a_local_checkpoint_through_open_clip(tmp_path):
    import open_clip

    register_glyph_clip()
    torch.manual_seed(0)
    model = open_clip.create_model(GLYPH_CLIP).eval()
    path = tmp_path / "glyph_clip.pt"
    torch.save(model.state_dict(), path)
    encoder = ClipEncoder(GLYPH_CLIP, str(path), cache_dir=tmp_path / "cache")
    with torch.no_grad():
        expected = model.encode_text(open_clip.get_tokenizer(GLYPH_CLIP)(["the purple F"]))
    assert torch.allclose(encoder.encode(["the purple F"])[0], (expected / expected.norm())[0], atol=1e-6)
    assert encoder.identity.startswith(f"clip:{GLYPH_CLIP}:file sha256 ")
    with pytest.raises(SeeppError, match="neither a checkpoint file nor an open_clip tag"):
        ClipEncoder(GLYPH_CLIP, str(tmp_path / "missing.pt"))


def test_a_tiny_glyph_clip_pretraining_run_learns_and_loads_through_open_clip(tmp_path):
    from seepp.core.params import GlyphClipParams
    from seepp.text.glyph_clip import GLYPH_CLIP_FILE, pretrain_glyph_clip

    params = GlyphClipParams(seed=0, steps=40, batch_size=48, learning_rate=2e-3, eval_images=8, pool_size=96,
                             refresh=8)
    summary = pretrain_glyph_clip(params, tmp_path, show_progress=False)
    assert summary["final_loss"] < summary["first_loss"] - 0.3
    encoder = ClipEncoder(GLYPH_CLIP, str(tmp_path / GLYPH_CLIP_FILE), cache_dir=None)
    assert encoder.encode(["the purple F", "the red M"]).shape == (2, encoder.dim)


def test_glyph_renders_and_scene_crops_carry_their_labels(ci_dataset):
    import numpy as np

    from seepp.data.manifest import read_frames
    from seepp.text.glyph_clip import ALL_COLORS, TRAIN_FONTS, glyph_batch, scene_crops

    images, labels, captions = glyph_batch(6, np.random.default_rng(0), TRAIN_FONTS, tuple(ALL_COLORS), 32)
    assert images.shape == (6, 3, 32, 32) and 0 <= images.min() and images.max() <= 1
    assert all(color in caption and f" {letter}" in caption for (color, letter), caption in zip(labels, captions))
    _, test = train_test(read_videos(ci_dataset).to_pylist(), "random")
    crops = scene_crops(read_frames(ci_dataset), test)
    assert crops["off_board"][0].shape == (6 * len(test), 3, 16, 16)
    on_board = crops["on_board"][1]
    words = ["".join(letter for _, letter in on_board[4 * k:4 * k + 4]) for k in range(len(test))]
    assert words == [v["word"] for v in test]


@pytest.mark.slow
def test_embed_cli_prints_the_nearest_objects(tmp_path):
    import json

    from .conftest import REPO

    (tmp_path / "encoder.json").write_text(json.dumps({"name": "minilm"}))
    result = subprocess.run([sys.executable, "-m", "seepp.cli", "embed", "the purple F", "--encoder", str(tmp_path),
                             "--json", "--top", "3"], capture_output=True, text=True, cwd=REPO, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    nearest = json.loads(result.stdout)["nearest"]
    assert len(nearest) == 3 and nearest[0]["object"] == "the purple F" and nearest[0]["similarity"] > 0.99
    missing = subprocess.run([sys.executable, "-m", "seepp.cli", "embed", "the purple F",
                              "--encoder", str(tmp_path / "no")],
                             capture_output=True, text=True, cwd=REPO, check=False)
    assert missing.returncode == 2 and "dvc repro text_encoder" in missing.stderr
