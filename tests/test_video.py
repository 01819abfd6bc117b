"""The video models on the ci dataset's real frames: overfitting, imagining, conditioning, resuming, DDP."""

import os
import random
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch

from seepp.core.errors import SeeppError
from seepp.core.grammar import CSMLabel, parse_action
from seepp.core.params import VideoParams, check_params
from seepp.core.registry import MODELS
from seepp.text.encoders import OneHotEncoder
from seepp.video.conditioning import Conditioner, constituent_phrases
from seepp.video.data import read_sequences, to_float
from seepp.video.imagine import VideoPredictor, imagine
from seepp.video.model import VideoModel, build_model
from seepp.video.held_out import hold_out, loss_curve
from seepp.video.inputs import CopySupervision, StepVectors, model_config
from seepp.video.train import train_video

from .conftest import REPO


class WordVectors(OneHotEncoder):
    """A stand-in text encoder (ECSM's tests need no CLIP): a fixed random vector per distinct text."""

    def __init__(self):
        super().__init__([])
        self.dim, self.identity = 12, "test-words"

    def _encode(self, texts):
        return torch.stack([torch.randn(self.dim, generator=torch.Generator().manual_seed(sum(map(ord, t))))
                            for t in texts])


def conditioner_for(kind, train):
    if MODELS[kind][0] == "text_encoder":
        return Conditioner(kind, WordVectors())
    return Conditioner.build(kind, train)


def tiny(ci_params, kind, **changes) -> VideoParams:
    return replace(check_params({**ci_params, "model": kind}).video, **changes)


def test_sequences_are_the_keyframes_and_their_actions(ci_video):
    data, video = ci_video["data"], ci_video["train"][0]
    assert data.frames.shape[1:] == (5, 3, 64, 64) and data.frames.dtype == torch.uint8
    assert data.labels[0] == [CSMLabel(**label) for label in video["plan_csm"]]
    dense = read_sequences(ci_video["frames"], ci_video["train"][:2], "dense")
    per_action = (dense.frames.shape[1] - 1) // 4
    assert dense.frames.shape[1] == video["n_frames"]
    assert dense.labels[0][per_action - 1] == data.labels[0][0] and dense.labels[0][per_action] == data.labels[0][1]
    # a dense sequence's keyframes are the keyframe sequence's frames
    assert torch.equal(dense.frames[0, per_action], data.frames[0, 1])


@pytest.mark.parametrize("kind", list(MODELS))
def test_each_model_overfits_one_batch(ci_video, kind):
    torch.manual_seed(0)
    conditioner = conditioner_for(kind, ci_video["train"])
    params = tiny(ci_video["params"], kind)
    model = build_model(model_config(params, conditioner))
    data = ci_video["data"]
    videos = torch.arange(4)
    frames, vectors = to_float(data.frames[videos]), StepVectors(conditioner, data)(videos)
    extra = {}
    if kind == "ecsm_copy":
        frames, extra = CopySupervision(params, data, conditioner)(frames, videos, 0)
    optimizer = torch.optim.Adam(model.parameters(), lr=2e-3)
    losses = []
    for _ in range(60):
        out = model(frames, vectors, **extra)
        optimizer.zero_grad()
        out["loss"].backward()
        optimizer.step()
        # ecsm_copy's pixels start right (a copy along the simulator's geometry): what it learns first is where to look
        losses.append(out["loss" if kind == "ecsm_copy" else "mse"].item())
    assert losses[-1] < 0.3 * losses[0]


