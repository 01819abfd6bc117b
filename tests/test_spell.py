"""The see-plan-predict-act loop (seepp.agent.spell) on real rendered scenes executed in pybullet."""

import json
import subprocess
import sys

import numpy as np
import pytest

from seepp.agent.spell import act_in, spell, symbolic_check
from seepp.core.grammar import COLORS, N_SLOTS, GrammarError, Obj, apply_action, board_word, execute_plan, parse_action
from seepp.core.params import check_params
from seepp.core.policy import plan_actions, sample_order, valid_orders
from seepp.ocr.model import Reading as OcrReading
from seepp.sim.episode import run_episode
from seepp.sim.execute import Execution
from seepp.sim.scene import Scene, sample_scene

from .conftest import REPO

UNSEEN = frozenset("FJQX")


def Reading(board, inventory=()):
    """What a perfect OCR reads: the board and inventory the simulator recorded for a frame."""
    return OcrReading(tuple(board), tuple(inventory), (1.0,) * N_SLOTS)


class TruthReader:
    """Reads frames it has been told the simulator's state of (by their bytes)."""

    def __init__(self):
        self.known = {}

    def tell(self, frame, reading):
        self.known[frame.tobytes()] = reading

    def read(self, frames):
        return [self.known[frame.tobytes()] for frame in frames]


class Plans:
    """A planner handing out a fixed list of plans: the greedy one, then the sampled."""

    def __init__(self, plans):
        self.plans = plans

    def plan(self, word, scene, n=1, seed=0, constrained=True):
        return self.plans[:1] if n == 1 else self.plans[1:1 + n]


def _scene(word, seed):
    rng = np.random.default_rng(seed)
    scene = sample_scene(word, COLORS, UNSEEN, rng)
    return scene, plan_actions(scene.word_objects, sample_order(rng))


def _plans(scene):
    """A right plan, one in another order, one naming an object the scene lacks, one spelling the
    word's letters in the wrong slots, and the right one again (a duplicate)."""
    right = plan_actions(scene.word_objects, valid_orders()[0])
    other = plan_actions(scene.word_objects, valid_orders()[-1])
    absent = [c for c in COLORS if Obj(c, scene.word_objects[0].letter) not in {p.obj for p in scene.placements}][0]
    wrong_color = plan_actions((Obj(absent, scene.word_objects[0].letter), *scene.word_objects[1:]), valid_orders()[0])
    swapped = plan_actions(tuple(reversed(scene.word_objects)), valid_orders()[0])
    return [right, other, wrong_color, swapped, right]


def _still(frame, reader):
    """The initial frame as all 5 keyframes (each with bytes of its own, none the initial frame's, whose
    reading lists the scene), read as an empty board."""
    frames = np.repeat(frame[None], 5, axis=0).copy()
    for k, f in enumerate(frames):
        f[0, 0, 0] ^= k + 1
        reader.tell(f, Reading([None] * N_SLOTS))
    return frames


def _truth_imaginer(world, scene, reader):
    """A video model that imagines exactly what pybullet does with each plan on the scene (nothing
    moves when the plan names an object the scene lacks)."""

    def imagine(frame, task, plans, seed):
        return np.stack([imagine_one(frame, plan) for plan in plans])

    def imagine_one(frame, plan):
        if not {a.obj for a in plan} <= {p.obj for p in scene.placements}:
            return _still(frame, reader)
        board = [None] * N_SLOTS
        for action in plan:
            board = apply_action(board, action)
        episode = run_episode(world, Scene(scene.word, tuple(board), scene.placements, scene.board), plan, 1,
                              dense=False)
        for state in episode.frames:  # what a perfect OCR reads: the board, and the objects still off it
            reader.tell(state.image, Reading(state.board, [p.obj for p in scene.placements if p.obj not in state.board]))
        return np.stack([state.image for state in episode.frames])

    return imagine


def _nothing_imaginer(reader):
    """A video model that imagines nothing happening: the initial frame throughout."""
    return lambda frame, task, plans, seed: np.stack([_still(frame, reader) for _ in plans])


@pytest.fixture(scope="module")
def scene_world():
    from seepp.sim.world import World

    world = World(64)
    scene, _ = _scene("QUIZ", 3)
    world.build(scene.board, [(p.obj, p.pose) for p in scene.placements])
    frame = world.render()
    yield world, scene, frame
    world.close()


