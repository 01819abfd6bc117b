"""The evaluation's arithmetic against hand-computed values, and a whole pass on the ci dataset."""

import json
from dataclasses import replace

import numpy as np
import pytest

from seepp.core.grammar import Obj, parse_action
from seepp.core.params import check_params
from seepp.data.manifest import read_frames
from seepp.evaluation.image_metrics import ColorVideoVdp, Lpips, mse, psnr, ssim
from seepp.evaluation.plan_scores import final_letters, keyframe_counts, percentages, planned_boards
from seepp.evaluation.video import evaluate_model, summarize
from seepp.video.conditioning import Conditioner
from seepp.video.data import read_sequences
from seepp.video.imagine import VideoPredictor, imagine
from seepp.video.train import train_video

PLAN = [parse_action(text) for text in (
    "Pick and place the red M on the leftmost quarter of the board",
    "Pick and place the blue A on the right of the red M",
    "Pick and place the green T on the right of the blue A",
    "Pick and place the red E on the right of the green T",
)]


def test_identical_frames():
    frame = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    assert mse(frame, frame) == 0 and psnr(frame, frame) == 100.0 and ssim(frame, frame) == pytest.approx(1.0)


def test_a_known_shift():
    a = np.zeros((64, 64, 3), np.uint8)
    b = a + 51  # 0.2 in [0, 1]
    assert mse(a, b) == pytest.approx(0.04)
    assert psnr(a, b) == pytest.approx(10 * np.log10(1 / 0.04))
    noisy = np.clip(np.random.default_rng(1).normal(128, 40, (64, 64, 3)), 0, 255).astype(np.uint8)
    assert ssim(noisy, np.full_like(noisy, 128)) < 0.2


def test_cvvdp_scores_identical_videos_10_jod_and_a_distorted_one_less():
    rng = np.random.default_rng(0)
    video = rng.integers(0, 256, (5, 64, 64, 3), dtype=np.uint8)
    noisy = np.clip(video.astype(int) + rng.integers(-40, 40, video.shape), 0, 255).astype(np.uint8)
    vdp = ColorVideoVdp(frames_per_second=2)
    assert vdp(video, video) == pytest.approx(10.0, abs=1e-3)
    assert vdp(noisy, video) < 9.9


def test_lpips_is_na_without_alexnet_weights(tmp_path, monkeypatch):
    import torch

    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path))
    assert Lpips.load() is None
    per_video = [{"mse": np.array([0.1, 0.3]), "psnr": np.array([10.0, 5.0]), "ssim": np.array([0.5, 0.7]),
                  "lpips": np.array([np.nan, np.nan]), "cvvdp_jod": np.array([6.0, 8.0])}]
    summary = summarize(per_video)
    assert summary["mean_over_samples"]["lpips"] == "n/a" and summary["best_of_n"]["lpips"] == "n/a"
    assert summary["mean_over_samples"]["mse"] == pytest.approx(0.2) and summary["best_of_n"]["mse"] == 0.1
    assert summary["best_of_n"]["psnr"] == 10.0 and summary["best_of_n"]["ssim"] == 0.7
    assert summary["best_of_n"]["cvvdp_jod"] == 8.0