def test_csm_zero_vector_for_an_unseen_letter_reaches_the_model(ci_video):
    conditioner = Conditioner.build("csm", ci_video["train"])
    known = CSMLabel(**ci_video["train"][0]["plan_csm"][0])
    dictionary = conditioner.encoder.index
    unseen_object = next(f"{c} {x}" for x in "QXJZ" for c in ("red", "blue") if f"{c} {x}" not in dictionary)
    unseen = CSMLabel(known.verb, unseen_object, known.relation, known.reference)
    vectors = conditioner.vectors(conditioner.texts("", [known, unseen]))
    assert vectors[1, 1].abs().sum() == 0 and vectors[0, 1].sum() == 1  # the object role
    assert torch.equal(vectors[0, [0, 2, 3]], vectors[1, [0, 2, 3]])
    model = VideoModel(model_config(tiny(ci_video["params"], "csm"), conditioner)).eval()
    features = torch.randn(2, model.config.g_dim)
    gated = model.concepts.gates(vectors)
    assert gated[1, 1].abs().sum() == 0  # no slot opens for the unseen concept
    # and so the object role's composed concept is Phi's bias alone, whatever the frame
    composed = model.concepts(features, vectors[1:].expand(2, -1, -1))
    dim = model.config.concept_dim
    assert torch.allclose(composed[0, dim:2 * dim], model.concepts.phi[1].bias)
    assert torch.allclose(composed[1, dim:2 * dim], model.concepts.phi[1].bias)


def test_ecsm_phrases_follow_the_instruction():
    label = parse_action("Pick and place the purple F on the left of the green R").csm
    assert constituent_phrases(label) == ("pick and place", "the purple F", "on the left of", "the green R")
    label = parse_action("Pick and place the red A on the leftmost quarter of the board").csm
    assert constituent_phrases(label) == ("pick and place", "the red A", "on the leftmost quarter of", "the board")


@pytest.fixture(scope="module")
def trained(ci_video, tmp_path_factory, monkeypatch_module):
    """A tiny CSM and a tiny SVG-LP trained by the stage's loop, the CSM one tracked in MLflow."""
    from seepp.core.tracking import tracked_run

    root = tmp_path_factory.mktemp("video")
    monkeypatch_module.setenv("SEEPP_MLFLOW_URI", f"sqlite:///{root / 'mlflow.db'}")
    out = {}
    for kind in ("csm", "svg_lp"):
        params = tiny(ci_video["params"], kind, epochs=2)
        with tracked_run("train", {"model": kind}) as run:
            summary = train_video(params, ci_video["data"], Conditioner.build(kind, ci_video["train"]),
                                  root / kind, run, show_progress=False, resume_dir=root / "resume",
                                  held_out=ci_video["test_data"] if kind == "csm" else None)
        out[kind] = {"dir": root / kind, "summary": summary, "run_id": run.run_id, "client": run.client}
    out["resume"] = root / "resume"
    return out


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as patch:
        yield patch


