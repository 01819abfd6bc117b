"""The paper's OCR measures (Table II, Fig. 5): imagined keyframes read by the OCR, against the plan.

After action k the plan puts k objects on the board; keyframe k is scored on those k
slots: the percentage whose letter, color, and both, as the OCR reads them, are the
planned ones. The final frame's letter accuracy compares the board's 4 letters with the
task's word, for every model, those without a plan included.
"""

from __future__ import annotations

from seepp.core.grammar import N_SLOTS, Action, Obj, apply_action
from seepp.core.numbers import percent


def planned_boards(plan: list[Action]) -> list[list[Obj | None]]:
    """The board after each action of the plan (keyframes 1..len(plan))."""
    boards, board = [], [None] * N_SLOTS
    for action in plan:
        board = apply_action(board, action)
        boards.append(board)
    return boards


def keyframe_counts(read_boards: list[tuple[Obj | None, ...]], plan: list[Action]) -> list[dict]:
    """Per keyframe k (1..), counts over the slots the plan has filled by then."""
    rows = []
    for planned, read in zip(planned_boards(plan), read_boards):
        slots = [(p, r) for p, r in zip(planned, read) if p is not None]
        rows.append({"slots": len(slots),
                     "letter": sum(r is not None and r.letter == p.letter for p, r in slots),
                     "color": sum(r is not None and r.color == p.color for p, r in slots),
                     "both": sum(r == p for p, r in slots)})
    return rows


def final_letters(read_board: tuple[Obj | None, ...], word: str) -> int:
    """How many of the final board's 4 slots hold the word's letter."""
    return sum(r is not None and r.letter == ch for r, ch in zip(read_board, word))


def percentages(counts: list[dict]) -> dict:
    """Summed counts -> percentages of slots."""
    slots = sum(c["slots"] for c in counts)
    return {"slots": slots, **{key: percent(sum(c[key] for c in counts), slots) for key in ("letter", "color", "both")}}
