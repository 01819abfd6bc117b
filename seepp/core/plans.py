"""Plan validity: whether a plan spells its word, a plan grounded on a scene's own objects, and whether a
scene holds the word's letters at all.

Symbolic (no simulator): the planner's evaluation, the loop's symbolic check and `seepp plan`
all judge plans with these.
"""

from __future__ import annotations

from seepp.core.grammar import N_SLOTS, Action, GrammarError, Obj, apply_action


def correct_actions(word: str, actions: list[Action]) -> int:
    """How many leading actions are executable and put the word's letter in their slot."""
    board: list[Obj | None] = [None] * N_SLOTS
    for n, action in enumerate(actions[:N_SLOTS]):
        try:
            board = apply_action(board, action)
        except GrammarError:
            return n
        if action.obj.letter != word[board.index(action.obj)]:
            return n
    return min(len(actions), N_SLOTS)


def is_valid(word: str, actions: list[Action]) -> bool:
    """A valid plan spells the word (colors aside: a blind planner cannot see them)."""
    return len(actions) == N_SLOTS and correct_actions(word, actions) == N_SLOTS


def ground(actions: list[Action], scene: list[Obj], by_color: bool) -> list[Action] | None:
    """The plan with each object replaced by a scene object: the same color and letter
    (by_color), or else the same letter, preferring the named color. None if impossible."""
    chosen: dict[Obj, Obj] = {}
    grounded = []
    for action in actions:
        free = [o for o in scene if o not in chosen.values() and o.letter == action.obj.letter]
        exact = [o for o in free if o == action.obj]
        if not (exact if by_color else free):
            return None
        chosen[action.obj] = (exact or free)[0]
        reference = chosen.get(action.reference) if action.reference else None
        if action.reference and reference is None:
            return None
        grounded.append(Action(chosen[action.obj], action.slot, action.side, reference))
    return grounded


def missing_letters(word: str, objects: list[Obj]) -> list[str]:
    """The word's letters a scene holds too few of (in order): with any, no plan can spell the word there."""
    return [ch for ch in sorted(set(word)) if word.count(ch) > sum(o.letter == ch for o in objects)]
