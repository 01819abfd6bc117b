"""The planner: its judge, its tokenizer, a tiny real training run, the CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest

from seepp.core.grammar import COLORS, Action, Obj, task_text
from seepp.core.policy import plan_actions, sample_order
from seepp.core.plans import correct_actions, ground, is_valid
from seepp.sim.scene import sample_scene
from tests.conftest import REPO

M, A, T, E = Obj("red", "M"), Obj("blue", "A"), Obj("green", "T"), Obj("red", "E")


def test_validity_checker_on_hand_made_plans():
    valid = [Action(A, slot=1), Action(M, side="left", reference=A), Action(T, side="right", reference=A),
             Action(E, side="right", reference=T)]
    assert is_valid("MATE", valid) and correct_actions("MATE", valid) == 4
    wrong_letter = valid[:3] + [Action(Obj("red", "S"), side="right", reference=T)]
    assert not is_valid("MATE", wrong_letter) and correct_actions("MATE", wrong_letter) == 3
    wrong_order = [Action(A, slot=0)] + valid[1:]  # A placed where M belongs
    assert correct_actions("MATE", wrong_order) == 0
    unplaced_reference = [Action(A, slot=1), Action(E, side="right", reference=T)]
    assert correct_actions("MATE", unplaced_reference) == 1 and not is_valid("MATE", unplaced_reference)
    assert not is_valid("MATE", valid[:3])  # too short


def test_grounding_maps_plan_objects_onto_the_scene():
    scene = [Obj("purple", "M"), A, T, E, Obj("blue", "M"), Obj("green", "Z")]
    plan = [Action(M, slot=0), Action(A, side="right", reference=M)]
    assert ground(plan, scene, by_color=True) is None  # no red M in the scene
    grounded = ground(plan, scene, by_color=False)
    assert grounded[0].obj == Obj("purple", "M") and grounded[1].reference == Obj("purple", "M")


def synthetic_videos(n, seed=0):
    """Video rows as the manifest has them (word, objects, plan), without rendering."""
    from seepp.data.words import load_words

    rng = np.random.default_rng(seed)
    words = [w for w in load_words("english-words:web2") if len(set(w)) == 4]
    videos = []
    for word in rng.choice(words, n, replace=False):
        scene = sample_scene(str(word), COLORS, frozenset(), rng)
        videos.append({"word": str(word), "task": task_text(str(word)),
                       "objects": [{"letter": p.obj.letter, "color": p.obj.color} for p in scene.placements],
                       "plan": [a.text for a in plan_actions(scene.word_objects, sample_order(rng))]})
    return videos


def test_recoloring_permutes_colors_consistently():
    from seepp.core.grammar import parse_planner_sequence
    from seepp.planner.corpus import training_texts

    video = synthetic_videos(1)[0]
    texts = training_texts([video], scene_aware=True, augment_orders=False, recolorings=3, seed=1)
    assert len(texts) == 4 and len(set(texts)) > 1
    for text in texts:
        word, actions = parse_planner_sequence(text)
        scene = text.split("[SCENE]")[1].split("[SEP]")[0].split()
        objects = {Obj(scene[i + 1], scene[i]) for i in range(0, len(scene), 2)}  # "F purple": letter, color
        assert word == "ABCD" and is_valid(word, actions)  # canonical letters: the word's are A B C D
        assert all(a.obj in objects for a in actions)  # the plan names the recolored scene's objects


def test_repeated_letters_are_moved_in_listing_order():
    from seepp.core.grammar import parse_planner_sequence
    from seepp.planner.corpus import training_texts

    scene = sample_scene("LOOK", COLORS, frozenset(), np.random.default_rng(0))
    first, second = [o for o in scene.word_objects if o.letter == "O"]  # board slots 1 and 2
    swapped = [o if o.letter != "O" else {first: second, second: first}[o] for o in scene.word_objects]
    videos = [{"word": "LOOK", "objects": [{"letter": p.obj.letter, "color": p.obj.color} for p in scene.placements],
               "plan": [a.text for a in plan_actions(tuple(objects), [1, 0, 2, 3])]}
              for objects in (scene.word_objects, swapped)]  # the same scene, its two O's swapped on the board
    texts = training_texts(videos, scene_aware=True, augment_orders=False)
    assert texts[0] == texts[1]  # one rule, whichever O the video moved first
    word, actions = parse_planner_sequence(texts[0])
    assert is_valid(word, actions)
    listed = [Obj(o.color, "B") for o in sorted((first, second), key=lambda o: o.color)]  # O is B in LOOK = ABBC
    assert [a.obj for a in actions if a.obj.letter == "B"] == listed  # O in slot 1 is moved first
    blind = training_texts(videos, scene_aware=False, augment_orders=False)
    assert blind[0] != blind[1]  # a blind planner's plan keeps its colors: it has no listing


def _text_scene(text: str) -> list[Obj]:
    listed = text.split("[SCENE]")[1].split("[SEP]")[0].split()
    return [Obj(listed[i + 1], listed[i]) for i in range(0, len(listed), 2)]  # "F purple": letter, color


def test_clutter_texts_list_more_objects_and_plan_among_them():
    from collections import Counter

    from seepp.core.grammar import parse_planner_sequence
    from seepp.planner.corpus import clutter_texts

    videos = synthetic_videos(10)
    texts = clutter_texts(videos, 40, max_objects=12, seed=0)
    assert texts == clutter_texts(videos, 40, max_objects=12, seed=0) != clutter_texts(videos, 40, 12, seed=1)
    sizes = Counter()
    for text in texts:
        word, actions = parse_planner_sequence(text)
        scene = _text_scene(text)
        sizes[len(scene)] += 1
        assert len(set(scene)) == len(scene)  # every object once
        assert is_valid(word, actions) and all(a.obj in scene for a in actions)
    assert min(sizes) >= 7 and max(sizes) == 12 and len(sizes) >= 4  # 1 to 6 more than a training scene's 6


def test_repeat_texts_hold_a_letter_three_or_four_times_each_copy_its_own_object():
    from collections import Counter

    from seepp.core.grammar import parse_planner_sequence
    from seepp.planner.corpus import repeat_texts

    texts = repeat_texts(synthetic_videos(10), 40, seed=0)
    repeats = Counter()
    for text in texts:
        word, actions = parse_planner_sequence(text)
        scene = _text_scene(text)
        count = max(Counter(word).values())
        repeats[count] += 1
        assert len(scene) == len(set(scene)) == 6
        assert is_valid(word, actions) and all(a.obj in scene for a in actions)
        assert len({a.obj for a in actions}) == 4  # four distinct objects moved, copies of one letter among them
    assert set(repeats) == {3, 4}


def test_the_corpus_is_in_canonical_letters():
    from seepp.core.grammar import parse_action, parse_planner_sequence
    from seepp.data.manifest import video_objects
    from seepp.planner.corpus import in_listing_order, training_texts
    from seepp.planner.letters import canonical_alphabet, inverse, rename_action

    scene = sample_scene("LOOK", COLORS, frozenset(), np.random.default_rng(0))
    alphabet = canonical_alphabet("LOOK", [p.obj for p in scene.placements])
    assert sorted(alphabet) == sorted(alphabet.values()) == list("ABCDEFGHIJKLMNOPQRSTUVWXYZ")
    assert [alphabet[letter] for letter in "LOOK"] == ["A", "B", "B", "C"]  # by first appearance
    video = synthetic_videos(1, seed=3)[0]
    (text,) = training_texts([video], scene_aware=True, augment_orders=False)
    word, actions = parse_planner_sequence(text)
    assert word == "ABCD" != video["word"]
    objects = video_objects(video)
    real = in_listing_order([parse_action(t) for t in video["plan"]], objects)
    assert [rename_action(a, inverse(canonical_alphabet(video["word"], objects))) for a in actions] == real


def test_tokenizer_spells_words_and_knows_every_letter():
    from seepp.planner.corpus import training_texts
    from seepp.planner.train import train_tokenizer

    tokenizer = train_tokenizer(training_texts(synthetic_videos(3), scene_aware=False, augment_orders=False))
    assert tokenizer.tokenize("Spell the word MATE [SEP] Pick and place [ARG1] F purple") == [
        "Spell", "the", "word", "M", "A", "T", "E", "[SEP]", "Pick", "and", "place", "[ARG1]", "F", "purple"]
    vocabulary = tokenizer.get_vocab()
    assert all(letter in vocabulary for letter in "ABCDEFGHIJKLMNOPQRSTUVWXYZ")
    assert not any("]" in token and not token.startswith("[") for token in vocabulary)


@pytest.fixture(scope="module")
def tiny_planner(tmp_path_factory):
    from seepp.core.params import PlannerParams
    from seepp.planner.decoding import Planner
    from seepp.planner.train import train_planner

    videos = synthetic_videos(40)
    params = PlannerParams(base_model=None, scene_aware=True, augment_orders=True, recolorings=0,
                           n_layer=2, n_embd=64, n_head=4, epochs=6, batch_size=32, learning_rate=3e-3, seed=0)
    out = tmp_path_factory.mktemp("planner")
    held_out = [v for v in synthetic_videos(12, seed=1) if v["word"] not in {t["word"] for t in videos}]
    info = train_planner(videos, params, out, show_progress=False, held_out=held_out)
    return Planner(out), videos, info | {"dir": out}


def test_the_planners_training_draw_is_train_seed_and_null_is_the_seed(tmp_path):
    """One epoch of a tiny planner: train_seed null trains as train_seed = seed to the bit, another draws
    other weights (the init, the batch order and the corpus's extra texts)."""
    import torch

    from seepp.core.params import PlannerParams
    from seepp.planner.train import train_planner

    videos = synthetic_videos(20)
    def weights(train_seed):
        params = PlannerParams(scene_aware=True, recolorings=1, n_layer=1, n_embd=32, n_head=2, epochs=1,
                               batch_size=16, seed=0, train_seed=train_seed)
        train_planner(videos, params, tmp_path / str(train_seed), show_progress=False)
        from safetensors.torch import load_file
        return load_file(tmp_path / str(train_seed) / "model.safetensors")

    null, same, other = weights(None), weights(0), weights(1)
    assert all(torch.equal(null[k], same[k]) for k in null)
    assert not all(torch.equal(null[k], other[k]) for k in null)


def test_decoding_is_transformers_gpt2s(tiny_planner):
    """seepp.planner.gpt2 reads the folder transformers saved and computes what GPT2LMHeadModel does:
    the logits of a prompt (and of a token after it, from the cache), greedy and sampled plans."""
    import torch
    from transformers import AutoTokenizer, GPT2LMHeadModel

    from seepp.core.grammar import planner_prompt
    from seepp.data.manifest import video_objects
    from seepp.planner.decoding import MAX_PLAN_TOKENS

    planner, videos, _ = tiny_planner
    theirs = GPT2LMHeadModel.from_pretrained(planner.model_dir).eval()
    tokenizer = AutoTokenizer.from_pretrained(planner.model_dir)
    video = videos[0]
    prompt = planner_prompt(video["word"], video_objects(video))
    ids = tokenizer(prompt, return_tensors="pt")["input_ids"]
    assert planner.tokenizer.encode(prompt) == ids[0].tolist()
    with torch.no_grad():
        full = theirs(ids).logits
        ours, cache = planner.model(ids[:, :-1])
        assert torch.allclose(ours, full[:, -2], atol=1e-5)
        ours, _ = planner.model(ids[:, -1:], cache)
        assert torch.allclose(ours, full[:, -1], atol=1e-5)
    for n in (1, 4):
        torch.manual_seed(3)
        written = theirs.generate(ids, max_new_tokens=min(MAX_PLAN_TOKENS, theirs.config.n_positions - ids.shape[1]),
                                  do_sample=n > 1, num_return_sequences=n, top_k=0,
                                  eos_token_id=tokenizer.eos_token_id, pad_token_id=tokenizer.pad_token_id)
        texts = [f"{prompt} {tokenizer.decode(row, skip_special_tokens=False)}" for row in written[:, ids.shape[1]:]]
        assert planner.generate_texts(video["word"], video_objects(video), n, seed=3, constrained=False) == texts


def test_the_held_out_loss_is_reported_each_epoch_and_falls(tiny_planner):
    *_, info = tiny_planner
    losses = info["held_out_loss_by_epoch"]
    assert len(losses) == 6 and info["held_out_loss"] == pytest.approx(losses[-1], abs=1e-4)
    assert losses[-1] < losses[0] / 2  # words it never trained on: the grammar and the scene lookup carry over


def test_a_tiny_planner_learns_to_write_parseable_plans(tiny_planner):
    from seepp.data.manifest import video_objects
    from seepp.planner.corpus import CLUTTER_SHARE, REPEAT_SHARE

    planner, videos, info = tiny_planner
    orders = 40 * 8  # every policy-valid order of each scene, then the texts the dataset lacks
    assert info["examples"] == orders + round(CLUTTER_SHARE * orders) + round(REPEAT_SHARE * orders) == 416
    assert planner.scene_aware
    # free decoding, the language model alone, has learned the grammar's templates ...
    free = [planner.plan(v["word"], video_objects(v), constrained=False)[0] for v in videos[:10]]
    assert sum(p is not None for p in free) >= 8
    # ... but not yet to spell (60 steps); constrained decoding makes every plan valid
    constrained = [planner.plan(v["word"], video_objects(v))[0] for v in videos[:10]]
    valid = lambda plans: sum(p is not None and is_valid(v["word"], p) for v, p in zip(videos, plans))  # noqa: E731
    assert valid(free) < valid(constrained) == 10


def test_a_canonical_letters_planner_plans_a_relettered_task_as_the_relettered_plan(tiny_planner):
    """Rename every letter of a task (word and scene) by one permutation: the planner's free
    plan is the old plan renamed, right or wrong, so a word of letters no training word
    holds is planned as well as its twin (on the unseen split, every test word holds F, J, Q or X)."""
    import random

    from seepp.data.manifest import video_objects
    from seepp.planner.letters import rename_action, rename_obj

    planner, videos, _ = tiny_planner
    assert planner.canonical_letters
    trained = {letter for v in videos for letter in v["word"]}
    parsed = 0
    for i, video in enumerate(videos[:6]):
        letters = list("ABCDEFGHIJKLMNOPQRSTUVWXYZ")
        random.Random(i).shuffle(letters)
        rarest = sorted(letters, key=lambda ch: (ch in trained, ch))
        shuffled = dict(zip(dict.fromkeys(video["word"] + "".join(letters)), rarest))
        word, scene = video["word"], video_objects(video)
        renamed_word = "".join(shuffled[ch] for ch in word)
        (plan,) = planner.plan(word, scene, constrained=False)
        (renamed,) = planner.plan(renamed_word, [rename_obj(o, shuffled) for o in scene], constrained=False)
        assert renamed == (None if plan is None else [rename_action(a, shuffled) for a in plan])
        parsed += renamed is not None
    assert parsed >= 4  # plans, not only the Nones of a planner that writes nothing
    assert not set(renamed_word) <= trained  # the last twin spells a letter no training word holds


def test_constrained_decoding_only_writes_valid_plans(tiny_planner):
    from seepp.data.manifest import video_objects

    planner, videos, _ = tiny_planner  # barely trained: free decoding makes mistakes
    for video in videos[:6]:
        scene = video_objects(video)
        for actions in planner.plan(video["word"], scene, n=3, seed=2, constrained=True):
            assert actions is not None and is_valid(video["word"], actions)
            assert all(a.obj in scene for a in actions)


def test_valid_next_actions_extend_the_placed_run():
    from seepp.planner.decoding import valid_next_actions

    scene = [M, A, T, E, Obj("blue", "T"), Obj("green", "Z")]
    first = valid_next_actions("MATE", [None] * 4, scene)
    assert {(a.slot, a.obj) for a in first} == {(0, M), (1, A), (2, T), (2, Obj("blue", "T")), (3, E)}
    later = valid_next_actions("MATE", [None, A, None, None], scene)
    assert {(a.side, a.obj, a.reference) for a in later} == {
        ("left", M, A), ("right", T, A), ("right", Obj("blue", "T"), A)}
    blind = valid_next_actions("MATE", [M, A, T, None], None)
    assert {a.obj.color for a in blind} == set(COLORS)  # any color of E: none is on the board yet
    assert all(a.obj.letter == "E" and a.side == "right" and a.reference == T for a in blind)
    meme = valid_next_actions("MEME", [Obj("red", "M"), Obj("red", "E"), None, None], None)
    assert Obj("red", "M") not in {a.obj for a in meme} and len(meme) == 5  # the second M: another color


def test_sampling_gives_several_plans(tiny_planner):
    from seepp.data.manifest import video_objects

    planner, videos, _ = tiny_planner
    word, scene = videos[0]["word"], video_objects(videos[0])
    plans = planner.plan(word, scene, n=4, seed=1)
    assert plans == planner.plan(word, scene, n=4, seed=1)  # the seed fixes the samples
    texts = {tuple(a.text for a in p) for p in plans}
    assert len(texts) > 1  # samples, not four copies of the greedy plan
    assert all(is_valid(word, p) for p in plans)  # constrained decoding holds for every sample


def seepp(*args):
    return subprocess.run([sys.executable, "-m", "seepp.cli", *args], capture_output=True, text=True, cwd=REPO,
                          timeout=120)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["Spell the word MAT3", "Spell the word MATES", "Write the word MATE", ""])
