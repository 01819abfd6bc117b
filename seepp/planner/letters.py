"""Canonical letters: the planner reads and writes each task's letters renamed by where they
first appear, the word's first letter as A, its next new letter as B, ..., then the scene's
other letters, so "Spell the word QUIZ" reaches the model as "Spell the word A B C D".

Why: a language model trained from scratch never writes a token its corpus lacks. On the
unseen split no training word holds F, J, Q or X, so the committed planner (real letter
names) spelled 0 of 381 unseen test words freely. Letters are only names to the planner;
what it must learn is which slot each of the word's letters goes to and which color that
letter has in the scene. Renamed, every task uses the same few letter tokens, and a word
of letters no training scene showed is, to the model, one it has seen.
"""

from __future__ import annotations

from seepp.core.grammar import LETTERS, Action, Obj, scene_listing


def canonical_alphabet(word: str, scene: list[Obj] | None) -> dict[str, str]:
    """Real letter -> the model's letter, a bijection of the 26: the word's letters in order
    of first appearance, then the scene's others in listing order, then the rest A-Z."""
    order = list(dict.fromkeys([*word, *(o.letter for o in scene_listing(scene or []))]))
    order += [letter for letter in LETTERS if letter not in order]
    return dict(zip(order, LETTERS))


def rename_obj(obj: Obj, alphabet: dict[str, str]) -> Obj:
    return Obj(obj.color, alphabet[obj.letter])


def rename_action(action: Action, alphabet: dict[str, str]) -> Action:
    return Action(rename_obj(action.obj, alphabet), action.slot, action.side,
                  action.reference and rename_obj(action.reference, alphabet))


def inverse(alphabet: dict[str, str]) -> dict[str, str]:
    return {model: real for real, model in alphabet.items()}