def test_imagining_the_truth_accepts_what_the_symbolic_check_accepts_and_the_act_succeeds(scene_world):
    world, scene, frame = scene_world
    reader = TruthReader()
    reader.tell(frame, Reading([None] * N_SLOTS, [p.obj for p in scene.placements]))
    plans = _plans(scene)
    result = spell(scene.word, frame, reader, Plans(plans), _truth_imaginer(world, scene, reader), k=len(plans),
                   act=act_in(world, scene))
    assert result.seen == [p.obj for p in scene.placements]
    assert len(result.candidates) == 4 and result.duplicates == 1  # the repeated plan is imagined once
    assert [c.accepted for c in result.candidates] == [True, True, False, False]
    assert [c.accepted for c in result.candidates] == [c.symbolic for c in result.candidates]
    assert result.chosen == 0  # equal confidence: the first (greedy) one
    assert result.outcome.executed and result.success and board_word(list(result.outcome.board)) == "QUIZ"
    assert result.outcome.keyframes.shape == (5, 64, 64, 3)
    summary = json.loads(json.dumps(result.to_json()))
    assert summary["chosen"] == 0 and summary["outcome"] == {"executed": True, "board": "QUIZ", "success": True}
    assert [p["imagined_boards"][-1] for p in summary["plans"]] == ["QUIZ", "QUIZ", "....", "ZIUQ"]


def test_imagining_nothing_accepts_nothing_and_acts_on_nothing(scene_world):
    world, scene, frame = scene_world
    reader = TruthReader()
    reader.tell(frame, Reading([None] * N_SLOTS, [p.obj for p in scene.placements]))
    acted = []
    result = spell(scene.word, frame, reader, Plans(_plans(scene)), _nothing_imaginer(reader), k=5,
                   act=lambda plan: acted.append(plan) or Execution(True, tuple(scene.word_objects)))
    assert not any(c.accepted for c in result.candidates) and result.chosen is None
    assert result.outcome is None and not acted


def test_a_plan_of_too_few_or_too_many_actions_counts_as_unparsed_and_is_never_imagined(scene_world):
    """A weakly trained planner may stop after three actions (found in the quick profile's loop, where imagining
    such a plan beside the others crashed): it is no plan for the word, so it is counted with the unparsed."""
    world, scene, frame = scene_world
    reader = TruthReader()
    reader.tell(frame, Reading([None] * N_SLOTS, [p.obj for p in scene.placements]))
    right = _plans(scene)[0]
    result = spell(scene.word, frame, reader, Plans([right[:3], right, right + right[:1]]),
                   _truth_imaginer(world, scene, reader), k=3, act=act_in(world, scene))
    assert result.unparsed == 2 and [c.plan for c in result.candidates] == [right]
    assert result.chosen == 0 and result.success


def test_a_plan_naming_an_absent_object_is_not_executed(scene_world):
    world, scene, frame = scene_world
    wrong_color = _plans(scene)[2]
    assert not symbolic_check(scene.word, wrong_color, [p.obj for p in scene.placements])
    outcome = act_in(world, scene)(wrong_color)
    assert not outcome.executed and not outcome.spells(scene.word) and outcome.board is None


class PlansFor:
    """A scene-aware planner handing out a fixed list of plans per word: the greedy one, then the sampled."""

    scene_aware = True

    def __init__(self, plans_of_word):
        self.plans_of_word = plans_of_word

    def plan(self, word, scene, n=1, seed=0, constrained=True):
        return Plans(self.plans_of_word[word]).plan(word, scene, n, seed, constrained)


def _stage_inputs(ci_dataset, reader):
    """Two of the ci dataset's test videos (different words), their initial frames told to `reader` as
    showing their own objects, and per word the plans: wrong slots, an absent color, right, right in another order."""
    from seepp.data.manifest import read_frames, read_videos, video_objects
    from seepp.data.splits import train_test
    from seepp.sim.execute import scene_from_video
    from seepp.video.data import read_sequences

    _, test = train_test(read_videos(ci_dataset).to_pylist(), "random")
    test = [v for i, v in enumerate(test) if v["word"] not in {w["word"] for w in test[:i]}][:2]
    frames = [video[0].permute(1, 2, 0).numpy() for video in read_sequences(read_frames(ci_dataset), test,
                                                                            "keyframe").frames]
    scenes = {v["word"]: scene_from_video(v) for v in test}
    for video, frame in zip(test, frames):
        reader.tell(frame, Reading([None] * N_SLOTS, video_objects(video)))
    plans = {word: [_plans(scene)[i] for i in (3, 2, 0, 1)] for word, scene in scenes.items()}
    return test, frames, scenes, PlansFor(plans)