def test_plan_rejects_bad_tasks(task):
    result = seepp("plan", task)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr


@pytest.mark.slow
def test_plan_without_a_model_says_how_to_train_it(tmp_path):
    result = seepp("plan", "Spell the word MATE", "--model", str(tmp_path / "none"))
    assert result.returncode == 2 and "dvc repro planner_train" in result.stderr


@pytest.mark.slow
def test_plan_cli_prints_json_for_a_scene(tiny_planner, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    planner, videos, _ = tiny_planner
    video = videos[0]
    from seepp.data.schemas import VIDEOS

    columns = pa.schema([VIDEOS.field("video_id"), VIDEOS.field("objects")])  # what `plan --scene` reads
    pq.write_table(pa.Table.from_pylist([{"video_id": "v00000", "objects": video["objects"]}], schema=columns),
                   tmp_path / "videos.parquet")
    model_dir = str(planner.model_dir)
    task = f"Spell the word {video['word']}"
    result = seepp("plan", task, "--model", model_dir, "--manifests", str(tmp_path), "--scene", "v00000",
                   "--json", "--num-plans", "2")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["task"] == task and len(out["plans"]) == 2
    for entry in out["plans"]:
        assert isinstance(entry["valid"], bool)
        for step in entry["steps"]:
            assert set(step) == {"text", "color", "letter", "relation", "reference"}
    missing_scene = seepp("plan", task, "--model", model_dir)
    assert missing_scene.returncode == 2 and "scene-aware" in missing_scene.stderr and "--seed N" in missing_scene.stderr
    # as a user types it: the bare word in lower case, on a fresh scene sampled for it
    fresh = seepp("plan", video["word"].lower(), "--model", model_dir, "--seed", "3", "--json")
    assert fresh.returncode == 0, fresh.stderr
    out = json.loads(fresh.stdout)
    assert out["task"] == task and all(any(o.endswith(" " + ch) for o in out["objects"]) for ch in video["word"])


def test_fine_tuning_starts_from_a_saved_model(tiny_planner, tmp_path):
    """planner.base_model as a local folder goes through from_pretrained, as gpt2-medium would."""
    from dataclasses import replace

    from seepp.core.params import PlannerParams
    from seepp.data.manifest import video_objects
    from seepp.planner.decoding import Planner
    from seepp.planner.train import train_planner

    planner, videos, _ = tiny_planner
    params = PlannerParams(base_model=str(planner.model_dir), scene_aware=True,
                           augment_orders=False, recolorings=0, n_layer=1, n_embd=8, n_head=1, epochs=1,
                           batch_size=16, learning_rate=1e-4, seed=0)
    train_planner(videos, params, tmp_path / "tuned", show_progress=False)
    tuned = Planner(tmp_path / "tuned")
    assert tuned.model.config["n_layer"] == planner.model.config["n_layer"]  # the base's architecture, not n_layer=1
    assert tuned.plan(videos[0]["word"], video_objects(videos[0]))[0] is not None
    from seepp.core.errors import SeeppError

    with pytest.raises(SeeppError, match="cannot be loaded here"):
        train_planner(videos, replace(params, base_model=str(tmp_path / "no-such-model")), tmp_path / "x",
                      show_progress=False)


@pytest.mark.slow
def test_bench_plan_prints_json_rows_for_each_mode(tiny_planner):
    planner, _, _ = tiny_planner
    result = seepp("bench", "plan", "--model", str(planner.model_dir), "--plans", "8", "--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert [(row["mode"], row["plans"]) for row in rows] == [
        ("greedy, free", 8), ("greedy, constrained", 8), ("sampled x8, constrained", 8)]
    assert all(row["plans_per_s"] > 0 for row in rows)
    assert seepp("bench", "plan", "--plans", "0").returncode == 2


@pytest.mark.slow
def test_the_planner_is_logged_as_an_mlflow_transformers_model(tiny_planner, tmp_path, monkeypatch):
    """The planner stage's model logging: MLflow gives back a text-generation pipeline that
    continues a prompt as the saved planner does (greedy)."""
    import mlflow

    from seepp.core.grammar import planner_prompt
    from seepp.core.tracking import tracked_run
    from seepp.data.manifest import video_objects
    from seepp.planner.gpt2 import generate
    from seepp.planner.train import log_mlflow_model

    planner, videos, info = tiny_planner
    monkeypatch.setenv("SEEPP_MLFLOW_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    with tracked_run("planner_train", {}) as run:
        uri = log_mlflow_model(run, info["dir"])
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    pipeline = mlflow.transformers.load_model(uri)
    assert type(pipeline).__name__ == "TextGenerationPipeline"
    prompt = planner_prompt(videos[0]["word"], video_objects(videos[0]))
    ids = pipeline.tokenizer(prompt, return_tensors="pt")["input_ids"]
    ours = generate(planner.model, ids[0].tolist(), 1, 12, planner.tokenizer.eos_token_id,
                    planner.tokenizer.pad_token_id, sample=False)
    theirs = pipeline.model.generate(ids, max_new_tokens=12, do_sample=False)[:, ids.shape[1]:]
    assert ours.tolist() == theirs.tolist()
    assert mlflow.MlflowClient().get_run(run.run_id).info.status == "FINISHED"


@pytest.mark.parametrize("planner_writes", ["the truth", "nothing"])
def test_planner_evaluation_scores_rendered_test_videos_by_their_letters(ci_dataset, planner_writes):
    from seepp.core.grammar import parse_action
    from seepp.data.manifest import read_videos
    from seepp.evaluation.planner import evaluate

    class Stub:  # the planner's interface: hands back each video's own plan, or no plan
        scene_aware = True

        def plan(self, word, objects, constrained):
            truth = next(v for v in videos if v["word"] == word)["plan"]
            return [[parse_action(t) for t in truth] if planner_writes == "the truth" else None]

    videos = read_videos(ci_dataset).to_pylist()
    by_letters = evaluate(Stub(), [], videos, 64, show_progress=False)["free"]["videos_by_letters"]
    repeated = sum(len(set(v["word"])) < len(v["word"]) for v in videos)
    assert 0 < repeated < len(videos)  # the ci dataset has both kinds
    assert (by_letters["repeated"]["videos"], by_letters["distinct"]["videos"]) == (repeated, len(videos) - repeated)
    expected = 100.0 if planner_writes == "the truth" else 0.0
    assert by_letters["repeated"]["valid_plans"] == by_letters["distinct"]["valid_plans"] == expected
