"""The OCR on real rendered frames: a tiny training run on the ci dataset, and its judge's arithmetic."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch
from PIL import Image
from scipy.ndimage import gaussian_filter

from seepp.core.errors import SeeppError
from seepp.core.grammar import COLORS, Obj
from seepp.core.params import OcrParams, check_params
from seepp.core.policy import plan_actions, sample_order
from seepp.data.frames import decode_frame
from seepp.data.keyframes import frame_set
from seepp.nn.crops import crops_at, images_to_tensor
from seepp.ocr import model as ocr_model
from seepp.ocr.augment import augment, gaussian_blur
from seepp.ocr.evaluate import board_scores, evaluate, inventory_scores
from seepp.ocr.model import Reading, heat_peaks
from seepp.ocr.paste import copy_letter, copy_sources, paste_copies
from seepp.sim.camera import object_pixels, slot_pixels
from seepp.sim.episode import run_episode
from seepp.sim.scene import SCENE_LETTERS, sample_scene

from .conftest import REPO


def test_each_crop_is_taken_from_its_own_image_in_image_major_order():
    """crops_at's [B * K] crops: crop b * K + k is image b around its k-th centre, turned by its
    own angle (the OCR's slots and the copy model's views index them so). One call against one
    crop at a time."""
    generator = torch.Generator().manual_seed(0)
    images = torch.rand(3, 3, 64, 64, generator=generator)
    centres = 8 + 48 * torch.rand(3, 5, 2, generator=generator)
    angles = 6.3 * torch.rand(3, 5, generator=generator)
    together = crops_at(images, centres, angles)
    one_by_one = torch.cat([crops_at(images[b:b + 1], centres[b:b + 1, k:k + 1], angles[b:b + 1, k:k + 1])
                            for b in range(3) for k in range(5)])
    assert torch.equal(together, one_by_one)
    assert not torch.equal(together[1], together[5])  # distinct crops, so the order is tested


def test_the_locator_trains_on_its_share_of_the_batch_and_the_reader_on_all_of_it(ci_dataset):
    """locator_frames: the locator's losses are those of the first frames alone, and the glyph
    reader's gradients are the same as with every frame located (the two nets share nothing)."""
    from seepp.data.manifest import read_frames, read_videos
    from seepp.data.splits import train_test
    from seepp.ocr.train import _targets, training_loss

    train, _ = train_test(read_videos(ci_dataset).to_pylist(), "random")
    data = frame_set(read_frames(ci_dataset), train[:2])
    images, targets = images_to_tensor(data.images), _targets(data)
    torch.manual_seed(0)
    net = ocr_model.OcrNet(8, 8, 16).eval()  # BatchNorm on running stats: a sub-batch changes nothing else

    def loss_and_reader_grads(frames, n):
        net.zero_grad()
        parts = training_loss(net, images[:frames], {k: v[:frames] for k, v in targets.items()},
                              torch.Generator().manual_seed(1), locator_frames=n)
        parts["total"].backward()
        return parts, [p.grad.clone() for p in net.glyphs.parameters()]

    everything, reader_all = loss_and_reader_grads(len(images), None)
    share, reader_share = loss_and_reader_grads(len(images), 3)
    first_three, _ = loss_and_reader_grads(3, None)
    assert all(torch.equal(a, b) for a, b in zip(reader_all, reader_share))
    assert torch.allclose(share["where"], first_three["where"]) and torch.allclose(share["heat"], first_three["heat"])
    assert not torch.allclose(share["where"], everything["where"])


def test_training_lowers_the_loss(tiny_ocr):
    losses = tiny_ocr["summary"]["epoch_losses"]
    assert losses[-1] < 0.5 * losses[0]


def test_tiny_run_beats_chance_on_held_out_videos(tiny_ocr):
    held_out = frame_set(tiny_ocr["frames"], tiny_ocr["test"])  # every frame of videos it never saw
    metrics, _ = evaluate(tiny_ocr["reader"], held_out, ())
    board = metrics["clean"]["board"]
    assert board["occupied_slots"]["slots"] >= 20
    assert board["occupied_slots"]["color"] > 3 * 100 / len(COLORS)  # chance: 1 in 6
    assert board["occupied_slots"]["letter"] > 5 * 100 / 26  # chance: 1 in 26
    assert board["empty_slots_read_empty"] > 90


