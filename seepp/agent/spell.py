"""See, plan, predict, act: imagination-checked plans from pixels, executed in the simulator.

1. See: the OCR's inventory reader lists the objects in the initial frame.
2. Plan: the planner writes K plans for the task on those objects, free decoding (the
   language model alone, so it may be wrong): the greedy plan first, then K - 1 sampled.
3. Predict: the video model imagines each distinct plan's keyframes; the OCR reads every
   imagined keyframe. A plan is accepted when its imagined final board spells the word and
   is the board the plan itself builds (letter and color, slot by slot); the accepted are
   ranked by the OCR's confidence in that board.
4. Act: the best accepted plan is executed by the scripted policy in pybullet on the scene
   (where a seed or a dataset video gives one); success when pybullet's board spells the word.

The symbolic check (the plan validated against the objects the OCR listed, no imagining) is
the reference an imagination check should approach.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from seepp.core.grammar import N_KEYFRAMES, Action, GrammarError, Obj, board_word, execute_plan, task_text
from seepp.core.plans import ground, is_valid
from seepp.sim.execute import Execution, execute_in_simulator
from seepp.sim.scene import Scene

# imagine(initial frame [64, 64, 3] uint8, task, plans, seed) -> each plan's 5 imagined keyframes [P, 5, 64, 64, 3]
Imagine = Callable[[np.ndarray, str, list[list[Action]], int], np.ndarray]
Act = Callable[[list[Action]], Execution]


@dataclass
class Candidate:
    word: str
    plan: list[Action]
    keyframes: np.ndarray  # [5, 64, 64, 3] uint8, imagined
    readings: list  # the OCR's Reading of each imagined keyframe
    symbolic: bool  # valid for the word and naming only objects the OCR listed

    @property
    def final(self):
        return self.readings[-1]

    @property
    def planned_board(self) -> tuple[Obj | None, ...] | None:
        """The board the plan builds by the grammar, None where it breaks a rule (a slot taken twice)."""
        try:
            return tuple(execute_plan(self.plan))
        except GrammarError:
            return None

    @property
    def accepted(self) -> bool:
        """The imagined final board spells the word and is the plan's own board. The word alone
        let a plan through that names a color the scene lacks: the model, given no such letter
        to move, imagined the scene's letter of that name in the slot (4 of 5 lost scenes)."""
        return self.final.word == self.word and self.final.board == self.planned_board

    @property
    def confidence(self) -> float:
        """The OCR's mean confidence in the imagined final board."""
        return float(np.mean(self.final.slot_confidence))


@dataclass
class Spelling:
    task: str
    word: str
    seen: list[Obj]  # what the OCR listed in the initial frame
    candidates: list[Candidate]
    chosen: int | None  # index into candidates
    outcome: Execution | None = None  # None: no plan accepted, or no scene to act in
    unparsed: int = 0  # sampled plans that did not parse (or are not one action per letter)
    duplicates: int = 0  # sampled plans equal to one already considered

    @property
    def success(self) -> bool:
        return self.outcome is not None and self.outcome.spells(self.word)

    def to_json(self) -> dict:
        out = {"task": self.task, "seen": [o.text for o in self.seen], "unparsed_plans": self.unparsed,
               "duplicate_plans": self.duplicates, "plans": [{
                   "steps": [a.text for a in c.plan], "imagined_boards": [r.word for r in c.readings],
                   "imagined_final": c.final.to_json(), "confidence": round(c.confidence, 4),
                   "accepted": c.accepted, "symbolic_check": c.symbolic} for c in self.candidates],
               "chosen": self.chosen}
        if self.outcome is not None:
            board = self.outcome.board
            out["outcome"] = {"executed": self.outcome.executed, "board": board_word(list(board)) if board else None,
                              "success": self.success}
        return out


def sampled_plans(planner, word: str, seen: list[Obj], k: int, seed: int) -> list[list[Action] | None]:
    """The greedy free plan, then k - 1 sampled ones, in that order (None: did not parse, or not one action
    per letter of the word: a plan that stops early or runs on is imagined by no model and spells nothing)."""
    plans = planner.plan(word, seen, 1, seed, constrained=False)
    if k > 1:
        plans += planner.plan(word, seen, k - 1, seed, constrained=False)
    return [plan if plan is not None and len(plan) == len(word) else None for plan in plans]


def distinct_plans(plans: list[list[Action] | None]) -> tuple[list[list[Action]], int, int]:
    """-> (the parsed plans, each once, in order; how many did not parse; how many repeated one before)."""
    distinct, unparsed, duplicates = [], 0, 0
    for plan in plans:
        if plan is None:
            unparsed += 1
        elif plan in distinct:
            duplicates += 1
        else:
            distinct.append(plan)
    return distinct, unparsed, duplicates


def symbolic_check(word: str, plan: list[Action], seen: list[Obj]) -> bool:
    return is_valid(word, plan) and ground(plan, seen, by_color=True) is not None


def imagined_candidates(word: str, frame: np.ndarray, plans: list[list[Action]], seen: list[Obj], reader,
                        imagine: Imagine, seed: int) -> list[Candidate]:
    """Each plan imagined from `frame` and its imagined keyframes read by the OCR (one call each)."""
    if not plans:
        return []
    imagined = imagine(frame, task_text(word), plans, seed)
    readings = reader.read(imagined.reshape(-1, *imagined.shape[2:]))
    return [Candidate(word, plan, imagined[i], readings[i * N_KEYFRAMES:(i + 1) * N_KEYFRAMES],
                      symbolic_check(word, plan, seen)) for i, plan in enumerate(plans)]


def best_accepted(candidates: list[Candidate]) -> int | None:
    """The accepted candidate the OCR is most confident in (the first of equals), or None."""
    ranked = sorted((c.confidence, -i) for i, c in enumerate(candidates) if c.accepted)
    return -ranked[-1][1] if ranked else None


def spell(word: str, frame: np.ndarray, reader, planner, imagine: Imagine, k: int = 8, seed: int = 0,
          act: Act | None = None) -> Spelling:
    """The loop on one initial frame [64, 64, 3] uint8; `act` executes the chosen plan (None: no
    scene to act in)."""
    seen = list(reader.read(frame[None])[0].inventory)
    plans, unparsed, duplicates = distinct_plans(sampled_plans(planner, word, seen, k, seed))
    candidates = imagined_candidates(word, frame, plans, seen, reader, imagine, seed)
    chosen = best_accepted(candidates)
    outcome = act(candidates[chosen].plan) if chosen is not None and act is not None else None
    return Spelling(task_text(word), word, seen, candidates, chosen, outcome, unparsed, duplicates)


def act_in(world, scene: Scene) -> Act:
    """Execution of a plan by the scripted policy on `scene` in `world` (pybullet), objects matched
    by letter and color."""
    return lambda plan: execute_in_simulator(world, scene, plan, by_color=True)


def predictor_imagine(predictor) -> Imagine:
    """A trained video model as the loop's `imagine`: one sample from the prior per plan, its keyframes."""
    from seepp.video.imagine import imagine_plans

    def run(frame: np.ndarray, task: str, plans: list[list[Action]], seed: int) -> np.ndarray:
        frames = imagine_plans(predictor, frame, task, plans, seed)
        return frames[:, [k * predictor.steps_per_action for k in range(N_KEYFRAMES)]]

    return run