def test_training_run_writes_a_model_that_imagines(ci_video, trained):
    data = ci_video["data"]
    summary = trained["csm"]["summary"]
    assert summary["steps"] == 2 * (len(data) // 8) and len(summary["history"]) == summary["steps"]
    assert not any(trained["resume"].iterdir())  # a finished run leaves no checkpoint behind
    predictor = VideoPredictor(trained["csm"]["dir"])
    video = ci_video["test"][0]
    plan = [parse_action(text) for text in video["plan"]]
    first = read_sequences(ci_video["frames"], [video], "keyframe").frames[0, 0].permute(1, 2, 0).numpy()
    frames = imagine(predictor, first, video["task"], plan, n_samples=3, seed=1)
    assert frames.shape == (3, 5, 64, 64, 3) and frames.dtype == np.uint8
    assert np.array_equal(frames[:, 0], np.broadcast_to(first, (3, 64, 64, 3)))
    assert frames[:, 1:].std() > 1  # not a blank
    again = imagine(predictor, first, video["task"], plan, n_samples=3, seed=1)
    assert np.array_equal(frames, again)  # a seed fixes the samples
    with pytest.raises(SeeppError, match="plan"):
        imagine(predictor, first, video["task"], None)


def test_dense_mode_trains_and_imagines_every_frame(ci_video, tmp_path):
    train = ci_video["train"][:8]
    data = read_sequences(ci_video["frames"], train, "dense")
    params = tiny(ci_video["params"], "csm", mode="dense", epochs=1)
    summary = train_video(params, data, Conditioner.build("csm", train), tmp_path / "video", show_progress=False,
                          resume_dir=tmp_path / "resume")
    assert summary["mode"] == "dense" and summary["steps"] == 1
    predictor = VideoPredictor(tmp_path / "video")
    assert predictor.steps_per_action == (data.frames.shape[1] - 1) // 4 > 1
    plan = [parse_action(text) for text in train[0]["plan"]]
    first = data.frames[0, 0].permute(1, 2, 0).numpy()
    frames = imagine(predictor, first, train[0]["task"], plan)
    assert frames.shape == (1, data.frames.shape[1], 64, 64, 3)


def test_ecsm_keeps_its_phrase_vectors_and_loads_without_open_clip(ci_video, tmp_path):
    """A trained ECSM is told phrases from a closed set: the checkpoint keeps each phrase's CLIP
    vector, so loading it (`seepp spell`, `imagine`) skips open_clip's seconds of imports, and
    imagines exactly what the encoder's vectors would."""
    import open_clip

    from seepp.text.encoders import GLYPH_CLIP, register_glyph_clip

    register_glyph_clip()
    torch.manual_seed(0)
    weights = tmp_path / "glyph_clip.pt"
    torch.save(open_clip.create_model(GLYPH_CLIP).state_dict(), weights)
    train = ci_video["train"][:8]
    conditioner = Conditioner.build("ecsm", train, {"name": "clip", "model": GLYPH_CLIP, "pretrained": str(weights)})
    params = tiny(ci_video["params"], "ecsm", epochs=1)
    train_video(params, read_sequences(ci_video["frames"], train, "keyframe"), conditioner, tmp_path / "video",
                show_progress=False, resume_dir=tmp_path / "resume")
    video = ci_video["test"][0]
    probe = f"""
import sys, numpy as np
from seepp.core.grammar import parse_action
from seepp.video.imagine import VideoPredictor, imagine
predictor = VideoPredictor({str(tmp_path / "video")!r})
assert "open_clip" not in sys.modules, "loading imported open_clip"
plan = [parse_action(text) for text in {video["plan"]!r}]
np.save({str(tmp_path / "frames.npy")!r}, imagine(predictor, np.load({str(tmp_path / "first.npy")!r}), {video["task"]!r}, plan, 2, 3))
"""
    first = read_sequences(ci_video["frames"], [video], "keyframe").frames[0, 0].permute(1, 2, 0).numpy()
    np.save(tmp_path / "first.npy", first)
    subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, timeout=300)
    loaded, told_by_encoder = VideoPredictor(tmp_path / "video"), VideoPredictor(tmp_path / "video")
    told_by_encoder.conditioner = conditioner
    plan = [parse_action(text) for text in video["plan"]]
    assert np.array_equal(np.load(tmp_path / "frames.npy"), imagine(told_by_encoder, first, video["task"], plan, 2, 3))
    label = CSMLabel("pick_place", "pink Q", "left_of", "board")  # a color the grammar lacks
    with pytest.raises(SeeppError, match="none of the 164 phrases"):
        loaded.conditioner.vectors(loaded.conditioner.texts("", [label]))


def test_each_epoch_logs_a_sample_gif_to_mlflow(trained):
    client, run_id = trained["csm"]["client"], trained["csm"]["run_id"]
    gifs = [a.path for a in client.list_artifacts(run_id, "samples")]
    assert gifs == ["samples/epoch_001.gif", "samples/epoch_002.gif"]
    losses = client.get_metric_history(run_id, "mse")
    assert len(losses) == trained["csm"]["summary"]["steps"]
    held = client.get_metric_history(run_id, "held_out_rollout_mse")
    assert [m.step for m in held] == [row["step"] for row in trained["csm"]["summary"]["held_out_history"]]