class _Planted:
    """A pickle that runs a command when unpickled whole (what torchvision's loader would do)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        import os

        return os.system, (f"touch {self.marker}",)


def test_lpips_reads_the_alexnet_weights_as_tensors_after_checking_their_hash(tmp_path, monkeypatch):
    import pickle

    import torch
    from torchvision.models import alexnet

    from seepp.core.errors import SeeppError
    from seepp.core.files import file_sha256
    from seepp.evaluation import image_metrics

    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path))
    (tmp_path / "checkpoints").mkdir()
    planted, marker = tmp_path / "checkpoints" / image_metrics.ALEXNET_WEIGHTS, tmp_path / "ran"
    planted.write_bytes(pickle.dumps(_Planted(marker)))
    with pytest.raises(SeeppError, match="SHA-256"):
        Lpips.load()
    # a planted file whose hash even matches the name's is refused by the weights-only loader
    named = tmp_path / "checkpoints" / f"alexnet-owt-{file_sha256(planted)[:8]}.pth"
    planted.rename(named)
    monkeypatch.setattr(image_metrics, "ALEXNET_WEIGHTS", named.name)
    with pytest.raises(SeeppError, match="not a readable checkpoint"):
        Lpips.load()
    assert not marker.exists()
    # real (here untrained) AlexNet weights: loaded into lpips' trunk, identical frames at distance 0
    weights = tmp_path / "alexnet.pth"
    torch.save(alexnet(weights=None).state_dict(), weights)
    real = weights.rename(tmp_path / "checkpoints" / f"alexnet-owt-{file_sha256(weights)[:8]}.pth")
    monkeypatch.setattr(image_metrics, "ALEXNET_WEIGHTS", real.name)
    metric = Lpips.load()
    frames = np.random.default_rng(0).integers(0, 255, (2, 64, 64, 3), dtype=np.uint8)
    assert metric(frames, frames) == pytest.approx([0, 0], abs=1e-6)
    trunk = torch.load(real, weights_only=True)
    assert torch.equal(metric.model.net.slice1[0].weight, trunk["features.0.weight"])


def test_plan_scores_by_hand():
    boards = planned_boards(PLAN)
    assert boards[0] == [Obj("red", "M"), None, None, None]
    assert boards[-1] == [Obj("red", "M"), Obj("blue", "A"), Obj("green", "T"), Obj("red", "E")]
    read = [(Obj("red", "M"), None, None, None),  # keyframe 1 right
            (Obj("red", "M"), Obj("red", "A"), None, None),  # A's color wrong
            (Obj("red", "N"), Obj("blue", "A"), Obj("green", "T"), None)]  # M read as N
    counts = keyframe_counts(read, PLAN[:3])
    assert counts == [{"slots": 1, "letter": 1, "color": 1, "both": 1},
                      {"slots": 2, "letter": 2, "color": 1, "both": 1},
                      {"slots": 3, "letter": 2, "color": 3, "both": 2}]
    assert percentages(counts) == {"slots": 6, "letter": 83.33, "color": 83.33, "both": 66.67}
    assert final_letters((Obj("red", "M"), None, Obj("blue", "T"), Obj("red", "E")), "MATE") == 3


@pytest.fixture(scope="module")
def tiny_csm(ci_dataset, ci_params, tmp_path_factory):
    from seepp.data.manifest import read_videos
    from seepp.data.splits import train_test

    train, test = train_test(read_videos(ci_dataset).to_pylist(), "random")
    frames = read_frames(ci_dataset)
    out = tmp_path_factory.mktemp("csm")
    params = replace(check_params({**ci_params, "model": "csm"}).video, epochs=2)
    train_video(params, read_sequences(frames, train, "keyframe"), Conditioner.build("csm", train), out,
                show_progress=False, resume_dir=out / "resume")
    return {"predictor": VideoPredictor(out), "train": train, "test": test, "frames": frames}


class TruthPlanner:
    """The planner's place in the pipeline, handing back each video's own plan."""

    def __init__(self, videos):
        self.plans = {v["word"]: [parse_action(t) for t in v["plan"]] for v in videos}

    def plan(self, word, scene, constrained=True):
        return [self.plans[word]]


def test_ocr_scores_of_ground_truth_keyframes_are_perfect(tiny_ocr):
    """The OCR measure on frames with known content: a training video's own keyframes."""
    video = tiny_ocr["train"][0]
    keyframes = read_sequences(tiny_ocr["frames"], [video], "keyframe").frames[0].permute(0, 2, 3, 1).numpy()
    readings = tiny_ocr["reader"].read(keyframes)
    plan = [parse_action(t) for t in video["plan"]]
    counts = keyframe_counts([r.board for r in readings[1:]], plan)
    assert percentages(counts) == {"slots": 10, "letter": 100.0, "color": 100.0, "both": 100.0}
    assert final_letters(readings[-1].board, video["word"]) == 4
    another = [parse_action(t) for t in tiny_ocr["train"][1]["plan"]]  # another video's plan: other objects
    assert percentages(keyframe_counts([r.board for r in readings[1:]], another))["both"] < 50


