"""See, plan, predict, act: imagination-checked plans from pixels, executed in the simulator.

1. See: the OCR's inventory reader lists the objects in the initial frame.
2. Plan: the planner writes K plans for the task on those objects, free decoding (the
   language model alone, so it may be wrong): the greedy plan first, then K - 1 sampled.
3. Predict: the video model imagines each distinct plan's keyframes; the OCR reads every
   imagined keyframe. A plan is accepted when its imagined final board spells the word;
   the accepted are ranked by the OCR's confidence in that board.
4. Act: the best accepted plan is executed by the scripted policy in pybullet on the scene
   (where a seed or a dataset video gives one); success when pybullet's board spells the word.

The symbolic check (the plan validated against the objects the OCR listed, no imagining) is
the reference an imagination check should approach.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from seepp.core.grammar import N_KEYFRAMES, N_SLOTS, Action, GrammarError, Obj, apply_action, board_word, task_text
from seepp.evaluation.planner import ground, is_valid
from seepp.sim.episode import EpisodeFailed, run_episode
from seepp.sim.scene import Scene

# imagine(initial frame [64, 64, 3] uint8, task, plan, seed) -> the 5 imagined keyframes [5, 64, 64, 3]
Imagine = Callable[[np.ndarray, str, list[Action], int], np.ndarray]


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
    def accepted(self) -> bool:
        return self.final.word == self.word

    @property
    def confidence(self) -> float:
        """The OCR's mean confidence in the imagined final board."""
        return float(np.mean(self.final.slot_confidence))


@dataclass
class Outcome:
    """The chosen plan executed in pybullet."""

    executed: bool  # False: the plan names an object the scene lacks, or does not give a whole board
    board: str | None  # pybullet's final board ("." an empty slot); None: not the planned one, or not executed
    success: bool
    keyframes: np.ndarray | None = None  # [5, H, W, 3] uint8 rendered, when executed


@dataclass
class Spelling:
    task: str
    seen: list[Obj]  # what the OCR listed in the initial frame
    candidates: list[Candidate]
    chosen: int | None  # index into candidates
    outcome: Outcome | None = None  # None: no plan accepted, or no scene to act in
    unparsed: int = 0  # sampled plans that did not parse
    duplicates: int = 0  # sampled plans equal to one already considered

    def to_json(self) -> dict:
        out = {"task": self.task, "seen": [o.text for o in self.seen], "unparsed_plans": self.unparsed,
               "duplicate_plans": self.duplicates, "plans": [{
                   "steps": [a.text for a in c.plan], "imagined_boards": [r.word for r in c.readings],
                   "imagined_final": c.final.to_json(), "confidence": round(c.confidence, 4),
                   "accepted": c.accepted, "symbolic_check": c.symbolic} for c in self.candidates],
               "chosen": self.chosen}
        if self.outcome is not None:
            out["outcome"] = {"executed": self.outcome.executed, "board": self.outcome.board,
                              "success": self.outcome.success}
        return out


def candidate_plans(planner, word: str, seen: list[Obj], k: int, seed: int) -> tuple[list[list[Action]], int, int]:
    """The greedy free plan, then k - 1 sampled ones; -> (distinct parsed plans, unparsed, duplicates)."""
    plans = planner.plan(word, seen, 1, seed, constrained=False)
    if k > 1:
        plans += planner.plan(word, seen, k - 1, seed, constrained=False)
    distinct, unparsed, duplicates = [], 0, 0
    for plan in plans:
        if plan is None:
            unparsed += 1
        elif any(plan == other for other in distinct):
            duplicates += 1
        else:
            distinct.append(plan)
    return distinct, unparsed, duplicates


def symbolic_check(word: str, plan: list[Action], seen: list[Obj]) -> bool:
    return is_valid(word, plan) and ground(plan, seen, by_color=True) is not None


def spell(word: str, frame: np.ndarray, reader, planner, imagine: Imagine, k: int = 8, seed: int = 0,
          act: Callable[[list[Action]], Outcome] | None = None) -> Spelling:
    """The loop on one initial frame [64, 64, 3] uint8; `act` executes the chosen plan (None: no
    scene to act in)."""
    task = task_text(word)
    seen = list(reader.read(frame[None])[0].inventory)
    plans, unparsed, duplicates = candidate_plans(planner, word, seen, k, seed)
    candidates = []
    for i, plan in enumerate(plans):
        keyframes = imagine(frame, task, plan, seed + i)
        candidates.append(Candidate(word, plan, keyframes, reader.read(keyframes), symbolic_check(word, plan, seen)))
    ranked = sorted((c.confidence, -i) for i, c in enumerate(candidates) if c.accepted)
    chosen = -ranked[-1][1] if ranked else None
    outcome = act(candidates[chosen].plan) if chosen is not None and act is not None else None
    return Spelling(task, seen, candidates, chosen, outcome, unparsed, duplicates)


def act_in(world, scene: Scene) -> Callable[[list[Action]], Outcome]:
    """Execution of a plan by the scripted policy on `scene` in `world` (pybullet)."""

    def act(plan: list[Action]) -> Outcome:
        grounded = ground(plan, [p.obj for p in scene.placements], by_color=True)
        if grounded is None:
            return Outcome(False, None, False)
        board: list[Obj | None] = [None] * N_SLOTS
        try:
            for action in grounded:
                board = apply_action(board, action)
        except GrammarError:
            return Outcome(False, None, False)
        planned = Scene(scene.word, tuple(board), scene.placements, scene.board)
        try:  # the episode checks pybullet's final board against the planned one
            episode = run_episode(world, planned, grounded, 1, dense=False)
        except EpisodeFailed:  # pybullet's board is not the planned one
            return Outcome(True, None, False)
        final = board_word(episode.frames[-1].board)
        return Outcome(True, final, final == scene.word,
                       np.stack([f.image for f in episode.frames[:N_KEYFRAMES]]))

    return act


def predictor_imagine(predictor) -> Imagine:
    """A trained video model as the loop's `imagine`: one sample from the prior, its keyframes."""
    from seepp.video.imagine import imagine

    def run(frame: np.ndarray, task: str, plan: list[Action], seed: int) -> np.ndarray:
        frames = imagine(predictor, frame, task, plan, 1, seed)[0]
        return frames[[k * predictor.steps_per_action for k in range(N_KEYFRAMES)]]

    return run