def test_held_out_videos_are_scored_each_epoch_beside_copying_frames(ci_video, trained):
    summary, test = trained["csm"]["summary"], ci_video["test_data"]
    assert summary["held_out"]["videos"] == len(test) and summary["held_out"]["epoch"] == 2
    assert [row["epoch"] for row in summary["held_out_history"]] == [1, 2]
    frames = test.frames.float() / 255
    copy_initial = ((frames[:, :1] - frames[:, 1:]) ** 2).mean().item()
    assert summary["held_out"]["copy_initial_mse"] == pytest.approx(copy_initial, abs=1e-6) and copy_initial > 0
    assert summary["held_out"]["rollout_mse"] > 0 and summary["held_out"]["loss"] > 0
    assert "held_out" not in trained["svg_lp"]["summary"]  # none given, none scored
    rows = loss_curve(summary["history"], summary["held_out_history"], summary["steps"] // summary["epochs"])
    assert [r["epoch"] for r in rows] == [1, 2] and rows[-1]["held_out_rollout_mse"] == summary["held_out"]["rollout_mse"]


def test_scoring_held_out_videos_leaves_the_training_unchanged(ci_video, tmp_path):
    params, data = tiny(ci_video["params"], "svg_lp", epochs=2), ci_video["data"]
    conditioner = Conditioner.build("svg_lp", ci_video["train"])
    plain = train_video(params, data, conditioner, tmp_path / "a", show_progress=False, resume_dir=tmp_path / "r")
    scored = train_video(params, data, conditioner, tmp_path / "b", show_progress=False, resume_dir=tmp_path / "r",
                         held_out=ci_video["test_data"])
    assert plain["history"] == scored["history"]  # its own generators: the training's noise is untouched
    assert (tmp_path / "a" / "video.pt").read_bytes() == (tmp_path / "b" / "video.pt").read_bytes()


def test_held_out_videos_are_drawn_from_the_seed_and_never_trained_on(ci_video):
    train = ci_video["train"]
    fit, held = hold_out(train, 4, seed=0)
    assert len(held) == 4 and len(fit) == len(train) - 4
    assert not {v["video_id"] for v in fit} & {v["video_id"] for v in held}
    assert hold_out(train, 4, seed=0) == (fit, held) and hold_out(train, 4, seed=1)[1] != held
    assert hold_out(train, 0, seed=0) == (train, [])
    with pytest.raises(SeeppError, match="held_out"):
        hold_out(train, len(train), seed=0)


def _seepp(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "seepp.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, check=False)


@pytest.mark.slow
def test_imagine_command(ci_dataset, ci_video, trained, tmp_path):
    from PIL import Image

    video = ci_video["test"][0]
    gif = tmp_path / "out.gif"
    result = _seepp("imagine", video["task"], "--scene", video["video_id"], "--out", gif, "--frames", tmp_path / "png",
                    "--samples", 2, "--model", trained["svg_lp"]["dir"], "--manifests", ci_dataset)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "ground truth beside" in result.stdout
    with Image.open(gif) as image:
        assert image.n_frames == 5 and image.size[0] == 3 * 128  # truth and 2 samples side by side
    assert len(list((tmp_path / "png").glob("sample*_*.png"))) == 2 * 5
    fresh = _seepp("imagine", "Spell the word MATE", "--seed", 3, "--out", tmp_path / "fresh.gif",
                   "--model", trained["svg_lp"]["dir"])
    assert fresh.returncode == 0, fresh.stderr[-2000:]
    assert (tmp_path / "fresh.gif").is_file()
    bad = {
        "outside the grammar": ("Spell the word MAT3", "--seed", 1),
        "unknown video": (video["task"], "--scene", "v99999", "--manifests", ci_dataset),
        "no scene": (video["task"],),
    }
    for why, args in bad.items():
        failed = _seepp("imagine", *args, "--out", tmp_path / "bad.gif", "--model", trained["svg_lp"]["dir"])
        assert failed.returncode == 2 and "Traceback" not in failed.stderr, why
        assert len(failed.stderr.strip().splitlines()) == 1, (why, failed.stderr)
    no_model = _seepp("imagine", video["task"], "--seed", 1, "--model", tmp_path / "none")
    assert no_model.returncode == 2 and "dvc repro train" in no_model.stderr
    no_planner = _seepp("imagine", video["task"], "--seed", 1, "--out", tmp_path / "x.gif",
                        "--model", trained["csm"]["dir"], "--planner", tmp_path / "none")
    assert no_planner.returncode == 2 and "dvc repro planner_train" in no_planner.stderr
    assert not (tmp_path / "bad.gif").exists() and not (tmp_path / "x.gif").exists()


def test_training_on_the_cpu_runs_deterministic_algorithms_and_restores_the_setting(ci_video, tmp_path, monkeypatch):
    seen = []
    step = torch.optim.AdamW.step
    monkeypatch.setattr(torch.optim.AdamW, "step", lambda self, *a, **k: (seen.append(
        torch.are_deterministic_algorithms_enabled()), step(self, *a, **k))[1])
    params = tiny(ci_video["params"], "ecsm_copy", epochs=2)
    train_video(params, ci_video["data"], conditioner_for("ecsm_copy", ci_video["train"]),
                tmp_path / "model", show_progress=False, resume_dir=tmp_path / "resume", stop_after=2)
    assert seen == [True, True] and not torch.are_deterministic_algorithms_enabled()


def test_the_training_draw_is_train_seed_and_null_is_the_seed(ci_video, tmp_path):
    """A few ecsm_copy steps (its pasted letters drawn too): train_seed null trains as train_seed = seed, to
    the bit; another train_seed draws other weights, batches and pastes."""
    def weights(**changes):
        out = tmp_path / str(changes)
        params = replace(tiny(ci_video["params"], "ecsm_copy", epochs=1), **changes)
        train_video(params, ci_video["data"], conditioner_for("ecsm_copy", ci_video["train"]), out,
                    show_progress=False, resume_dir=tmp_path / "resume")
        return torch.load(out / "video.pt", weights_only=True)["state_dict"]

    null, same, other = weights(train_seed=None), weights(train_seed=0), weights(train_seed=1)
    assert ci_video["params"]["seed"] == 0
    assert all(torch.equal(null[k], same[k]) for k in null)
    assert not all(torch.equal(null[k], other[k]) for k in null)


@pytest.mark.slow
def test_resume_after_a_kill_restores_step_and_optimizer(ci_video, tmp_path):
    data = ci_video["data"]
    params = tiny(ci_video["params"], "ecsm", epochs=3, checkpoint_every=2)
    conditioner = conditioner_for("ecsm", ci_video["train"])
    whole = train_video(params, data, conditioner, tmp_path / "whole", show_progress=False,
                        resume_dir=tmp_path / "r1")
    assert train_video(params, data, conditioner, tmp_path / "split", show_progress=False,
                       resume_dir=tmp_path / "r2", stop_after=5) == {}  # "killed" after step 5
    (checkpoint,) = (tmp_path / "r2").glob("*/last.pt")
    saved = torch.load(checkpoint, weights_only=True)
    assert saved["step"] == 4 and saved["optimizer"]["state"]  # the last checkpoint before the kill
    resumed = train_video(params, data, conditioner, tmp_path / "split", show_progress=False,
                          resume_dir=tmp_path / "r2")
    assert [h[0] for h in resumed["history"]] == list(range(1, whole["steps"] + 1))
    assert sum(resumed["history"], []) == pytest.approx(sum(whole["history"], []))  # the same losses
    a = torch.load(tmp_path / "whole" / "video.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "split" / "video.pt", weights_only=True)["state_dict"]
    assert all(torch.allclose(a[k].float(), b[k].float()) for k in a)


@pytest.mark.slow
def _readable(path) -> bool:
    try:
        torch.load(path, weights_only=True)
    except Exception:  # noqa: BLE001 - any failure to read is the finding
        return False
    return True


def test_a_killed_training_process_resumes_where_its_checkpoint_left_off(ci_dataset, tmp_path):
    """SIGKILL a real training process at a random point once it has checkpointed (checkpoints are
    written whole, then renamed, so any point leaves a readable one); run it again to the end."""
    import signal
    import time

    script = tmp_path / "train.py"
    script.write_text(TRAIN_SCRIPT.format(repo=REPO, epochs=40, model="svg_lp"))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    command = [sys.executable, str(script), str(ci_dataset), str(tmp_path / "out")]
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not list((tmp_path / "out" / "resume").glob("*/last.pt")) and time.monotonic() < deadline:
        time.sleep(0.2)
    delay = random.uniform(0, 1.5)  # a random point after the first checkpoint: mid-step, or mid-save
    time.sleep(delay)
    process.send_signal(signal.SIGKILL)
    process.wait()
    (checkpoint,) = (tmp_path / "out" / "resume").glob("*/last.*")  # last.pt, or none if cut mid-save
    if checkpoint.name != "last.pt" or not _readable(checkpoint):
        pytest.fail(f"killed {delay:.2f} s after the first checkpoint, it left {checkpoint.name} unreadable")
    step = torch.load(checkpoint, weights_only=True)["step"]
    assert step > 0 and not (tmp_path / "out" / "video.pt").exists()
    again = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600, check=True)
    state = torch.load(tmp_path / "out" / "video.pt", weights_only=True)
    assert state["steps"] > state["resumed_from"] >= step  # it went on from a checkpoint, not from scratch
    assert f"resuming from step {state['resumed_from']} " in again.stdout, f"killed {delay:.2f} s after a checkpoint"
    assert [h[0] for h in state["history"]] == list(range(1, state["steps"] + 1))  # no step lost or repeated


@pytest.mark.slow
def test_two_gloo_processes_train_as_one(ci_dataset, ci_params, tmp_path):
    """torchrun --nproc_per_node 2 on the stage's own loop, against one process."""
    script = tmp_path / "ddp.py"
    script.write_text(TRAIN_SCRIPT.format(repo=REPO, epochs=1, model="csm"))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    runs = {}
    for n in (1, 2):
        out = tmp_path / f"n{n}"
        subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", str(n),
                        "--master_port", str(29500 + n), str(script), str(ci_dataset), str(out)],
                       check=True, env=env, capture_output=True, timeout=600)
        runs[n] = torch.load(out / "video.pt", weights_only=True)
    assert [runs[n]["processes"] for n in (1, 2)] == [1, 2]
    assert runs[2]["history"][-1][0] == runs[1]["history"][-1][0]  # the same steps
    first_1, first_2 = runs[1]["history"][0][1], runs[2]["history"][0][1]
    # the same init and global batch; each process normalizes its half batch with its own BatchNorm
    # statistics, so even the first loss differs by more than float noise (1.5e-4 on the ci data)
    assert first_2 == pytest.approx(first_1, rel=1e-3)
    last_1, last_2 = runs[1]["history"][-1][1], runs[2]["history"][-1][1]
    assert last_2 == pytest.approx(last_1, rel=0.02)  # apart only by BatchNorm statistics, kept per process