def test_reads_the_spelled_board_of_scenes_it_never_saw(tiny_ocr, world):
    """Fresh scenes, rendered here, each word spelled by the scripted policy: the final board read slot by
    slot. The ci-sized OCR (seconds of training) reads a third of them; chance is 1 slot in 156."""
    rng = np.random.default_rng(2024)
    hits = slots = 0
    for word in ("MOTH", "BARK", "LUCK", "DIVE"):
        scene = sample_scene(word, COLORS, frozenset(), rng)
        episode = run_episode(world, scene, plan_actions(scene.word_objects, sample_order(rng)), 1, dense=False)
        final = episode.frames[-1]
        reading = tiny_ocr["reader"].read(final.image[None])[0]
        hits += sum(read == truth for read, truth in zip(reading.board, final.board))
        slots += len(final.board)
    assert hits >= slots / 4, (hits, slots)


def test_a_fresh_scene_with_an_empty_board_reads_empty(tiny_ocr, world):
    rng = np.random.default_rng(12345)
    scene = sample_scene("MOTH", COLORS, frozenset(), rng)
    episode = run_episode(world, scene, plan_actions(scene.word_objects, sample_order(rng)), 1, dense=False)
    frame = episode.frames[0]
    assert frame.board == [None] * 4
    reading = tiny_ocr["reader"].read(frame.image[None])[0]
    assert reading.board == (None,) * 4 and reading.word == "...."


def test_the_checkpoint_alone_rebuilds_the_reader_with_weights_only(tiny_ocr):
    """No pickled code: torch's weights_only loader rebuilds a net that reads held-out frames as the reader does."""
    checkpoint = torch.load(tiny_ocr["dir"] / ocr_model.CHECKPOINT, weights_only=True)
    net = ocr_model.OcrNet(**checkpoint["config"])
    net.load_state_dict(checkpoint["state_dict"])
    frames = frame_set(tiny_ocr["frames"], tiny_ocr["test"], keyframes_only=True).images
    assert ocr_model.read(net.eval(), images_to_tensor(frames)) == tiny_ocr["reader"].read(frames)


def test_slot_and_letter_positions_match_the_rendered_pixels(world):
    """The geometry the locator is trained on: projected centres vs pybullet's segmentation."""
    rng = np.random.default_rng(7)
    scene = sample_scene("WORD", COLORS, frozenset(), rng)
    world.build(scene.board, [(p.obj, p.pose) for p in scene.placements])
    seg = world.segmentation()
    centroids = np.array([np.argwhere(seg == body).mean(0) for body in world.letters])
    objects = [{"x": p.pose.x, "y": p.pose.y} for p in scene.placements]
    assert np.abs(object_pixels(objects, 64) - centroids).max() < 1.0
    run_episode(world, scene, plan_actions(scene.word_objects, sample_order(rng)), 1, dense=False)
    seg = world.segmentation()
    bodies = [world.letters[[p.obj for p in scene.placements].index(o)] for o in scene.word_objects]
    on_board = np.array([np.argwhere(seg == body).mean(0) for body in bodies])
    pose = {"x": scene.board.x, "y": scene.board.y, "yaw": scene.board.yaw}
    assert np.abs(slot_pixels(pose, 64) - on_board).max() < 1.0


def test_heat_peaks_are_local_maxima_refined_between_cells():
    logits = torch.full((1, 32, 32), -10.0)
    logits[0, 3, 4] = logits[0, 3, 5] = 5.0  # a letter between two cells
    logits[0, 10, 12] = 5.0
    logits[0, 10, 15] = 4.0  # another 6 px away (table letters can lie that close): a peak of its own
    peaks = heat_peaks(logits)[0]
    assert peaks.shape == (3, 2)
    assert sorted(map(tuple, peaks.round(decimals=1).tolist())) == [(6.5, 9.5), (20.5, 24.5), (20.5, 30.5)]


