"""The instruction grammar: the one owner of every sentence See-PP reads or writes.

The renderer labels frames with it, the planner is trained on its serialization, CSM's
concept dictionary is built from its tuples, and the parser inverts all of it.
"""

from __future__ import annotations

import re
import string
from dataclasses import dataclass

from seepp.core.errors import SeeppError

COLORS = ("red", "green", "blue", "yellow", "purple", "orange")
LETTERS = tuple(string.ascii_uppercase)
# Board slots, left to right as a person reads the board in the image.
SLOTS = ("leftmost quarter", "second quarter", "third quarter", "rightmost quarter")
N_SLOTS = len(SLOTS)
WORD_LENGTH = N_SLOTS
N_KEYFRAMES = N_SLOTS + 1  # a video's keyframes: the initial frame, then one after each of its actions
SIDES = ("left", "right")

VERB = "pick_place"
BOARD = "board"

# Planner serialization (DESIGN.md, after the paper). [SCENE] starts the scene-aware
# planner's inventory of the scene's objects, between the task and [SEP]. One change from
# the paper: an object is written letter first ("F purple", the paper's "purple F"). A causal
# language model writes left to right, so with the color first it must name the color of a
# letter it has not written yet; letter first, the color is a copy of what follows the same
# letter in the scene (or in an earlier step), which a small model learns (an induction lookup).
SEP, ARG1, ARG2, CSEP, EOS, SCENE = "[SEP]", "[ARG1]", "[ARG2]", "[CSEP]", "[EOS]", "[SCENE]"
SPECIAL_TOKENS = (SEP, ARG1, ARG2, CSEP, EOS, SCENE)

_COLOR = "|".join(COLORS)
_SLOT = "|".join(SLOTS)
_TASK_RE = re.compile(r"Spell the word (?P<word>\S+)")
_FIRST_RE = re.compile(
    rf"Pick and place the (?P<color>{_COLOR}) (?P<letter>[A-Z]) on the (?P<slot>{_SLOT}) of the board"
)
_LATER_RE = re.compile(
    rf"Pick and place the (?P<color>{_COLOR}) (?P<letter>[A-Z]) on the (?P<side>left|right) of the "
    rf"(?P<ref_color>{_COLOR}) (?P<ref_letter>[A-Z])"
)
_PLANNER_FIRST_RE = re.compile(
    rf"Pick and place {re.escape(ARG1)} (?P<letter>[A-Z]) (?P<color>{_COLOR}) {re.escape(ARG2)} (?P<slot>{_SLOT})"
)
_PLANNER_LATER_RE = re.compile(
    rf"Pick and place {re.escape(ARG1)} (?P<letter>[A-Z]) (?P<color>{_COLOR}) {re.escape(ARG2)} "
    rf"(?P<side>left|right) of (?P<ref_letter>[A-Z]) (?P<ref_color>{_COLOR})"
)


class GrammarError(SeeppError):
    """Text outside the grammar."""


def check_word(word: str) -> str:
    """A task word: exactly 4 capital letters A-Z."""
    if len(word) != WORD_LENGTH or not all(ch in LETTERS for ch in word):
        raise GrammarError(f"not a {WORD_LENGTH}-letter word in capitals A-Z: {word!r}")
    return word


def task_text(word: str) -> str:
    return f"Spell the word {check_word(word)}"


def parse_task(text: str) -> str:
    """The word of "Spell the word WORD"; anything else is a GrammarError."""
    match = _TASK_RE.fullmatch(text.strip())
    if match is None:
        raise GrammarError(f'not a task ("Spell the word WORD"): {text!r}')
    return check_word(match["word"])


@dataclass(frozen=True, order=True)
class Obj:
    """A color-letter object, one of 156."""

    color: str
    letter: str

    def __post_init__(self):
        if self.color not in COLORS:
            raise GrammarError(f"unknown color {self.color!r}; known: {', '.join(COLORS)}")
        if self.letter not in LETTERS:
            raise GrammarError(f"not a capital letter A-Z: {self.letter!r}")

    @property
    def concept(self) -> str:
        """The CSM concept name, e.g. "purple F"."""
        return f"{self.color} {self.letter}"

    @property
    def text(self) -> str:
        return f"the {self.color} {self.letter}"

    @property
    def planner_text(self) -> str:
        """The planner's serialization, letter first ("F purple"; see the note at SEP)."""
        return f"{self.letter} {self.color}"


@dataclass(frozen=True)
class CSMLabel:
    """CSM's (verb, object, relation, reference) tuple for one action."""

    verb: str
    object: str
    relation: str
    reference: str


