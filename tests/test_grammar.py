import pytest

from seepp.core import grammar as g
from seepp.core.grammar import Action, GrammarError, Obj


def test_exact_templates():
    purple_f, green_r = Obj("purple", "F"), Obj("green", "R")
    first = Action(purple_f, slot=3)
    later = Action(green_r, side="left", reference=purple_f)
    assert g.task_text("MATE") == "Spell the word MATE"
    assert purple_f.text == "the purple F"
    assert first.text == "Pick and place the purple F on the rightmost quarter of the board"
    assert later.text == "Pick and place the green R on the left of the purple F"
    assert vars(first.csm) == {"verb": "pick_place", "object": "purple F", "relation": "rightmost_quarter",
                               "reference": "board"}
    assert vars(later.csm) == {"verb": "pick_place", "object": "green R", "relation": "left_of",
                               "reference": "purple F"}


def all_actions():
    objs = [Obj(c, ch) for c in g.COLORS for ch in "AFZ"]
    for obj in objs:
        for slot in range(g.N_SLOTS):
            yield Action(obj, slot=slot)
        for side in g.SIDES:
            yield Action(obj, side=side, reference=objs[(objs.index(obj) + 1) % len(objs)])


def test_every_action_round_trips_through_the_parser():
    for action in all_actions():
        assert g.parse_action(action.text) == action


def test_planner_sequence_round_trips():
    f, r, o, c = Obj("purple", "F"), Obj("green", "R"), Obj("red", "O"), Obj("blue", "C")
    actions = [Action(f, slot=3), Action(r, side="left", reference=f), Action(o, side="left", reference=r),
               Action(c, side="left", reference=o)]
    text = g.planner_sequence("CORF", actions)
    # letter first, then its color (see grammar.SEP's note)
    assert text.startswith("Spell the word CORF [SEP] Pick and place [ARG1] F purple [ARG2] rightmost quarter "
                           "[CSEP] Pick and place [ARG1] R green [ARG2] left of F purple [CSEP]")
    assert text.endswith("[EOS]")
    assert g.parse_planner_sequence(text + " trailing tokens") == ("CORF", actions)


@pytest.mark.parametrize("text", ["Spell the word MAT3", "Spell the word MATES", "Write the word MATE", "",
                                  "Spell the word mate"])
def test_bad_tasks_are_rejected(text):
    with pytest.raises(GrammarError):
        g.parse_task(text)


@pytest.mark.parametrize("text", [
    "Pick and place the magenta F on the leftmost quarter of the board",
    "Pick and place the red f on the leftmost quarter of the board",
    "Pick and place the red F on the top of the blue A",
    "Pick and place the red F on the fifth quarter of the board",
])
def test_bad_actions_are_rejected(text):
    with pytest.raises(GrammarError):
        g.parse_action(text)


def test_unknown_color_is_rejected():
    with pytest.raises(GrammarError, match="unknown color"):
        Obj("magenta", "A")


def test_execute_plan_places_relative_to_references():
    m, a, t, e = (Obj("red", "M"), Obj("blue", "A"), Obj("red", "T"), Obj("green", "E"))
    board = g.execute_plan([Action(a, slot=1), Action(m, side="left", reference=a),
                            Action(t, side="right", reference=a), Action(e, side="right", reference=t)])
    assert board == [m, a, t, e]
    assert g.board_word(board) == "MATE"


@pytest.mark.parametrize("plan", [
    lambda m, a: [Action(a, side="left", reference=m)],  # reference not yet placed
    lambda m, a: [Action(m, slot=0), Action(a, side="left", reference=m)],  # no slot left of slot 0
    lambda m, a: [Action(m, slot=1), Action(a, slot=1)],  # slot taken
    lambda m, a: [Action(m, slot=1), Action(m, slot=2)],  # placed twice
])
def test_unexecutable_plans_are_rejected(plan):
    with pytest.raises(GrammarError):
        g.execute_plan(plan(Obj("red", "M"), Obj("blue", "A")))


def test_scene_aware_prompt_lists_the_objects_sorted_and_parses_back():
    scene = [Obj("red", "M"), Obj("blue", "A"), Obj("green", "Q"), Obj("red", "A")]
    prompt = g.planner_prompt("MAMA", scene)
    assert prompt == "Spell the word MAMA [SCENE] A blue A red M red Q green [SEP]"
    actions = [Action(Obj("red", "M"), slot=0)]
    assert g.parse_planner_sequence(g.planner_sequence("MAMA", actions, scene)) == ("MAMA", actions)