def test_an_evaluation_on_worker_processes_scores_as_one(tiny_csm, tiny_ocr):
    """Each test video on its own forked worker (one thread each, as here): the same metrics and samples."""
    import torch

    test = tiny_csm["test"][:3]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a worker's convolutions on one thread: the same sums, to the bit
    try:
        alone, workers = (evaluate_model(tiny_csm["predictor"], tiny_ocr["reader"], TruthPlanner(test), test,
                                         tiny_csm["frames"], n_samples=2, seed=0, lpips=None, workers=n)
                          for n in (1, 2))
    finally:
        torch.set_num_threads(threads)
    assert workers[:2] == alone[:2]
    assert [s["video_id"] for s in workers[2]] == [v["video_id"] for v in test]
    for a, b in zip(alone[2], workers[2]):
        assert (a["imagined"] == b["imagined"]).all()


def test_a_whole_evaluation_pass(tiny_csm, tiny_ocr, monkeypatch):
    import seepp.evaluation.video as evaluation

    imagined_plans = []  # each distinct plan of a video is imagined once: here every feed writes the true plan
    monkeypatch.setattr(evaluation, "imagine", lambda *args: imagined_plans.append(args[3]) or imagine(*args))
    test = tiny_csm["test"][:2]
    worst = []
    metrics, curve, samples = evaluate_model(tiny_csm["predictor"], tiny_ocr["reader"], TruthPlanner(test), test,
                                             tiny_csm["frames"], n_samples=2, seed=0, lpips=None, worst=worst)
    image = metrics["image_vs_truth"]
    assert [row["frame"] for row in image["per_frame"]] == [1, 2, 3, 4]
    for name in ("mse", "psnr", "ssim", "cvvdp_jod"):
        mean, best = image["mean_over_samples"][name], image["best_of_n"][name]
        assert isinstance(mean, float) and (best >= mean if name != "mse" else best <= mean)
    assert image["mean_over_samples"]["lpips"] == "n/a"
    assert metrics["ocr_vs_plan"]["all_keyframes"]["slots"] == 2 * 2 * (1 + 2 + 3 + 4)
    # the curve and the final-frame letters, recounted here from what the OCR reads in each imagined sample
    counts, finals = [], []
    for i, video in enumerate(test):
        truth = read_sequences(tiny_csm["frames"], [video], "keyframe").frames[0].permute(0, 2, 3, 1).numpy()
        plan = [parse_action(text) for text in video["plan"]]
        for sample in imagine(tiny_csm["predictor"], truth[0], video["task"], plan, 2, i):
            readings = tiny_ocr["reader"].read(sample)
            counts.append(keyframe_counts([r.board for r in readings[1:]], plan))
            finals.append(final_letters(readings[-1].board, video["word"]))
    assert curve == [{"keyframe": k + 1, **{key: percentages([c[k] for c in counts])[key]
                                            for key in ("letter", "color", "both")}} for k in range(4)]
    assert metrics["final_frame_letter"]["accuracy"] == round(100 * sum(finals) / (4 * len(finals)), 2)
    # the do-nothing baseline: the initial frame throughout, scored the same two ways
    baseline = metrics["copy_initial"]
    ssims = [np.mean([ssim(truth[0], truth[t]) for t in range(1, 5)]) for truth in
             (read_sequences(tiny_csm["frames"], [v], "keyframe").frames[0].permute(0, 2, 3, 1).numpy() for v in test)]
    assert baseline["image_vs_truth"]["mean_over_samples"]["ssim"] == round(float(np.mean(ssims)), 5)
    assert baseline["per_keyframe"][-1]["both"] == 0.0  # the initial board holds none of the planned letters
    # the other feeds: a planner that always hands back the true plan makes them equal to the headline
    assert set(metrics["pipelines"]) == {"free_true_objects", "constrained_read_objects"}
    for pipeline in metrics["pipelines"].values():
        assert pipeline["per_keyframe"] == metrics["ocr_vs_plan"]["per_keyframe"]
    assert len(samples) == 2 and samples[0]["imagined"].shape == (5, 64, 64, 3)
    assert imagined_plans == [[parse_action(text) for text in video["plan"]] for video in test]
    # the failure page's worst boards: the videos not read all right, worst first, with the pictured sample's
    # own reading (the OCR's: no judge here) and the per-video counts the paired bootstrap resamples
    rows = {row["video_id"]: row["ocr"] for row in metrics["per_video"]}
    wrong = [v["video_id"] for v in test if rows[v["video_id"]]["hits"] < rows[v["video_id"]]["slots"]]
    assert sorted(b["video_id"] for b in worst) == sorted(wrong)
    assert [b["hits"] / b["slots"] for b in worst] == sorted(b["hits"] / b["slots"] for b in worst)
    for board in worst:
        i = [v["video_id"] for v in test].index(board["video_id"])
        assert (board["hits"], board["slots"]) == (rows[board["video_id"]]["hits"], rows[board["video_id"]]["slots"])
        truth = read_sequences(tiny_csm["frames"], [test[i]], "keyframe").frames[0].permute(0, 2, 3, 1).numpy()
        first = imagine(tiny_csm["predictor"], truth[0], test[i]["task"], [parse_action(t) for t in test[i]["plan"]], 2, i)[0]
        assert (board["truth"] == truth[-1]).all() and (board["imagined"] == first[-1]).all()
        # read among the evaluation's batch there, alone here: a confidence may differ in its last (4th) place
        read, alone = dict(board["read"]), tiny_ocr["reader"].read(first[-1:])[0].to_json()
        assert read.pop("slot_confidence") == pytest.approx(alone.pop("slot_confidence"), abs=2e-4)
        assert read == alone


