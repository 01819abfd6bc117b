"""Where things are in each keyframe, from the simulator's state: ecsm_copy's extra supervision.

Training only (imagining never sees it): each video's manifest row gives every letter's
starting pose, the board's pose and the plan; the plan, executed symbolically, says which
slot each action fills. Projected through the fixed camera (`seepp/sim/camera.py`, as the
OCR's training targets are), that gives, per keyframe, every letter's pixel position and
image-plane angle, the board slots' centres, and per action which letter moves where.

Angles are those of a letter's reading direction (its local +x) in the image, in radians,
atan2(d_row, d_col): a letter upright on the board reads along the board's axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from seepp.core.grammar import BOARD, COLORS, LETTERS, N_SLOTS, SLOTS, Action, CSMLabel, Obj, apply_action
from seepp.sim.camera import board_angle, object_angles, object_pixels, slot_pixels

RELATIONS = tuple(s.replace(" ", "_") for s in SLOTS) + ("left_of", "right_of")  # what a step's relation names


def action_of(label: CSMLabel) -> Action:
    """The grammar's Action for a CSM label."""
    color, letter = label.object.split()
    obj = Obj(color, letter)
    if label.reference == BOARD:
        return Action(obj, slot=RELATIONS.index(label.relation))
    ref_color, ref_letter = label.reference.split()
    return Action(obj, side=label.relation.removesuffix("_of"), reference=Obj(ref_color, ref_letter))


def object_ids(concept: str) -> tuple[int, int]:
    """"purple F" -> (letter index, color index)."""
    color, letter = concept.split()
    return LETTERS.index(letter), COLORS.index(color)


def glyph_ids(labels: list[CSMLabel]) -> torch.Tensor:
    """[steps, 4]: per step the object's letter and color indices, then the reference's (-1, -1
    for the board): what the letter finders are asked for."""
    rows = []
    for label in labels:
        reference = (-1, -1) if label.reference == BOARD else object_ids(label.reference)
        rows.append((*object_ids(label.object), *reference))
    return torch.tensor(rows, dtype=torch.long).view(len(labels), 4)


@dataclass
class SceneState:
    """Per video: objects [N, 5, 6, 5] (row, col, angle, letter index, color index of each
    letter at each keyframe), slots [N, 4, 2] (row, col), board_angle [N], and per action
    steps [N, 4, 4] (the moved object's index, the slot it fills, the relation's index in
    RELATIONS, the reference object's index or -1 for the board)."""

    objects: torch.Tensor
    slots: torch.Tensor
    board_angle: torch.Tensor
    steps: torch.Tensor

    def __getitem__(self, index) -> SceneState:
        return SceneState(self.objects[index], self.slots[index], self.board_angle[index], self.steps[index])


def video_state(video: dict, image_size: int = 64) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    objects = video["objects"]
    board_pose = video["board_pose"]
    slots = slot_pixels(board_pose, image_size)
    start = object_pixels(objects, image_size)
    angles = object_angles(objects, image_size)
    board_direction = board_angle(board_pose, image_size)
    concepts = [f"{o['color']} {o['letter']}" for o in objects]
    ids = [object_ids(c) for c in concepts]
    state = np.zeros((5, len(objects), 5), dtype=np.float32)
    steps = np.zeros((4, 4), dtype=np.int64)
    board: list = [None] * N_SLOTS
    placed: dict[int, int] = {}  # object index -> slot
    for k in range(5):
        for i in range(len(objects)):
            if i in placed:
                state[k, i] = (*slots[placed[i]], board_direction, *ids[i])
            else:
                state[k, i] = (*start[i], angles[i], *ids[i])
        if k == 4:
            break
        label = CSMLabel(**video["plan_csm"][k])
        action = action_of(label)
        after = apply_action(board, action)
        slot = next(s for s in range(N_SLOTS) if board[s] is None and after[s] is not None)
        moved = concepts.index(label.object)
        reference = -1 if label.reference == BOARD else concepts.index(label.reference)
        steps[k] = (moved, slot, RELATIONS.index(label.relation), reference)
        placed[moved], board = slot, after
    return state, slots.astype(np.float32), board_direction, steps


def scene_state(videos: list[dict], image_size: int = 64) -> SceneState:
    """The SceneState of manifest rows, in their order."""
    parts = [video_state(v, image_size) for v in videos]
    return SceneState(torch.from_numpy(np.stack([p[0] for p in parts])), torch.from_numpy(np.stack([p[1] for p in parts])),
                      torch.tensor([p[2] for p in parts], dtype=torch.float32),
                      torch.from_numpy(np.stack([p[3] for p in parts])))