@dataclass(frozen=True)
class Action:
    """Pick `obj` and place it on board slot `slot`, or beside `reference` on `side`."""

    obj: Obj
    slot: int | None = None
    side: str | None = None
    reference: Obj | None = None

    def __post_init__(self):
        absolute = self.slot is not None
        relative = self.side is not None and self.reference is not None
        if absolute == relative or (absolute and (self.side or self.reference)):
            raise GrammarError("an action names either a board slot or a side and a reference")
        if absolute and not 0 <= self.slot < N_SLOTS:
            raise GrammarError(f"slot must be 0..{N_SLOTS - 1}, got {self.slot}")
        if relative and self.side not in SIDES:
            raise GrammarError(f"side must be left or right, got {self.side!r}")

    @property
    def text(self) -> str:
        if self.slot is not None:
            return f"Pick and place {self.obj.text} on the {SLOTS[self.slot]} of the board"
        return f"Pick and place {self.obj.text} on the {self.side} of {self.reference.text}"

    @property
    def csm(self) -> CSMLabel:
        if self.slot is not None:
            return CSMLabel(VERB, self.obj.concept, SLOTS[self.slot].replace(" ", "_"), BOARD)
        return CSMLabel(VERB, self.obj.concept, f"{self.side}_of", self.reference.concept)

    @property
    def planner_text(self) -> str:
        if self.slot is not None:
            return f"Pick and place {ARG1} {self.obj.planner_text} {ARG2} {SLOTS[self.slot]}"
        return f"Pick and place {ARG1} {self.obj.planner_text} {ARG2} {self.side} of {self.reference.planner_text}"


def _action_from_match(match: re.Match) -> Action:
    obj = Obj(match["color"], match["letter"])
    groups = match.groupdict()
    if groups.get("slot"):
        return Action(obj, slot=SLOTS.index(match["slot"]))
    return Action(obj, side=match["side"], reference=Obj(match["ref_color"], match["ref_letter"]))


def parse_action(text: str) -> Action:
    """Invert Action.text."""
    text = text.strip()
    match = _FIRST_RE.fullmatch(text) or _LATER_RE.fullmatch(text)
    if match is None:
        raise GrammarError(f"not an instruction of the grammar: {text!r}")
    return _action_from_match(match)


def scene_listing(scene: list[Obj]) -> list[Obj]:
    """The scene's objects in the order the planner's prompt lists them: by letter, then color
    (so their order says nothing about the word)."""
    return sorted(scene, key=lambda o: (o.letter, o.color))


def planner_prompt(word: str, scene: list[Obj] | None = None) -> str:
    """What the planner is given: the task, and for the scene-aware planner the scene's
    objects (`scene_listing`)."""
    prompt = task_text(word)
    if scene is not None:
        prompt += f" {SCENE} " + " ".join(obj.planner_text for obj in scene_listing(scene))
    return f"{prompt} {SEP}"


def planner_sequence(word: str, actions: list[Action], scene: list[Obj] | None = None) -> str:
    """`Spell the word W [SEP] step [CSEP] step ... [EOS]`, the planner's training text."""
    steps = f" {CSEP} ".join(action.planner_text for action in actions)
    return f"{planner_prompt(word, scene)} {steps} {EOS}"


def parse_planner_sequence(text: str) -> tuple[str, list[Action]]:
    """Invert planner_sequence (the scene, if any, is skipped); text after [EOS] is
    ignored, since generation may run on."""
    head, sep, rest = text.partition(SEP)
    if not sep:
        raise GrammarError(f"no {SEP} in planner output: {text!r}")
    word = parse_task(head.partition(SCENE)[0])
    body, eos, _ = rest.partition(EOS)
    if not eos:
        raise GrammarError(f"no {EOS} in planner output: {text!r}")
    actions = []
    for step in body.split(CSEP):
        step = step.strip()
        match = _PLANNER_FIRST_RE.fullmatch(step) or _PLANNER_LATER_RE.fullmatch(step)
        if match is None:
            raise GrammarError(f"not a planner step: {step!r}")
        actions.append(_action_from_match(match))
    return word, actions


Board = list  # N_SLOTS entries, each an Obj or None


def apply_action(board: Board, action: Action) -> Board:
    """The board after `action`, symbolically; a GrammarError where it cannot be executed."""
    if action.obj in board:
        raise GrammarError(f"{action.obj.text} is already on the board")
    if action.slot is not None:
        target = action.slot
    else:
        if action.reference not in board:
            raise GrammarError(f"{action.reference.text} is not on the board")
        target = board.index(action.reference) + (-1 if action.side == "left" else 1)
        if not 0 <= target < N_SLOTS:
            raise GrammarError(f"there is no slot {action.side} of {action.reference.text}")
    if board[target] is not None:
        raise GrammarError(f"slot {SLOTS[target]} already holds {board[target].text}")
    board = list(board)
    board[target] = action.obj
    return board


def execute_plan(actions: list[Action]) -> Board:
    """The board after all actions, from an empty board."""
    board: Board = [None] * N_SLOTS
    for action in actions:
        board = apply_action(board, action)
    return board


def board_word(board: Board) -> str:
    """The board's letters, "." for an empty slot."""
    return "".join(obj.letter if obj else "." for obj in board)
