"""The planner's training corpus: each training video's plan as text, with the same scenes
in every order the scripted policy allows and with the color names permuted, written in
each task's canonical letters (letters.py); and texts the dataset holds too few of: its
scenes with more objects on the table, words with a letter three or four times."""

from __future__ import annotations

import random

from seepp.core.grammar import (COLORS, WORD_LENGTH, Action, Obj, execute_plan, parse_action, planner_sequence,
                                scene_listing)
from seepp.core.policy import plan_actions, valid_orders
from seepp.data.manifest import video_objects
from seepp.planner.letters import canonical_alphabet, rename_action, rename_obj


def _recolor(obj: Obj, mapping: dict[str, str]) -> Obj:
    return Obj(mapping[obj.color], obj.letter)


def in_listing_order(plan: list[Action], scene: list[Obj]) -> list[Action]:
    """The same plan with the k-th step that moves a letter moving the k-th object of that
    letter in the scene's listing. Which of two same-letter objects a video moved first is
    a coin flip the planner cannot learn; a rule it reads off its prompt it can (at 16
    epochs, free plans were valid for 55 % of test words with a repeated letter, 98 % of
    the others). Any assignment spells the word: colors are not part of the task."""
    listing = scene_listing(scene)
    moved: dict[Obj, Obj] = {}
    for action in plan:
        same_letter = [o for o in listing if o.letter == action.obj.letter]
        moved[action.obj] = same_letter[sum(o.letter == action.obj.letter for o in moved)]
    return [Action(moved[a.obj], a.slot, a.side, a.reference and moved[a.reference]) for a in plan]


def training_texts(videos: list[dict], scene_aware: bool, augment_orders: bool, recolorings: int = 0,
                   seed: int = 0) -> list[str]:
    """The planner's corpus from training videos: each video's own plan; with
    augment_orders, the same objects placed in every other order the policy allows; with
    `recolorings`, that many copies of each scene and plan with the 6 color names
    consistently permuted (colors are only names to the planner: the lookup it must
    learn is "which color is this letter in the scene"). A scene-aware plan moves
    same-letter objects in listing order (in_listing_order). Each text is in its task's
    canonical letters (canonical_alphabet), as the planner reads and writes them."""
    rng = random.Random(seed)
    texts = []
    for video in videos:
        actions = [parse_action(text) for text in video["plan"]]
        word_objects = tuple(execute_plan(actions))
        orders = valid_orders() if augment_orders else [None]
        for copy in range(1 + recolorings):
            shuffled = list(COLORS)
            if copy:
                rng.shuffle(shuffled)
            mapping = dict(zip(COLORS, shuffled))
            objects = tuple(_recolor(o, mapping) for o in word_objects)
            scene = [_recolor(o, mapping) for o in video_objects(video)] if scene_aware else None
            for order in orders:
                plan = [Action(_recolor(a.obj, mapping), a.slot, a.side, a.reference and _recolor(a.reference, mapping))
                        for a in actions] if order is None else plan_actions(objects, order)
                if scene is not None:
                    plan = in_listing_order(plan, scene)
                texts.append(_canonical_text(video["word"], plan, scene))
    return texts


def _canonical_text(word: str, plan: list[Action], scene: list[Obj] | None) -> str:
    alphabet = canonical_alphabet(word, scene)
    return planner_sequence("".join(alphabet[letter] for letter in word), [rename_action(a, alphabet) for a in plan],
                            None if scene is None else [rename_obj(o, alphabet) for o in scene])


# Texts the dataset lacks, as shares of the corpus above, and the most objects a clutter prompt lists: fixed
# a priori (a table the camera shows with room between 12 letters), never tuned on the robustness suite's
# scenes. Constants, not PlannerParams options, while seepp/core/params.py (every stage's dep) is unchanged:
# options due with its next change, as `planner` is (docs/planner.md).
CLUTTER_SHARE, REPEAT_SHARE, MAX_OBJECTS = 0.2, 0.1, 12


def lacking_texts(videos: list[dict], n_corpus: int, seed: int = 0) -> list[str]:
    """What a scene-aware corpus of n_corpus texts gains: clutter texts and repeated-letter texts."""
    return (clutter_texts(videos, round(CLUTTER_SHARE * n_corpus), MAX_OBJECTS, seed)
            + repeat_texts(videos, round(REPEAT_SHARE * n_corpus), seed))


def _training_letters(videos: list[dict]) -> list[str]:
    """The letters the training scenes show (the unseen split's lack F, J, Q, X; canonical letters hide them
    from the model anyway, but a made-up text should not be the first to hold one)."""
    return sorted({o.letter for video in videos for o in video_objects(video)})


def _with_distractors(scene: list[Obj], extra: int, letters: list[str], rng: random.Random) -> list[Obj]:
    """`scene` and `extra` more objects, each a color-letter pair it does not hold yet."""
    pool = [Obj(color, letter) for letter in letters for color in COLORS if Obj(color, letter) not in scene]
    return scene + rng.sample(pool, extra)


def clutter_texts(videos: list[dict], n: int, max_objects: int, seed: int = 0) -> list[str]:
    """n texts, each a training video's plan with 1 to max_objects - 6 more distractors in its prompt. Trained
    on 6-object prompts alone, the planner never saw [SEP] anywhere but at one position and wrote no
    parsable plan for 8 objects (the robustness suite's clutter axis)."""
    rng = random.Random(f"clutter {seed}")
    letters = _training_letters(videos)
    texts = []
    for _ in range(n):
        video = videos[rng.randrange(len(videos))]
        objects = video_objects(video)
        scene = _with_distractors(objects, rng.randint(1, max_objects - len(objects)), letters, rng)
        plan = in_listing_order([parse_action(text) for text in video["plan"]], scene)
        texts.append(_canonical_text(video["word"], plan, scene))
    return texts


def repeat_texts(videos: list[dict], n: int, seed: int = 0) -> list[str]:
    """n texts, each a word with one letter 3 or 4 times (each copy its own color, as the renderer makes
    them) in a scene of the dataset's size, placed in a policy order drawn at random. The dataset's words
    hold almost none, and the planner wrote valid plans for 16 % of them (the suite's repeats axis)."""
    rng = random.Random(f"repeats {seed}")
    letters = _training_letters(videos)
    scene_size = len(video_objects(videos[0]))  # the dataset's (the planner knows no simulator: its layer)
    texts = []
    for _ in range(n):
        count = rng.choice((3, 4))
        repeated, other = rng.sample(letters, 2)
        word = [repeated] * count + [other] * (WORD_LENGTH - count)
        rng.shuffle(word)
        colors = rng.sample(COLORS, WORD_LENGTH)  # distinct colors, so the copies are distinct objects
        word_objects = tuple(Obj(color, letter) for color, letter in zip(colors, word))
        scene = _with_distractors(list(word_objects), scene_size - WORD_LENGTH, letters, rng)
        plan = in_listing_order(plan_actions(word_objects, rng.choice(valid_orders())), scene)
        texts.append(_canonical_text("".join(word), plan, scene))
    return texts