def test_heat_peaks_fill_up_to_at_least_with_the_strongest_weak_peaks():
    logits = torch.full((1, 32, 32), -10.0)
    logits[0, 3, 4] = 5.0
    logits[0, 20, 20] = -1.0  # heat 0.27: below the threshold, above the floor
    logits[0, 10, 10] = -2.0  # 0.12
    logits[0, 25, 5] = -4.0  # 0.018: below the floor
    rounded = lambda peaks: [tuple(p) for p in peaks.round(decimals=1).tolist()]  # noqa: E731
    assert rounded(heat_peaks(logits)[0]) == [(6.5, 8.5)]
    assert rounded(heat_peaks(logits, at_least=2)[0]) == [(6.5, 8.5), (40.5, 40.5)]  # strongest first
    assert len(heat_peaks(logits, at_least=6)[0]) == 3  # never a peak under the floor


def test_every_scene_holds_scene_letters():
    rng = np.random.default_rng(0)
    assert {len(sample_scene(w, COLORS, frozenset("FJQX"), rng).placements) for w in ("QUIZ", "MAMA", "ABCD")} \
        == {SCENE_LETTERS}


def test_gaussian_blur_matches_scipy_inside_the_border():
    rng = np.random.default_rng(0)
    image = rng.random((1, 3, 32, 32)).astype(np.float32)
    for sigma in (0.5, 1.0, 1.5):
        ours = gaussian_blur(torch.from_numpy(image), sigma).numpy()
        theirs = gaussian_filter(image, sigma=(0, 0, sigma, sigma), mode="reflect", truncate=3.0)
        assert np.abs(ours - theirs)[..., 6:-6, 6:-6].max() < 2e-3
    assert torch.equal(gaussian_blur(torch.from_numpy(image), 0.0), torch.from_numpy(image))


def test_augmentation_is_seeded_and_stays_in_range():
    images = torch.rand(4, 3, 64, 64)
    one = augment(images, torch.Generator().manual_seed(3), 1.5, 0.03)
    two = augment(images, torch.Generator().manual_seed(3), 1.5, 0.03)
    assert torch.equal(one, two) and one.min() >= 0 and one.max() <= 1
    assert not torch.equal(one, images)


def _slot(letter, color):
    return {"letter": letter, "color": color}


def test_board_scores_by_hand():
    empty = _slot(None, None)
    boards = [[_slot("M", "red"), _slot("A", "blue"), empty, empty]]
    read = [Reading((Obj("red", "M"), Obj("green", "A"), Obj("red", "T"), None), (), (1.0,) * 4)]
    scores = board_scores(read, boards)
    assert scores["all_slots"] == {"slots": 4, "letter": 75.0, "color": 50.0, "both": 50.0}
    assert scores["occupied_slots"] == {"slots": 2, "letter": 100.0, "color": 50.0, "both": 50.0}
    assert scores["empty_slots_read_empty"] == 50.0
    assert scores["per_slot"]["second_quarter"]["color"] == 0.0


def test_inventory_scores_by_hand():
    scene = [Obj("red", "M"), Obj("blue", "A")]
    readings = [Reading((None,) * 4, (Obj("red", "M"),), (1.0,) * 4),
                Reading((None,) * 4, tuple(sorted(scene)), (1.0,) * 4)]
    scores = inventory_scores(readings, [scene, scene])
    assert scores["exact_match"] == 50.0
    assert scores["precision"] == 100.0 and scores["recall"] == 75.0
    assert scores["f1"] == pytest.approx(85.71, abs=0.01)


def test_bad_ocr_params_are_one_line(ci_params):
    params = {**ci_params, "ocr": {**ci_params["ocr"], "glyph_width": 0}}
    with pytest.raises(SeeppError, match="ocr.glyph_width"):
        check_params(params).ocr