class SloppyPlanner(TruthPlanner):
    """Free decoding that places the first letter twice: a plan that parses but cannot be done."""

    def plan(self, word, scene, constrained=True):
        (plan,) = super().plan(word, scene)
        return [plan] if constrained else [[plan[0], *plan[:3]]]


def test_a_free_plan_that_cannot_be_done_is_counted_as_a_failure(tiny_csm, tiny_ocr):
    """No board to score along its curve, but the final board counts every test item: its slots are wrong.
    The judge here is the OCR itself, so the two readers must agree on every slot."""
    test = tiny_csm["test"][:2]
    metrics, _, _ = evaluate_model(tiny_csm["predictor"], tiny_ocr["reader"], SloppyPlanner(test), test,
                                   tiny_csm["frames"], n_samples=1, seed=0, lpips=None, judge=tiny_ocr["reader"])
    free = metrics["pipelines"]["free_true_objects"]
    assert free["plans_not_executable"] == 2 and free["per_keyframe"] == "n/a"
    assert free["final_board"]["by_judge"] == {"slots": 8, "failed_slots": 8, "letter": 0.0, "color": 0.0,
                                               "both": 0.0}
    headline = metrics["ocr_vs_plan"]
    assert headline["plans_not_executable"] == 0 and isinstance(headline["per_keyframe"], list)
    board = headline["final_board"]
    assert board["by_judge"] == board["by_ocr"] and board["by_judge"]["slots"] == 8
    assert board["by_judge"]["both"] == headline["per_keyframe"][-1]["both"]
    assert board["by_judge_per_keyframe"] == headline["per_keyframe"]
    assert board["readers_agree"] == {"slots": 8, "percent": 100.0}
    assert set(metrics["readers"]["ground_truth_final"]) == {"by_ocr", "by_judge"}


