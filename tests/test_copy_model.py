"""ecsm_copy on the ci dataset's real frames: the copy along the simulator's geometry, the
finders after a tiny training run, the shape prior, imagining, resuming, its params."""

import copy
from dataclasses import replace

import numpy as np
import pytest
import torch

from seepp.core.errors import SeeppError
from seepp.core.grammar import COLORS, LETTERS, parse_action
from seepp.core.params import VideoParams, check_params
from seepp.nn.letter_pixels import color_distance, dilate, letter_mask, move_pixels
from seepp.evaluation.plan_scores import planned_boards
from seepp.video.conditioning import Conditioner
from seepp.video.copy_parts import PROPOSALS, angle_of, crop, wrap
from seepp.video.data import to_float
from seepp.video.glyph_prior import GlyphPaster, letter_pixels
from seepp.video.imagine import VideoPredictor, imagine, imagine_plans
from seepp.video.model import build_model
from seepp.video.scene_state import glyph_ids
from seepp.video.inputs import StepVectors, model_config
from seepp.video.train import train_video

from .test_video import WordVectors


def copy_params(ci_params, **copy_changes) -> VideoParams:
    params = check_params({**ci_params, "model": "ecsm_copy"}).video
    return replace(params, copy=replace(params.copy, **copy_changes))


def untrained_model(ci_params) -> torch.nn.Module:
    """ecsm_copy as the ci profile builds it, its weights drawn from seed 0 (its mask net adds nothing yet)."""
    torch.manual_seed(0)
    return build_model(model_config(copy_params(ci_params), Conditioner("ecsm_copy", WordVectors()))).eval()


def true_rollout(model, data) -> torch.Tensor:
    """Every video of `data` from its first keyframe, each step copied where the simulator says
    (z = 0): [N, 5, 3, 64, 64]."""
    state = data.scene_state()
    frames = [to_float(data.frames[:, 0])]
    rows = torch.arange(len(data))
    for t in range(4):
        moved = state.objects[rows, t, state.steps[:, t, 0]]
        target = state.slots[rows, state.steps[:, t, 1]]
        composite, held, placed = model.composite(frames[-1], moved[:, :2], target,
                                                  wrap(state.board_angle - moved[:, 2]))
        frames.append(model.fill(composite, frames[-1], held, placed, torch.zeros(len(data), model.config.z_dim)))
    return torch.stack(frames, 1)


def test_the_copy_along_the_simulators_geometry_reads_as_the_true_keyframes(ci_video, tiny_ocr):
    """The copy path alone (an untrained model: the color-distance mask, the fill adds nothing),
    fed the simulator's pick, place and turn, rolled out on its own frames for 4 steps."""
    torch.manual_seed(0)
    conditioner = Conditioner("ecsm_copy", WordVectors())
    model = build_model(model_config(copy_params(ci_video["params"]), conditioner)).eval()
    data = ci_video["data"]
    with torch.no_grad():
        copied = true_rollout(model, data)
    reader = tiny_ocr["reader"]
    boards = [board for video in ci_video["train"] for board in planned_boards([parse_action(a) for a in video["plan"]])]

    def read_right(frames: torch.Tensor) -> float:
        """The share of board slots the OCR reads as the simulator's board after that action."""
        return np.mean([a == b for r, board in zip(reader.read_tensor(frames.flatten(0, 1)), boards)
                        for a, b in zip(r.board, board)])

    assert read_right(copied[:, 1:]) >= 0.9  # the true keyframes: 1.0 (this OCR trained on them)
    # doing nothing (the first keyframe again) is right only on the slots still empty
    assert read_right(to_float(data.frames[:, :1]).expand(-1, 4, -1, -1, -1)) < 0.5
    mse = ((copied[:, 1:] - to_float(data.frames[:, 1:])) ** 2).mean()
    initial = ((to_float(data.frames[:, :1]) - to_float(data.frames[:, 1:])) ** 2).mean()
    assert mse < 0.5 * initial