def test_the_spell_stage_scores_each_way_of_choosing_on_rendered_test_scenes(ci_dataset, scene_world, tmp_path):
    """Plans: wrong slots (the greedy one), an absent color, right, right in another order. With a model
    imagining the truth, the checks at K = 2 find nothing and at K = 4 the right plan, which pybullet
    spells; the imagined boards are the executed ones. With a model imagining nothing, nothing is accepted."""
    from seepp.agent.evaluate import evaluate_spelling

    world = scene_world[0]
    reader = TruthReader()
    test, frames, scenes, planner = _stage_inputs(ci_dataset, reader)

    def truth(frame, task, plans, seed):
        return _truth_imaginer(world, scenes[task.split()[-1]], reader)(frame, task, plans, seed)

    metrics = evaluate_spelling(planner, reader, truth, world, test, frames, k=4, checks=(2, 4), seed=0)
    # each scene on its own worker process (forked: it inherits the world, the fakes): the same counts
    assert evaluate_spelling(planner, reader, truth, world, test, frames, k=4, checks=(2, 4), seed=0,
                             workers=2) == metrics
    rates = {way: scores["successes"] for way, scores in metrics["success"].items()}
    assert rates == {"free_plan": 0, "symbolic_k2": 0, "imagined_k2": 0, "any_valid_k2": 0,
                     "symbolic_k4": 2, "imagined_k4": 2, "any_valid_k4": 2}
    assert metrics["success"]["free_plan"]["executed"] == 2  # executed, but the letters are in the wrong slots
    assert metrics["fidelity"]["plans"] == 4 and metrics["fidelity"]["board"] == 100.0  # greedy and right, 2 scenes
    assert metrics["plans"] == {**metrics["plans"], "distinct_per_video": 4, "unparsed": 0, "duplicates": 0}

    blind = evaluate_spelling(planner, reader, _nothing_imaginer(reader), world, test, frames, k=4, checks=(4,),
                              seed=0)
    assert blind["success"]["imagined_k4"]["successes"] == 0 and blind["success"]["symbolic_k4"]["successes"] == 2
    assert blind["fidelity"]["board_matches"] == 0
    # against the greedy free plan: the truth rescues both scenes; with a right greedy plan, imagining nothing loses both
    assert metrics["against_free_plan"]["imagined_k4"] == {"rescued": 2, "lost": 0, "lost_scenes": []}
    assert metrics["against_free_plan"]["imagined_k2"]["rescued"] == 0
    assert metrics["seen"]["exact"] == 100.0 and metrics["seen"]["scenes"] == 2
    right_first = PlansFor({word: plans[2:3] + plans[:2] + plans[3:] for word, plans in planner.plans_of_word.items()})
    pictured = []
    lost = evaluate_spelling(right_first, reader, _nothing_imaginer(reader), world, test, frames, k=4, checks=(4,),
                             seed=5, lost=pictured)
    assert lost["success"]["free_plan"]["successes"] == 2
    assert lost["against_free_plan"]["imagined_k4"] == {"rescued": 0, "lost": 2, "lost_scenes": [
        {"video_id": v["video_id"], "word": v["word"], "sample_seed": 5 + i, "seen_right": True,
         "why": "no plan accepted"} for i, v in enumerate(test)]}
    # the failure page's pictures of those two scenes: the initial frame, no pybullet frame (nothing chosen),
    # the four plans weighed, each imagined board as the OCR read it
    from PIL import Image

    from seepp.data.manifest import video_objects
    from seepp.evaluation.failures import FAILURES_INDEX, write_lost_scenes

    assert [scene["video_id"] for scene in pictured] == [v["video_id"] for v in test]
    for scene, frame, video in zip(pictured, frames, test):
        assert (scene["initial"] == frame).all() and scene["pybullet"] is None and not scene["accepted"]
        assert len(scene["imagined"]) == len(scene["plans"]) == len(scene["imagined_read"]) == 4
        assert scene["why"].startswith("no plan accepted") and scene["word"] == video["word"]
        assert sorted(scene["objects"]) == sorted(obj.concept for obj in video_objects(video))
    write_lost_scenes(pictured, tmp_path, "ecsm_copy", "random", 4)
    index = json.loads((tmp_path / FAILURES_INDEX).read_text())
    assert [e["video_id"] for e in index["entries"]] == [v["video_id"] for v in test]
    assert Image.open(tmp_path / f"{test[0]['video_id']}.png").size == (6 * 64 + 5 * 4, 64)