def test_dense_mode_scores_every_frame_and_reads_the_keyframes(tiny_ocr, monkeypatch):
    """A dense model that imagines the ground truth exactly: every frame's error is 0, and the OCR,
    reading only the keyframes among the dense frames, finds each planned letter and color."""
    from types import SimpleNamespace

    import seepp.evaluation.video as evaluation

    test = tiny_ocr["train"][:2]  # videos the tiny OCR reads well: this checks which frames it is shown
    truth = read_sequences(tiny_ocr["frames"], test, "dense").frames.permute(0, 1, 3, 4, 2).numpy()
    by_task = {video["task"]: frames for video, frames in zip(test, truth)}
    monkeypatch.setattr(evaluation, "imagine",
                        lambda predictor, first, task, plan, n, seed: np.stack([by_task[task]] * n))
    steps = (truth.shape[1] - 1) // 4
    oracle = SimpleNamespace(mode="dense", steps_per_action=steps, needs_plan=True)
    metrics, curve, samples = evaluate_model(oracle, tiny_ocr["reader"], TruthPlanner(test), test,
                                             tiny_ocr["frames"], n_samples=1, seed=0, lpips=None,
                                             judge=tiny_ocr["reader"])
    truth_read = {"slots": 8, "failed_slots": 0, "letter": 100.0, "color": 100.0, "both": 100.0}
    assert metrics["readers"]["ground_truth_final"]["by_judge"] == truth_read  # its ceiling on the true frames
    assert metrics["ocr_vs_plan"]["final_board"]["by_judge"] == truth_read  # the oracle imagines the truth
    image = metrics["image_vs_truth"]
    assert steps > 1 and [row["frame"] for row in image["per_frame"]] == list(range(1, 4 * steps + 1))
    assert image["mean_over_samples"]["mse"] == 0 and image["mean_over_samples"]["cvvdp_jod"] == pytest.approx(10)
    assert metrics["mode"] == "dense" and [row["keyframe"] for row in curve] == [1, 2, 3, 4]
    assert metrics["ocr_vs_plan"]["all_keyframes"] == {"slots": 2 * 10, "letter": 100.0, "color": 100.0,
                                                       "both": 100.0}
    assert metrics["final_frame_letter"]["accuracy"] == 100.0
    assert samples[0]["imagined"].shape == (4 * steps + 1, 64, 64, 3)


def test_the_showcase_keeps_the_truth_and_both_imaginings(tiny_csm, tiny_ocr, tmp_path):
    from seepp.evaluation.records import split_rows
    from seepp.evaluation.showcase import showcase_videos, write_showcase
    from seepp.video.imagine import imagine

    videos = tiny_csm["train"] + tiny_csm["test"]
    showcase = showcase_videos(videos, 1)
    assert [split for split, _ in showcase] == ["random", "unseen"]
    assert showcase[0][1] == min(tiny_csm["test"], key=lambda v: v["video_id"])
    write_showcase(tiny_csm["predictor"], TruthPlanner(videos), tiny_ocr["reader"], showcase, tiny_csm["frames"], 7,
                   tmp_path)
    index = json.loads((tmp_path / "showcase.json").read_text())
    assert [v["video_id"] for v in index["videos"]] == [v["video_id"] for _, v in showcase]
    video = showcase[0][1]
    assert index["videos"][0]["planner_plan"] == video["plan"] and index["videos"][0]["test_of"] == "random"
    rows = split_rows((tmp_path / f"{video['video_id']}.png").read_bytes())
    truth = read_sequences(tiny_csm["frames"], [video], "keyframe").frames[0].permute(0, 2, 3, 1).numpy()
    assert (rows["truth"] == truth).all()  # PNG is lossless
    imagined = imagine(tiny_csm["predictor"], truth[0], video["task"], [parse_action(t) for t in video["plan"]], 1, 7)
    assert (rows["truth_plan"] == imagined[0]).all() and (rows["planner_plan"] == imagined[0]).all()
    # the OCR's reading of each row's final board, as it reads those very frames
    read = index["videos"][0]["final_board_read"]
    assert list(read) == ["truth", "truth_plan", "planner_plan"]
    assert read["truth"] == tiny_ocr["reader"].read(truth[-1:])[0].to_json()
    assert read["truth_plan"] == tiny_ocr["reader"].read(imagined[0][-1:])[0].to_json() == read["planner_plan"]