def test_pasted_glyphs_are_letters_of_the_scenes_size_clear_of_the_scene(ci_video):
    data = ci_video["data"]
    state = data.scene_state()
    paster = GlyphPaster(64)
    assert paster.sprites.shape[:1] == (len(LETTERS),)
    # the sprite's ink spans about the letter's cap height (an H upright: its rows with ink)
    upright_h = paster.sprites[LETTERS.index("H"), 1, len(paster.angles) // 2]
    rows = (upright_h.max(1).values > 0.5).sum().item()
    assert abs(rows - letter_pixels(64)) <= 1.5
    frames = to_float(data.frames[:4])
    pasted, objects = paster.paste(frames, state.objects[:4], state.slots[:4], 2, torch.Generator().manual_seed(0))
    new = objects[:, :, 6:]
    assert (new[..., 3] >= 0).all()  # room was found
    assert torch.equal(new[:, 0], new[:, 4])  # the same letter, in the same place, in every keyframe
    for b in range(4):
        changed = (pasted[b] - frames[b]).abs().sum((0, 1)) > 0
        assert changed.any()
        distance = torch.cdist(new[b, 0, :, :2], state.objects[b].reshape(-1, 5)[:, :2]).min()
        assert distance > 8  # clear of every letter the video shows, wherever it is


@pytest.fixture(scope="module")
def trained_copy(ci_video, tmp_path_factory):
    """ecsm_copy trained by the stage's loop on the ci training videos, briefly."""
    root = tmp_path_factory.mktemp("copy")
    conditioner = Conditioner.build("ecsm_copy", ci_video["train"], {"name": "onehot"})
    params = copy_params(ci_video["params"], epochs=60)
    summary = train_video(params, ci_video["data"], conditioner, root / "model", show_progress=False,
                          resume_dir=root / "resume")
    return {"dir": root / "model", "summary": summary, "conditioner": conditioner}


def test_a_tiny_training_run_finds_the_named_letter_on_held_out_frames(ci_video, trained_copy):
    """Every letter of every held-out keyframe asked for by its phrase: found far more often
    than by picking one of the letters found at random."""
    model = VideoPredictor(trained_copy["dir"]).model
    data = ci_video["test_data"]
    state = data.scene_state()
    conditioner = trained_copy["conditioner"]
    table = conditioner.object_vectors()
    found = total = 0
    with torch.no_grad():
        for t in range(5):
            seen = model.see(to_float(data.frames[:, t]))
            size = seen.size
            objectness = seen.objectness.view(-1, 1, size, size)
            peaks = objectness == torch.nn.functional.max_pool2d(objectness, 3, 1, 1)
            candidates = torch.where(peaks.flatten(1), seen.objectness, -torch.inf).topk(PROPOSALS, 1).indices
            for i in range(state.objects.shape[2]):
                obj = state.objects[:, t, i]
                letter, color = obj[:, 3].long(), obj[:, 4].long()
                which = torch.arange(len(data))
                _, where, _ = model.best_match(seen, which, candidates, torch.stack([letter, color], 1),
                                               table[letter * 6 + color])
                found += ((where - obj[:, :2]).norm(dim=1) < 2).sum().item()
                total += len(data)
    assert found / total >= 0.4  # chance: 1 in 6 letters; 60 steps on 22 videos


def test_a_trained_copy_model_imagines_deterministically(ci_video, trained_copy):
    summary = trained_copy["summary"]
    assert summary["model"] == "ecsm_copy" and summary["epochs"] == 60
    predictor = VideoPredictor(trained_copy["dir"])
    video = ci_video["test"][0]
    plan = [parse_action(text) for text in video["plan"]]
    first = ci_video["test_data"].frames[0, 0].permute(1, 2, 0).numpy()
    frames = imagine(predictor, first, video["task"], plan, n_samples=2, seed=3)
    assert frames.shape == (2, 5, 64, 64, 3)
    assert np.array_equal(frames, imagine(predictor, first, video["task"], plan, n_samples=2, seed=3))
    # something moved onto the board at every step
    assert all(np.abs(frames[:, t + 1].astype(int) - frames[:, t]).sum() > 0 for t in range(4))


def test_imagining_reads_only_the_frame_and_the_instruction(ci_video, trained_copy, tiny_ocr, world):
    """The evaluation of ecsm_copy with the manifest's objects and board pose corrupted and the simulator
    holding another scene: the imagined frames and every image metric stay bit-identical, since a video
    model is given the first frame and the instruction alone."""
    from seepp.evaluation.video import evaluate_model
    from seepp.sim.scene import scene_for_seed

    from .test_evaluate import TruthPlanner

    predictor = VideoPredictor(trained_copy["dir"])
    test = ci_video["test"][:2]
    runs = []
    for corrupt in (False, True):
        videos = copy.deepcopy(test)
        if corrupt:
            scene = scene_for_seed("QUIZ", 5)
            world.build(scene.board, [(p.obj, p.pose) for p in scene.placements])
            for video in videos:
                video["objects"] = [{**o, "letter": "Q", "color": "red", "x": 0.0, "y": 0.0} for o in video["objects"]]
                video["board_pose"] = {"x": 9.0, "y": 9.0, "yaw": 1.0}
        runs.append(evaluate_model(predictor, tiny_ocr["reader"], TruthPlanner(test), videos, ci_video["frames"],
                                   n_samples=2, seed=0, lpips=None, judge=tiny_ocr["reader"]))
    (clean, _, clean_samples), (corrupted, _, corrupted_samples) = runs
    assert clean["image_vs_truth"] == corrupted["image_vs_truth"]
    assert clean["ocr_vs_plan"]["final_board"] == corrupted["ocr_vs_plan"]["final_board"]
    for a, b in zip(clean_samples, corrupted_samples):
        assert np.array_equal(a["imagined"], b["imagined"])


def test_rows_alike_are_planned_once_and_imagine_as_each_alone(ci_video, trained_copy, monkeypatch):
    """Two samples of one plan and another plan from one frame: the first step's finders run on
    2 rows, not 3, and every frame is what planning each row on its own gives."""
    predictor = VideoPredictor(trained_copy["dir"])
    video, other = ci_video["test"][0], ci_video["test"][1]
    plans = [[parse_action(text) for text in v["plan"]] for v in (video, video, other)]
    first = ci_video["test_data"].frames[0, 0].permute(1, 2, 0).numpy()
    model, rows = predictor.model, []
    plan_step = model.plan_step
    monkeypatch.setattr(model, "plan_step", lambda frame, *rest: rows.append(len(frame)) or plan_step(frame, *rest))
    frames = imagine_plans(predictor, first, video["task"], plans, seed=3)
    assert plans[0][0] != plans[2][0] and rows == [2, 3, 3, 3]
    every_row = lambda keys, dim, return_inverse: (keys, torch.arange(len(keys)))  # noqa: E731 (no row alike)
    monkeypatch.setattr(torch, "unique", every_row)
    alone = imagine_plans(predictor, first, video["task"], plans, seed=3)
    assert np.abs(frames.astype(int) - alone).max() <= 1  # the same up to rounding


@pytest.mark.slow
def test_resume_is_exact_for_the_copy_model(ci_video, tmp_path):
    data = ci_video["data"]
    params = replace(copy_params(ci_video["params"], epochs=3), checkpoint_every=2)
    conditioner = Conditioner("ecsm_copy", WordVectors())
    held = ci_video["test_data"]
    whole = train_video(params, data, conditioner, tmp_path / "whole", show_progress=False, resume_dir=tmp_path / "r1",
                        held_out=held)
    assert train_video(params, data, conditioner, tmp_path / "split", show_progress=False,
                       resume_dir=tmp_path / "r2", stop_after=3, held_out=held) == {}
    resumed = train_video(params, data, conditioner, tmp_path / "split", show_progress=False, resume_dir=tmp_path / "r2",
                          held_out=held)
    assert sum(resumed["history"], []) == pytest.approx(sum(whole["history"], []))
    assert resumed["held_out_history"] == whole["held_out_history"] and len(whole["held_out_history"]) == 3
    a = torch.load(tmp_path / "whole" / "video.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "split" / "video.pt", weights_only=True)["state_dict"]
    assert all(torch.allclose(a[k].float(), b[k].float()) for k in a)


def test_the_fast_mask_arithmetic_is_the_slow_one(ci_video):
    """dilate is the 3x3 max pool (exactly, without gradients; the pool itself with them), and
    color_distance the channel norm, on a real keyframe."""
    frame = to_float(ci_video["data"].frames[:1, 0])
    table = frame[:, :, :4, :4].flatten(2).mean(2)
    distance = color_distance(frame, table)
    assert torch.allclose(distance, (frame - table[:, :, None, None]).norm(dim=1, keepdim=True), atol=1e-6)
    assert torch.allclose(color_distance(frame.flatten(2), frame.flatten(2).flip(2)).flatten(),
                          (frame.flatten(2) - frame.flatten(2).flip(2)).norm(dim=1).flatten(), atol=1e-6)
    mask = (distance > 0.15).float() * distance
    assert mask.any() and torch.equal(dilate(mask), torch.nn.functional.max_pool2d(mask, 3, 1, 1))
    assert dilate(mask.requires_grad_()).grad_fn.name().startswith("MaxPool2D")


def test_a_crop_turned_by_a_letters_angle_shows_it_upright():
    """crop(turn=a) shows a letter lying at angle a as it stands upright: what the reader's angle
    targets and the copy's turn assume. An L at -120 degrees, on a blank frame."""
    paster = GlyphPaster(64)
    sprites = paster.sprites[LETTERS.index("L"), 1]

    def frame_with(index):
        frame = torch.zeros(1, 3, 64, 64)
        frame[0, :, 24:41, 24:41] = sprites[index]
        return frame

    turned_index = 4
    angle = paster.angles[turned_index].reshape(1)
    centre = torch.tensor([[32.0, 32.0]])
    upright = crop(frame_with(len(paster.angles) // 2), centre, torch.zeros(1))  # angle 0: upright
    assert paster.angles[len(paster.angles) // 2] == 0
    right = crop(frame_with(turned_index), centre, angle)
    wrong = crop(frame_with(turned_index), centre, -angle)
    assert ((right - upright) ** 2).mean() < 0.3 * ((wrong - upright) ** 2).mean()


def test_the_angle_read_turns_with_the_frame(ci_video):
    """Whatever the reader's weights, the letter's angle read from the agreed views turns with
    the frame: a frame turned by a quarter turn reads a quarter turn less. It fails when a view's
    bins are turned back the wrong way. Real letters of the ci test frames, an untrained model."""
    model = untrained_model(ci_video["params"])
    data = ci_video["test_data"]
    frames = to_float(data.frames[:, 0])
    points = data.scene_state().objects[:, 0, 0, :2]
    last = frames.shape[-1] - 1
    turned = torch.rot90(frames, 1, (2, 3))  # (row, col) -> (last - col, row)
    turned_points = torch.stack([last - points[:, 1], points[:, 0]], 1)
    with torch.no_grad():
        read = model.read_views(frames, points)
        turned_read = model.read_views(turned, turned_points)
    assert wrap(angle_of(turned_read["angle"]) - (angle_of(read["angle"]) - torch.pi / 2)).abs().max() < 1e-3
    # a quarter turn is one of the views: the letter and color read the same, whatever the weights
    assert torch.allclose(turned_read["letter"], read["letter"], atol=1e-4)
    assert torch.allclose(turned_read["color"], read["color"], atol=1e-4)


def test_the_font_template_turns_back_a_letter_read_turned(ci_video):
    """Every table letter of the ci training scenes' first keyframes at its true place, an untrained
    model (its mask the color test alone): told its true angle turned by a quarter, half or three
    quarters of a turn, the template turns it back if the letter reads differently that way (an
    L, not an O); told its true angle, such a letter keeps it (one that reads the same turned may
    turn)."""
    model = untrained_model(ci_video["params"])
    data = ci_video["data"]
    objects = data.scene_state().objects[:, 0]  # [N, 6, 5]
    frames = to_float(data.frames[:, 0])[:, None].expand(-1, objects.shape[1], -1, -1, -1).flatten(0, 1)
    objects = objects.flatten(0, 1)
    letters, angle = objects[:, 3].long(), objects[:, 2]
    asymmetric = torch.tensor([LETTERS[int(i)] not in "HINOSXZ" for i in letters])
    assert asymmetric.sum() >= 40
    with torch.no_grad():
        kept = model.settle_turn(frames, objects[:, :2], angle, letters)
        assert wrap(kept - angle)[asymmetric].abs().max() < 1e-5
        for quarters in (1, 2, 3):
            turned_back = model.settle_turn(frames, objects[:, :2], wrap(angle + quarters * torch.pi / 2), letters)
            back = wrap(turned_back - angle).abs() < 1e-4
            assert back[asymmetric].float().mean() >= 0.9, quarters


def test_a_hidden_letter_keeps_its_read_angle_and_another_fonts_template_still_turns_letters_back(ci_video):
    """The strict zero-shot variants' templates (video.copy.hidden_letters, prior_fonts: other), on the letters
    of the test above: a letter the model may not see has no template, so a turned angle stays as told; drawn in
    a font of another typeface, the templates still turn most asymmetric letters back."""
    data = ci_video["data"]
    objects = data.scene_state().objects[:, 0].flatten(0, 1)
    frames = to_float(data.frames[:, 0])[:, None].expand(-1, 6, -1, -1, -1).flatten(0, 1)
    letters, angle = objects[:, 3].long(), objects[:, 2]
    asymmetric = torch.tensor([LETTERS[int(i)] not in "HINOSXZ" for i in letters])
    told = wrap(angle + torch.pi / 2)

    def settled(**copy_changes):
        torch.manual_seed(0)
        params = copy_params(ci_video["params"], **copy_changes)
        model = build_model(model_config(params, Conditioner("ecsm_copy", WordVectors()))).eval()
        with torch.no_grad():
            return model.settle_turn(frames, objects[:, :2], told, letters)

    hidden = tuple(sorted({LETTERS[int(i)] for i in letters}))
    assert torch.equal(settled(hidden_letters=hidden), told)
    back = wrap(settled(prior_fonts="other") - angle).abs() < 1e-4
    assert back[asymmetric].float().mean() >= 0.8


def test_the_strict_prior_pastes_no_hidden_letter_and_labels_each_paste_with_its_own(ci_video):
    """GlyphPaster without F, J, Q, X, in fonts of other typefaces than the scene's: 160 pastes hold none of
    the four, and each paste's label is the letter its sprite draws (ink where that letter's sprite has it)."""
    from dataclasses import fields

    from seepp.core.params import CopyParams
    from seepp.video.glyph_prior import PRIOR_FONTS, SCENE_TYPEFACE, SPRITE

    choices = next(f for f in fields(CopyParams) if f.name == "prior_fonts").metadata["choices"]
    assert set(choices) == set(PRIOR_FONTS)  # params.yaml may name exactly the prior's font sets
    assert not set(PRIOR_FONTS["other"]) & set(SCENE_TYPEFACE)
    hidden = ("F", "J", "Q", "X")
    paster = GlyphPaster(64, PRIOR_FONTS["other"], hidden)
    assert paster.sprites.shape[:2] == (22, len(PRIOR_FONTS["other"]))
    state, generator = ci_video["data"].scene_state(), torch.Generator().manual_seed(0)
    blank = torch.zeros(4, 5, 3, 64, 64)
    labels = []
    for _ in range(20):
        pasted, objects = paster.paste(blank, state.objects[:4], state.slots[:4], 2, generator)
        for b in range(4):
            for row, col, _, letter, _ in objects[b, 0, 6:].tolist():
                if letter < 0:
                    continue
                labels.append(LETTERS[int(letter)])
                r0, c0 = int(row) - SPRITE // 2, int(col) - SPRITE // 2
                ink = pasted[b, 0, :, r0:r0 + SPRITE, c0:c0 + SPRITE].amax(0) > 0
                drawn = paster.sprites[paster.letters.tolist().index(int(letter))] > 0.5  # [fonts, angles, S, S]
                assert (drawn & ~ink).flatten(2).sum(2).min() == 0  # some font and angle of it lies within the ink
    assert len(labels) >= 150 and not set(labels) & set(hidden) and len(set(labels)) >= 15


def test_a_letter_touching_one_of_another_color_is_lifted_alone(ci_video):
    """The first table letter of each ci training scene's first keyframe, with the scene's second letter
    pasted against its right side (its own pixels, moved to 7 px beside it). Where the two colors are
    far apart and the color test alone grows into the neighbour, the copy model's mask, kept to the
    letter's own color, leaves most of the neighbour behind; on the frame as rendered it lifts the
    letter as whole as the color test does. Near colors (yellow and orange, red and orange, blue
    and purple) lie within a letter's own shading, and are not told apart. An untrained model: its
    mask net starts at adding nothing."""
    near = {frozenset(pair) for pair in (("yellow", "orange"), ("red", "orange"), ("blue", "purple"))}
    model = untrained_model(ci_video["params"])
    data = ci_video["data"]
    objects = data.scene_state().objects[:, 0]  # [N, 6, 5]
    frames = to_float(data.frames[:, 0])
    letter, neighbour = objects[:, 0], objects[:, 1]
    neighbour_mask, _ = letter_mask(frames, neighbour[:, :2])
    beside = letter[:, :2] + torch.tensor([0.0, 7.0])
    pasted = move_pixels(torch.cat([frames * neighbour_mask, neighbour_mask], 1), neighbour[:, :2], beside,
                         torch.zeros(len(frames)))
    touching = frames * (1 - pasted[:, 3:]) + pasted[:, :3]
    with torch.no_grad():
        alone, _ = letter_mask(touching, letter[:, :2])
        kept, _ = model.letter_mask(touching, letter[:, :2])
        whole, _ = letter_mask(frames, letter[:, :2])
        kept_whole, _ = model.letter_mask(frames, letter[:, :2])
    neighbours = (pasted[:, 3:] > 0.5).float()
    grown_alone, grown_kept = ((mask * neighbours).sum((1, 2, 3)) for mask in (alone, kept))
    apart = torch.tensor([COLORS[int(a)] != COLORS[int(b)] and frozenset((COLORS[int(a)], COLORS[int(b)])) not in near
                          for a, b in zip(letter[:, 4], neighbour[:, 4])])
    grown = apart & (grown_alone > 5)
    assert grown.sum() >= 5
    assert (grown_kept[grown] < 0.5 * grown_alone[grown]).float().mean() >= 0.9
    assert (kept_whole.sum((1, 2, 3)) >= 0.9 * whole.sum((1, 2, 3))).float().mean() >= 0.9


def test_copy_params_are_checked(ci_params):
    params = copy.deepcopy({**ci_params, "model": "ecsm_copy"})
    params["video"]["copy"]["widht"] = 8
    with pytest.raises(SeeppError, match="widht"):
        check_params(params).video
    params = copy.deepcopy({**ci_params, "model": "ecsm_copy"})
    params["video"]["mode"] = "dense"
    with pytest.raises(SeeppError, match="keyframes only"):
        check_params(params).video
    params = copy.deepcopy({**ci_params, "model": "ecsm_copy"})
    params["video"]["copy"]["epochs"] = 0
    with pytest.raises(SeeppError, match="positive"):
        check_params(params).video


def test_step_vectors_and_glyphs_of_a_plan(ci_video):
    video = ci_video["train"][0]
    labels = ci_video["data"].labels[0]
    glyphs = glyph_ids(labels)
    assert glyphs.shape == (4, 4)
    first = parse_action(video["plan"][0])
    assert LETTERS[glyphs[0, 0]] == first.obj.letter and glyphs[0, 2] == -1  # a first step's reference: the board
    vectors = StepVectors(Conditioner("ecsm_copy", WordVectors()), ci_video["data"])(torch.arange(2))
    assert vectors.shape[:3] == (2, 4, 4)