def _seepp(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "seepp.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.mark.slow
def test_read_cli_on_a_dataset_frame(tiny_ocr, tmp_path):
    row = next(r for r in tiny_ocr["frames"].to_pylist()
               if r["video_id"] == tiny_ocr["train"][0]["video_id"] and r["keyframe_index"] == 4)
    png = tmp_path / "frame.png"
    png.write_bytes(row["image_png"])
    result = _seepp("read", png, "--model", tiny_ocr["dir"], "--json")
    assert result.returncode == 0, result.stderr
    reading = json.loads(result.stdout)
    assert reading["word"] == tiny_ocr["train"][0]["word"]
    assert len(reading["board"]) == 4 and reading["inventory"]
    # A 128 px copy of the same frame is resized, as documented, and reads the same.
    big = tmp_path / "big.png"
    Image.fromarray(decode_frame(row["image_png"])).resize((128, 128), Image.NEAREST).save(big)
    again = json.loads(_seepp("read", big, "--model", tiny_ocr["dir"], "--json").stdout)
    assert again["word"] == reading["word"]
    table = _seepp("read", png, "--model", tiny_ocr["dir"])
    assert table.returncode == 0 and "inventory:" in table.stdout


@pytest.mark.parametrize("make, fragment", [
    (lambda p: p.write_text("not an image"), "not a readable image"),
    (lambda p: Image.new("RGB", (64, 48)).save(p, format="PNG"), "not square"),
    (lambda p: None, "no such file"),
])
@pytest.mark.slow
def test_read_cli_refuses_bad_images_in_one_line(tiny_ocr, tmp_path, make, fragment):
    path = tmp_path / "input.png"
    make(path)
    result = _seepp("read", path, "--model", tiny_ocr["dir"])
    assert result.returncode == 2
    assert fragment in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.stderr


@pytest.mark.slow
def test_read_without_a_model_says_how_to_train_it(tmp_path):
    png = tmp_path / "frame.png"
    Image.new("RGB", (64, 64)).save(png)
    result = _seepp("read", png, "--model", tmp_path / "none")
    assert result.returncode == 2 and "dvc repro ocr" in result.stderr


@pytest.mark.slow
def test_plan_from_an_image_uses_the_ocr_inventory(tiny_ocr, tmp_path):
    """`seepp plan --image` lists the scene the OCR reads; a word it cannot spell there is one line."""
    video = tiny_ocr["train"][0]
    row = next(r for r in tiny_ocr["frames"].to_pylist() if r["video_id"] == video["video_id"])
    png = tmp_path / "initial.png"
    png.write_bytes(row["image_png"])
    result = _seepp("plan", "Spell the word ZZZZ", "--image", png, "--ocr", tiny_ocr["dir"])
    assert result.returncode == 2 and "as the OCR reads it" in result.stderr and "lacks Z" in result.stderr
    both = _seepp("plan", "Spell the word MATE", "--image", png, "--scene", video["video_id"])
    assert both.returncode == 2 and "not several" in both.stderr


@pytest.mark.slow
def test_bench_ocr_reports_both_batch_sizes(tiny_ocr, ci_dataset):
    result = _seepp("bench", "ocr", "--model", tiny_ocr["dir"], "--manifests", ci_dataset, "--frames", 8, "--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert [r["batch"] for r in rows] == [1, 64] and all(r["frames"] == 8 and r["frames_per_s"] > 0 for r in rows)


@pytest.fixture(scope="module")
def final_copies(ci_dataset):
    """The ci training videos' final keyframes (4 letters placed), rendered and with every letter
    replaced by its copy from the first keyframe."""
    from seepp.data.manifest import read_frames, read_videos
    from seepp.data.splits import train_test

    train, _ = train_test(read_videos(ci_dataset).to_pylist(), "random")
    frames = read_frames(ci_dataset)
    data = frame_set(frames, train)
    sources = copy_sources(train, data)
    images = images_to_tensor(data.images)
    final = torch.as_tensor(np.nonzero((sources.first >= 0) & ~np.isnan(sources.letters[..., 0]).any(1))[0])
    return {"data": data, "sources": sources, "images": images, "final": final}


def test_copy_sources_name_each_placed_letter_where_it_starts(final_copies):
    data, sources = final_copies["data"], final_copies["sources"]
    assert len(final_copies["final"]) >= 10
    for i in range(len(data)):
        placed = [cell["letter"] is not None for cell in data.boards[i]]
        if sources.first[i] < 0:  # not a keyframe, or nothing placed yet
            assert not data.keyframe[i] or not any(placed)
            continue
        first = sources.first[i]
        assert data.keyframe[first] and all(cell["letter"] is None for cell in data.boards[first])
        assert list(~np.isnan(sources.letters[i, :, 0])) == placed
        for slot in np.nonzero(placed)[0]:  # the letter lies there in the first keyframe
            where = {obj: (row, col) for obj, row, col in data.off_board[first]}
            cell = data.boards[i][slot]
            assert np.allclose(sources.letters[i, slot, :2], where[Obj(cell["color"], cell["letter"])], atol=1e-4)


def test_a_copied_letter_reads_like_the_rendered_one(final_copies):
    """Every letter of the final boards copied from where it lay (no jitter, halo or blur): each
    slot's crop is closer to the rendered letter than the same copy turned a quarter turn or the
    other way (the angle's sign); and with the augmentation's randomness, nothing away from the
    slots changes by as much as one 8-bit level."""
    data, sources, images, final = (final_copies[k] for k in ("data", "sources", "images", "final"))
    centres = torch.as_tensor(data.slot_pixels[final.numpy()], dtype=torch.float32)
    letters = torch.as_tensor(sources.letters[final.numpy()])
    first = images[torch.as_tensor(sources.first[final.numpy()])]
    rendered = crops_at(images[final], centres)

    def copied(turn_change):
        out = images[final]
        for slot in range(4):
            out = copy_letter(out, first, letters[:, slot, :2], centres[:, slot], turn_change(letters[:, slot, 2]))
        return crops_at(out, centres)

    error = {name: ((copied(change) - rendered) ** 2).mean((1, 2, 3))
             for name, change in (("true", lambda t: t), ("quarter", lambda t: t + np.pi / 2), ("sign", lambda t: -t))}
    for wrong in ("quarter", "sign"):  # per slot; an O looks the same a quarter turn on, so not every one
        assert (error["true"] < error[wrong]).float().mean() > 0.8, (wrong, error)
    pasted = paste_copies(images[final], final, images, sources, centres, torch.Generator().manual_seed(0),
                          replace(OcrParams(), copy_share=1.0))
    outside = torch.ones(len(final), 1, 64, 64, dtype=torch.bool)
    rows, cols = torch.meshgrid(torch.arange(64.0), torch.arange(64.0), indexing="ij")
    for slot in range(4):  # a copy spans 8 px, its edge soft, grown a pixel, blurred, jittered
        near = ((rows - centres[:, slot, 0, None, None]) ** 2 + (cols - centres[:, slot, 1, None, None]) ** 2) < 14 ** 2
        outside &= ~near[:, None]
    change = (pasted - images[final]).abs().amax(1, keepdim=True)
    assert change.masked_select(outside).max() < 1 / 255 and change.masked_select(~outside).max() > 0.5


def test_copies_are_seeded_and_leave_the_share_alone(final_copies):
    images, final, sources = final_copies["images"], final_copies["final"], final_copies["sources"]
    centres = torch.as_tensor(final_copies["data"].slot_pixels[final.numpy()], dtype=torch.float32)
    args = (images[final], final, images, sources, centres)
    one = paste_copies(*args, torch.Generator().manual_seed(5), OcrParams())
    assert torch.equal(one, paste_copies(*args, torch.Generator().manual_seed(5), OcrParams()))
    assert not torch.equal(one, images[final])
    assert torch.equal(paste_copies(*args, torch.Generator().manual_seed(5), replace(OcrParams(), copy_share=0.0)),
                       images[final])


def _blob_targets(centres: list[tuple[float, float]]) -> tuple[torch.Tensor, dict]:
    """A dark frame with a Gaussian blob at each place (4 slots, then letters), and OCR targets naming them."""
    from seepp.ocr.train import where_targets

    rows, cols = torch.meshgrid(torch.arange(64.0), torch.arange(64.0), indexing="ij")
    image = sum(torch.exp(-((rows - r) ** 2 + (cols - c) ** 2) / 2) for r, c in centres)
    at = torch.tensor([centres])
    n = len(centres)
    targets = {"centres": at, "glyph_valid": torch.ones(1, n, dtype=torch.bool),
               "letters": torch.tensor([[ocr_model.EMPTY_LETTER] * 4 + [0] * (n - 4)]),
               "heat": torch.zeros(1, ocr_model.HEAT_CELLS, ocr_model.HEAT_CELLS),
               "heat_valid": torch.tensor([True]), "where": where_targets(at[:, :4])}
    return image.expand(1, 3, 64, 64).clone(), targets


def test_a_world_shift_moves_each_place_with_its_pixels():
    """The OCR's camera augmentation (seepp.ocr.world_shift): after a zoom and a move, each blob's peak is where
    its target now says, the heat map marks the letters' new cells, and a letter moved out of the frame is dropped."""
    from seepp.ocr.world_shift import WorldShift

    places = [(20.0, 14.0), (20.0, 25.0), (20.0, 36.0), (20.0, 47.0), (40.0, 30.0), (50.0, 10.0), (62.0, 60.0)]
    image, targets = _blob_targets(places)
    shifted, moved = WorldShift(share=1.0, zoom=1.3, shift_px=3.0, table_share=0.0, light_share=0.0)(
        image, targets, torch.Generator().manual_seed(1))
    assert not torch.equal(moved["centres"], targets["centres"])
    peaks = []
    for (r, c), kept in zip(moved["centres"][0].tolist(), moved["glyph_valid"][0].tolist()):
        if not kept:
            assert not (-0.5 <= r < 63.5 and -0.5 <= c < 63.5)
            continue
        r0, c0 = round(r), round(c)
        if not (2 <= r0 <= 61 and 2 <= c0 <= 61):
            continue  # too near the edge for a 5x5 window
        window = shifted[0, 0, r0 - 2:r0 + 3, c0 - 2:c0 + 3]
        peak = torch.nonzero(window == window.max())[0] + torch.tensor([r0 - 2, c0 - 2])
        peaks.append(peak.tolist())
        assert abs(peak[0] - r) <= 0.75 and abs(peak[1] - c) <= 0.75
    assert len(peaks) >= 6  # the corner letter may leave the frame or lie at its edge, the rest stay
    cells = {ocr_model.heat_cell(r, c) for (r, c), kept in zip(moved["centres"][0, 4:].tolist(),
                                                              moved["glyph_valid"][0, 4:].tolist()) if kept}
    assert {tuple(x) for x in torch.nonzero(moved["heat"][0]).tolist()} == cells


def test_a_world_shift_leaves_the_frames_it_does_not_choose_to_the_bit(ci_dataset):
    from seepp.data.manifest import read_frames, read_videos
    from seepp.ocr.train import _targets
    from seepp.ocr.world_shift import WorldShift

    data = frame_set(read_frames(ci_dataset), read_videos(ci_dataset).to_pylist()[:3], keyframes_only=True)
    images, targets = images_to_tensor(data.images), _targets(data)
    unchosen = WorldShift(share=0.0, table_share=0.0, light_share=0.0)
    same, same_targets = unchosen(images, targets, torch.Generator().manual_seed(0))
    assert torch.equal(same, images) and all(torch.equal(same_targets[k], targets[k]) for k in targets)
    moved, _ = replace(unchosen, share=1.0)(images, targets, torch.Generator().manual_seed(0))
    assert not torch.equal(moved, images)


def test_a_table_turned_in_hue_keeps_its_letters_colors(ci_dataset):
    """On rendered frames: the table (the frame's median color) turns by the angle drawn, saturated letter
    pixels keep their color, so the color classifier's labels stay right."""
    from seepp.data.manifest import read_frames, read_videos
    from seepp.ocr.world_shift import hue_rotation, turn_table_hue

    data = frame_set(read_frames(ci_dataset), read_videos(ci_dataset).to_pylist()[:2], keyframes_only=True)
    images = images_to_tensor(data.images)
    generator = torch.Generator().manual_seed(5)
    angles = ((torch.rand(len(images), generator=generator) * 2 - 1) * torch.pi
              * (torch.rand(len(images), generator=generator) < 1.0))
    turned = turn_table_hue(images, 1.0, 0.08, torch.Generator().manual_seed(5))
    table = images.flatten(2).median(-1).values
    expected = torch.einsum("bij,bj->bi", hue_rotation(angles), table)
    assert torch.allclose(turned.flatten(2).median(-1).values, expected, atol=0.02)
    saturated = (images.max(1).values - images.min(1).values) > 0.4  # the letters' pixels
    assert saturated.sum() > 100
    assert (turned - images).abs().max(1).values[saturated].max() < 0.02
    assert torch.allclose(hue_rotation(torch.tensor([2 * torch.pi / 3])) @ torch.tensor([1.0, 0.0, 0.0]),
                          torch.tensor([[0.0, 1.0, 0.0]]), atol=1e-6)  # a third of a turn: red to green