TRAIN_SCRIPT = '''
import sys
from dataclasses import replace
from pathlib import Path
import torch, yaml
from seepp.data.manifest import read_frames, read_videos
from seepp.data.splits import train_test
from seepp.video.conditioning import Conditioner
from seepp.video.data import read_sequences
from seepp.video.train import train_video
from seepp.core.params import check_params
manifests, out = Path(sys.argv[1]), Path(sys.argv[2])
def merged(base, overrides):
    out = dict(base)
    for key, value in overrides.items():
        out[key] = merged(out.get(key, {{}}), value) if isinstance(value, dict) else value
    return out
params = merged(yaml.safe_load(open("{repo}/params.yaml")), yaml.safe_load(open("{repo}/profiles/ci.yaml")))
train, _ = train_test(read_videos(manifests).to_pylist(), "random")
video = replace(check_params({{**params, "model": "{model}"}}).video, epochs={epochs}, checkpoint_every=1)
summary = train_video(video, read_sequences(read_frames(manifests), train, "keyframe"),
                      Conditioner.build("{model}", train), out, show_progress=False, resume_dir=out / "resume")
if summary:
    state = torch.load(out / "video.pt", weights_only=True)
    torch.save({{"history": summary["history"], "processes": summary["processes"], "steps": summary["steps"],
                "resumed_from": summary["resumed_from"], "state_dict": state["state_dict"]}}, out / "video.pt")
'''