def test_an_imagined_board_must_be_the_plans_own_board(scene_world):
    """A model that imagines the word spelled in the scene's letters whatever the plan (as ecsm_copy did for a
    plan naming a color the scene lacks: it moved the scene's letter of that name): only the plans that build
    that board are accepted, not the one naming an absent color, nor the word's letters in the wrong slots."""
    world, scene, frame = scene_world
    reader = TruthReader()
    reader.tell(frame, Reading([None] * N_SLOTS, [p.obj for p in scene.placements]))
    plans = _plans(scene)
    spelled = _truth_imaginer(world, scene, reader)(frame, "", plans[:1], 0)[0]
    result = spell(scene.word, frame, reader, Plans(plans), lambda f, task, ps, seed: np.stack([spelled] * len(ps)),
                   k=len(plans))
    assert [c.final.word for c in result.candidates] == [scene.word] * 4
    assert [c.accepted for c in result.candidates] == [True, True, False, False]
    assert result.candidates[2].planned_board[1:] == tuple(scene.word_objects[1:])
    assert result.candidates[2].planned_board[0] != scene.word_objects[0]


@pytest.mark.parametrize("args, fragment", [  # the bad-argument cases that need no torch are in test_cli too
    (["spell", "quiz", "--seed", "1", "--image", "x.png"], "give one of --seed N"),
    (["spell", "quiz", "--seed", "1", "--k", "0"], "--k must be from 1 to 64"),
    (["spell", "quiz", "--seed", "-2"], "--seed must be at least 0"),
    (["spell", "quiz", "--image", "nowhere.png"], "no such file"),
    (["spell", "QU1Z", "--seed", "1"], "not a 4-letter word"),
    (["spell", "quiz", "--seed", "1", "--gif", "/proc/seepp/x.gif"], "cannot write into /proc/seepp"),
])
def test_spell_refuses_bad_arguments_in_one_line(tmp_path, args, fragment):
    result = subprocess.run([sys.executable, "-m", "seepp.cli", *args], capture_output=True, text=True, cwd=tmp_path,
                            timeout=120)
    said = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(said) == 1 and fragment in said[0], result.stderr[-500:]


def _planned_board(steps: list[str]) -> list[dict | None] | None:
    """The board a plan's steps build, as spell --json writes boards (None: the plan breaks a rule)."""
    try:
        board = execute_plan([parse_action(step) for step in steps])
    except GrammarError:
        return None
    return [None if o is None else {"letter": o.letter, "color": o.color} for o in board]


@pytest.mark.slow
def test_seepp_spell_runs_the_loop_with_trained_models(ci_dataset, ci_params, tiny_ocr, tmp_path):
    """The command on tiny trained models (OCR, planner, CSM): the JSON says what was considered,
    chosen and executed, the exit code says whether a plan was accepted; the GIF shows the chosen plan
    imagined beside executed, or, none accepted, every plan imagined."""
    from PIL import Image

    from dataclasses import replace

    from seepp.data.manifest import read_frames, read_videos
    from seepp.data.splits import train_test
    from seepp.planner.train import train_planner
    from seepp.video.conditioning import Conditioner
    from seepp.video.data import read_sequences
    from seepp.video.train import train_video

    train, _ = train_test(read_videos(ci_dataset).to_pylist(), "random")
    train_planner(train, replace(check_params(ci_params).planner, epochs=2), tmp_path / "planner",
                  show_progress=False)
    params = replace(check_params({**ci_params, "model": "csm"}).video, epochs=1)
    train_video(params, read_sequences(read_frames(ci_dataset), train, "keyframe"), Conditioner.build("csm", train),
                tmp_path / "video", show_progress=False, resume_dir=tmp_path / "resume")
    gif = tmp_path / "spell.gif"
    result = subprocess.run([sys.executable, "-m", "seepp.cli", "spell", "Spell the word QUIZ", "--seed", "3",
                             "--k", "3", "--json", "--gif", str(gif), "--model", str(tmp_path / "video"),
                             "--planner", str(tmp_path / "planner"), "--ocr", str(tiny_ocr["dir"])],
                            capture_output=True, text=True, cwd=REPO, timeout=300)
    assert result.returncode in (0, 1), result.stderr[-2000:]
    summary = json.loads(result.stdout)
    assert summary["task"] == "Spell the word QUIZ" and len(summary["seen"]) >= 1
    assert 1 <= len(summary["plans"]) + summary["unparsed_plans"] + summary["duplicate_plans"] <= 3
    for entry in summary["plans"]:
        assert len(entry["imagined_boards"]) == 5
        assert entry["accepted"] == (entry["imagined_boards"][-1] == "QUIZ"
                                     and entry["imagined_final"]["board"] == _planned_board(entry["steps"]))
    assert (result.returncode == 0) == (summary["chosen"] is not None)
    assert gif.is_file() == bool(summary["plans"]) and summary["gif"] == (str(gif) if summary["plans"] else None)
    if summary["plans"]:
        shown = 2 if summary["chosen"] is not None else len(summary["plans"])  # imagined, executed | each plan
        with Image.open(gif) as frames:
            assert frames.n_frames == 5 and frames.size[0] == 128 * shown
