"""The planner's training corpus: each training video's plan as text, with the same scenes
in every order the scripted policy allows and with the color names permuted, written in
each task's canonical letters (letters.py)."""

from __future__ import annotations

import random

from seepp.core.grammar import COLORS, Action, Obj, execute_plan, parse_action, planner_sequence, scene_listing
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
