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


def board_counts(planned: list[Obj | None], read: tuple[Obj | None, ...]) -> dict:
    """Counts over the slots `planned` fills: the read letter, color and both right."""
    slots = [(p, r) for p, r in zip(planned, read) if p is not None]
    return {"slots": len(slots), "letter": sum(r is not None and r.letter == p.letter for p, r in slots),
            "color": sum(r is not None and r.color == p.color for p, r in slots), "both": sum(r == p for p, r in slots)}


def keyframe_counts(read_boards: list[tuple[Obj | None, ...]], plan: list[Action]) -> list[dict]:
    """Per keyframe k (1..), counts over the slots the plan has filled by then."""
    return [board_counts(planned, read) for planned, read in zip(planned_boards(plan), read_boards)]


def final_letters(read_board: tuple[Obj | None, ...], word: str) -> int:
    """How many of the final board's 4 slots hold the word's letter."""
    return sum(r is not None and r.letter == ch for r, ch in zip(read_board, word))


def percentages(counts: list[dict]) -> dict:
    """Summed counts -> percentages of slots."""
    slots = sum(c["slots"] for c in counts)
    return {"slots": slots, **{key: percent(sum(c[key] for c in counts), slots) for key in ("letter", "color", "both")}}


def final_board_counts(read_board: tuple[Obj | None, ...], plan: list[Action] | None, word: str) -> dict:
    """The final board's slots against the plan's final board (letter, color, both); told no plan, its
    4 slots' letters against the word's (color and both: None)."""
    if plan is None:
        return {"slots": N_SLOTS, "letter": final_letters(read_board, word), "color": None, "both": None}
    return board_counts(planned_boards(plan)[-1], read_board)


def slots_agreeing(one: tuple[Obj | None, ...], other: tuple[Obj | None, ...]) -> int:
    """Slots two readers read alike (the same letter and color, or both empty)."""
    return sum(a == b for a, b in zip(one, other))


def final_percentages(counts: list[dict], failed_slots: int = 0) -> dict:
    """Summed final-board counts (final_board_counts) -> percent of slots, every test item counted: the
    `failed_slots` (those of plans that did not parse or could not execute) count as wrong."""
    slots = sum(c["slots"] for c in counts) + failed_slots
    return {"slots": slots, "failed_slots": failed_slots,
            **{key: "n/a" if any(c[key] is None for c in counts) else percent(sum(c[key] for c in counts), slots)
               for key in ("letter", "color", "both")}}
