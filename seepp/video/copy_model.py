"""ecsm_copy: find the letter the instruction names, move its pixels where it says, let a decoder
fill the rest.

Every keyframe transition in this world is one rigid move of one letter: it leaves the
table and reappears upright in a board slot. So, from the previous frame o_{t-1} and the
instruction's constituents (ECSM's frozen phrase embeddings: verb, object, relation,
reference), one step is:

1. **See.** A small U-Net over o_{t-1} (with coordinate channels) gives a 32x32 feature
   map F. Per cell, heads say whether a letter is centred there (and its sub-cell offset)
   and where each of the 4 board slots is. The letters found (the peaks of step 2's score) are read
   by a glyph reader on 16x16 crops: letter, color, and the angle the letter lies at (a
   distribution over 36 bins, so a letter that looks the same turned by half a turn can
   say both).
2. **Where to pick.** The object phrase ("the purple F") scores every letter found:
       objectness + <W e_object, F> + log p(letter F) + log p(color purple)
   (e_object its text embedding). The reader's terms are the visual prior: it also learns
   from font-rendered letters pasted into the training frames (`glyph_prior.py`), so it
   knows letters no training scene shows. The best one is where the letter is, and the
   reader's angle says how it lies. The reader reads each letter from 12 views turned evenly
   and agreed on, so a letter lying turned is read where a view stands it upright; where the
   named letter's font template fits the letter's ink better turned by a quarter, half or three
   quarters of a turn, the template settles it (a rare letter's orientation is learned poorly
   from scenes).
3. **Where to place.** The relation phrase picks one of 6 relations (a slot, or left/right
   of); for "left of the green R" the reference phrase scores the 4 located slots the same
   way and the target is the slot beside the best one.
4. **Copy.** The letter's pixels (a mask grown from its middle through pixels unlike the
   table, corrected by a small net) move to the
   target with a spatial transformer (`grid_sample`), turned so they read along the board's
   axis; the hole they leave is filled with the table's color around it.
5. **Fill.** A residual decoder, given the composite, the masks and z, paints what a copy
   cannot (the vacated patch's shading, the letter's new shadow). z has SVG-LP's learned
   prior, conditioned on the concept slots (ECSM's `ConceptSlots`) of the step's phrases.

Training is teacher-forced twice over: each step starts from the true previous frame, and
the copy is made with the simulator's geometry (`scene_state.py`: where the letter is, its
angle, its slot), so the mask and the decoder learn from clean copies; the finders learn
from the same geometry through their own losses (where every letter of every keyframe is,
its letter, color and angle; where the slots are; which relation the phrase names).
Imagining uses only the frame and the instruction: the finders' answers drive the copy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from seepp.core.grammar import COLORS, N_SLOTS
from seepp.nn.crops import crops_at  # the glyph reader's view (a board letter is about 9 px tall)
from seepp.nn.letter_pixels import DISC, letter_mask, move_pixels
from seepp.video.concepts import ConceptSlots
from seepp.video.copy_parts import (
    ANGLE_BINS,
    ANGLE_VIEWS,
    CELL,
    PROPOSALS,
    READ_JITTER,
    READ_SHARE,
    TURN_MARGIN,
    Reader,
    Trunk,
    angle_of,
    angle_targets,
    conv_block,
    coordinates,
    crop,
    feature_cell_centres,
    foreign_ink,
    letter_templates,
    nearest_cell,
    soft_cell_target,
    template_fit,
    wrap,
)
from seepp.video.glyph_prior import TEMPLATE_FONT
from seepp.video.lstm import kl_divergence
from seepp.video.scene_state import RELATIONS, SceneState

@dataclass(frozen=True)
class Seen:
    """What `CopyModel.see` finds in N frames, per feature cell (cells flattened: size x size of them)."""

    frames: torch.Tensor  # [N, 3, 64, 64]
    features: torch.Tensor  # [N, width, cells]
    size: int  # cells a side
    objectness: torch.Tensor  # [N, cells]: a letter is centred here
    offset: torch.Tensor  # [N, 2, cells]: where in the cell
    slot: torch.Tensor  # [N, 4, cells]: each board slot is here
    slot_offset: torch.Tensor  # [N, 4, 2, cells]
    whole: torch.Tensor  # [N, width]: the frame pooled, for the relation head


class CopyModel(nn.Module):
    def __init__(self, config):
        """config: a VideoConfig (seepp/video/model.py); `nf` is the trunk's and the reader's width."""
        super().__init__()
        self.config = c = config
        self.trunk = Trunk(c.nf)
        width = self.trunk.out_dim
        self.heads = nn.Conv2d(width + 2, 3 + 3 * N_SLOTS, 1)  # objectness, offset; per slot: logit, offset
        self.reader = Reader(c.nf)
        self.query = nn.Linear(c.vector_dim, width, bias=False)  # a phrase's embedding as a cell query
        self.relation = nn.Sequential(nn.Linear(c.vector_dim, 64), nn.LeakyReLU(0.2), nn.Linear(64, len(RELATIONS)))
        self.mask = nn.Sequential(conv_block(3 + 1 + 2, 16), conv_block(16, 16), nn.Conv2d(16, 1, 3, 1, 1))
        nn.init.zeros_(self.mask[-1].weight)  # starts as the color-distance mask alone
        nn.init.zeros_(self.mask[-1].bias)
        self.pool = nn.Linear(width, c.g_dim)
        self.concepts = ConceptSlots(c.g_dim, c.vector_dim, c.n_slots, c.slot_dim, c.concept_dim, soft_gates=True)
        self.prior = nn.Linear(c.g_dim + self.concepts.out_dim, 2 * c.z_dim)
        self.posterior = nn.Linear(2 * c.g_dim, 2 * c.z_dim)
        # local: what a copy leaves wrong is within a few pixels of the letter's old and new place
        self.fill_in = nn.Sequential(conv_block(8 + c.z_dim, c.nf), conv_block(c.nf, c.nf))
        self.fill_out = nn.Conv2d(c.nf, 3, 3, 1, 1)
        nn.init.zeros_(self.fill_out.weight)  # starts as the copy itself
        nn.init.zeros_(self.fill_out.bias)

    # --- seeing -------------------------------------------------------------------------
    def see(self, frames: torch.Tensor) -> Seen:
        """[N, 3, 64, 64] -> the feature map and the cell heads, cells flattened."""
        features = self.trunk(frames)
        n, width, size, _ = features.shape
        heads = self.heads(torch.cat([features, coordinates(n, size, frames.device)], 1)).flatten(2)
        return Seen(frames, features.flatten(2), size, heads[:, 0], heads[:, 1:3], heads[:, 3:3 + N_SLOTS],
                    heads[:, 3 + N_SLOTS:].view(n, N_SLOTS, 2, -1), self.pool(features.mean((2, 3))))

    def cell_scores(self, seen: Seen, which: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
        """[Q, cells]: objectness plus how well each cell of frame `which` [Q] matches the
        phrase embedding `vector` [Q, D]."""
        features = seen.features[which]
        text = torch.einsum("qwc,qw->qc", features, self.query(vector)) / math.sqrt(features.shape[1])
        return seen.objectness[which] + text

    def _point(self, seen: Seen, which: torch.Tensor, cell: torch.Tensor, slot: int | None = None) -> torch.Tensor:
        """Pixel position of `cell` [Q] of frame `which` [Q], with its offset (a letter's, or slot `slot`'s)."""
        offsets = seen.offset[which] if slot is None else seen.slot_offset[which, slot]
        return feature_cell_centres(seen.size, cell.device)[cell] + offsets.gather(2, cell[:, None, None].expand(-1, 2, 1))[..., 0]

    def slots(self, seen: Seen) -> torch.Tensor:
        """[N, 4, 2]: each slot's centre, as the slot heads see it."""
        n = seen.slot.shape[0]
        which = torch.arange(n, device=seen.slot.device)
        return torch.stack([self._point(seen, which, seen.slot[:, k].argmax(1), k) for k in range(N_SLOTS)], 1)

    def candidates(self, seen: Seen, which: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
        """[Q, PROPOSALS] cells: the peaks of the finder's scores for the phrase (what its loss trains),
        one cell per peak, for the reader to choose among."""
        size = seen.size
        scores = self.cell_scores(seen, which, vector)
        grid = scores.view(-1, 1, size, size)
        peaks = (grid == F.max_pool2d(grid, 3, 1, 1)).flatten(1)
        return torch.where(peaks, scores, -math.inf).topk(PROPOSALS, 1).indices

    def best_match(self, seen: Seen, which: torch.Tensor, cells: torch.Tensor, glyphs: torch.Tensor,
                   vector: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Among candidate cells [Q, K] of frame `which` [Q], the one that best holds the letter
        and color `glyphs` [Q, 2] names (its phrase embedding `vector` [Q, D]): (index into K,
        its position [Q, 2], the angle its letter lies at [Q])."""
        q, k = cells.shape
        scores = self.cell_scores(seen, which, vector).gather(1, cells)
        flat_which = which[:, None].expand(-1, k).flatten()
        points = self._point(seen, flat_which, cells.flatten())
        read = self.read_views(seen.frames[flat_which], points)
        letter = read["letter"].view(q, k, -1).gather(2, glyphs[:, None, :1].clamp(min=0).expand(-1, k, 1))[..., 0]
        color = read["color"].view(q, k, -1).gather(2, glyphs[:, None, 1:].clamp(min=0).expand(-1, k, 1))[..., 0]
        best = (scores + letter + color).argmax(1)
        rows = torch.arange(q, device=cells.device)
        return best, points.view(q, k, 2)[rows, best], angle_of(read["angle"].view(q, k, -1)[rows, best])

    def read_views(self, frames: torch.Tensor, points: torch.Tensor) -> dict[str, torch.Tensor]:
        """The reader's letter, color and angle log-probabilities for the letter at `points` [Q, 2],
        read from ANGLE_VIEWS views turned evenly and agreed on (probabilities averaged, each
        view's angle bins turned back): a letter lying turned reads best where a view stands it
        upright (read upright only, a green T lying on its side was read as a K and lost to a
        green I)."""
        q, step = len(points), ANGLE_BINS // ANGLE_VIEWS
        view = torch.arange(ANGLE_VIEWS, device=points.device)
        turns = (view * step * 2 * math.pi / ANGLE_BINS).expand(q, -1)
        # all views in one reader call (one at a time, the reader's small batches cost a third of evaluation)
        read = self.reader(crops_at(frames, points[:, None].expand(-1, ANGLE_VIEWS, -1), -turns))
        probs = {name: p.exp().view(q, ANGLE_VIEWS, -1) for name, p in read.items()}
        # view k's bin b read the letter lying at bin b + k*step: rolled back, as torch.roll(p, k*step)
        back = (torch.arange(ANGLE_BINS, device=points.device) - view[:, None] * step) % ANGLE_BINS
        angle = probs["angle"].gather(2, back.expand(q, -1, -1))
        return {"letter": probs["letter"].mean(1).log(), "color": probs["color"].mean(1).log(),
                "angle": angle.mean(1).log()}

    def settle_turn(self, frames: torch.Tensor, points: torch.Tensor, angle: torch.Tensor,
                    letters: torch.Tensor) -> torch.Tensor:
        """The reader's `angle` [Q] of the letter at `points` [Q, 2], or the same turned by a
        quarter, half or three quarters of a turn where the named letter's (`letters` [Q]) font
        template fits the letter's ink better that way by TURN_MARGIN. The reader learns each
        letter's orientation from the scenes, and a rare one's poorly (a J or a Q came out turned
        by half a turn, an L by a quarter); the template knows every letter's shape, and a letter
        that reads the same turned fits both alike and keeps its angle. A letter the model may not see
        (video.copy.hidden_letters) has no template, and keeps the reader's angle."""
        c = self.config
        lifted, _ = self.letter_mask(frames, points)
        templates = letter_templates(TEMPLATE_FONT[c.prior_fonts], tuple(c.hidden_letters)).to(frames.device)[letters]
        fits = torch.stack([template_fit(lifted, points, angle + k * math.pi / 2, templates) for k in range(4)], 1)
        best = fits[:, 1:].argmax(1) + 1
        better = fits.gather(1, best[:, None])[:, 0] > fits[:, 0] + TURN_MARGIN
        return torch.where(better, wrap(angle + best * math.pi / 2), angle)

    # --- the copy -----------------------------------------------------------------------
    def letter_mask(self, frame: torch.Tensor, source: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The mask [N, 1, H, W] of the letter around `source` [N, 2] and the table's color [N, 3].

        It starts from what needs no learning (`seepp.nn.letter_pixels`), kept to the letter's
        own color (`foreign_ink`); the mask net corrects its color test where it is wrong
        (shadows, the board's edge): a copy is right from the first step, and the learning is in
        the details."""
        size = frame.shape[-1]
        axis = torch.arange(size, device=frame.device, dtype=torch.float32)
        rows, cols = torch.meshgrid(axis, axis, indexing="ij")
        relative = torch.stack([rows - source[:, 0, None, None], cols - source[:, 1, None, None]], 1) / DISC
        _, table = letter_mask(frame, source)  # the table's color around the letter, as the color test sees it
        foreign = foreign_ink(frame, source, table)
        return letter_mask(frame, source, lambda window: self.mask(torch.cat([frame, window, relative], 1)) - foreign)

    def composite(self, frame: torch.Tensor, source: torch.Tensor, target: torch.Tensor, turn: torch.Tensor):
        """The letter around `source` moved to `target`, turned by `turn`; its place filled with
        the table's color around it. -> (composite, source mask, target mask)."""
        lifted, table = self.letter_mask(frame, source)
        emptied = frame * (1 - lifted) + table[:, :, None, None] * lifted
        moved = move_pixels(torch.cat([frame * lifted, lifted], 1), source, target, turn)
        placed = moved[:, 3:]
        return emptied * (1 - placed) + moved[:, :3], lifted, placed

    def fill(self, composite, frame, lifted, placed, z) -> torch.Tensor:
        size = frame.shape[-1]
        x = self.fill_in(torch.cat([composite, frame, lifted, placed, z[:, :, None, None].expand(-1, -1, size, size)], 1))
        return (composite + self.fill_out(x)).clamp(0, 1)

    def _gaussian(self, layer: nn.Linear, x: torch.Tensor, generator):
        mu, logvar = layer(x).chunk(2, 1)
        noise = torch.randn(mu.shape, generator=generator, device=mu.device)
        return mu + noise * torch.exp(0.5 * logvar), mu, logvar

    # --- training -----------------------------------------------------------------------
    def forward(self, frames: torch.Tensor, vectors: torch.Tensor, generator: torch.Generator | None = None, *,
                state: SceneState, object_vectors: torch.Tensor) -> dict[str, torch.Tensor]:
        """frames [B, T, 3, 64, 64]; vectors [B, T-1, roles, D]; state: the simulator's geometry
        of these videos (objects may hold pasted letters); object_vectors [26 * 6, D]: each
        object's phrase embedding, letter-major."""
        batch, steps = frames.shape[0], frames.shape[1] - 1
        seen = self.see(frames.flatten(0, 1))
        size, device = seen.size, frames.device

        # every letter of every keyframe: where it is (the finder), what it is and how it lies (the reader)
        objects = state.objects.to(device).flatten(0, 1)  # [B*T, m, 5]
        valid = objects[..., 3] >= 0
        which = torch.arange(len(objects), device=device)[:, None].expand(-1, objects.shape[1])[valid]
        obj = objects[valid]
        letter, color = obj[:, 3].long(), obj[:, 4].long()
        logits = self.cell_scores(seen, which, object_vectors.to(device)[letter * len(COLORS) + color])
        find_loss = -(soft_cell_target(obj[:, :2], size) * F.log_softmax(logits, 1)).sum(1).mean()
        cell = nearest_cell(obj[:, :2], size)
        offset_loss = F.mse_loss(seen.offset[which, :, cell], obj[:, :2] - feature_cell_centres(size, device)[cell])
        # the reader sees half the letters (a random half: it costs as much as the trunk), each from
        # where the finder might put it, upright or turned
        read_some = torch.rand(len(obj), generator=generator, device=device) < READ_SHARE
        seen_obj, seen_which = obj[read_some], which[read_some]
        jitter = (torch.rand(len(seen_obj), 2, generator=generator, device=device) - 0.5) * (2 * READ_JITTER)
        turn = torch.where(torch.rand(len(seen_obj), generator=generator, device=device) < 0.5,
                           (torch.rand(len(seen_obj), generator=generator, device=device) * 2 - 1) * math.pi,
                           torch.zeros(len(seen_obj), device=device))
        read = self.reader(crop(seen.frames[seen_which], seen_obj[:, :2] + jitter, turn))
        read_loss = -(read["letter"].gather(1, seen_obj[:, 3:4].long())
                      + read["color"].gather(1, seen_obj[:, 4:5].long())).mean()
        angle_loss = -(angle_targets(wrap(seen_obj[:, 2] - turn)) * read["angle"]).sum(1).mean()

        slots = state.slots.to(device)[:, None].expand(-1, steps + 1, -1, -1).flatten(0, 1)  # [B*T, 4, 2]
        slot_loss = -(soft_cell_target(slots, size) * F.log_softmax(seen.slot, 2)).sum(2).mean()
        slot_cell = nearest_cell(slots, size)  # [B*T, 4]
        slot_offsets = seen.slot_offset.gather(3, slot_cell[:, :, None, None].expand(-1, -1, 2, 1))[..., 0]
        offset_loss = offset_loss + F.mse_loss(slot_offsets, slots - feature_cell_centres(size, device)[slot_cell])

        step_info = state.steps.to(device).flatten(0, 1)  # [B*(T-1), 4]
        step_vectors = vectors.flatten(0, 1)
        relation_loss = F.cross_entropy(self.relation(step_vectors[:, 2]), step_info[:, 2])

        # the copy, made where the simulator says, and the fill
        rows = torch.arange(len(step_info), device=device)
        before = (torch.arange(batch, device=device)[:, None] * (steps + 1) + torch.arange(steps, device=device)).flatten()
        previous, following = frames[:, :-1].flatten(0, 1), frames[:, 1:].flatten(0, 1)
        moved = state.objects.to(device)[:, :steps].flatten(0, 1)[rows, step_info[:, 0]]
        board_angle = state.board_angle.to(device)[:, None].expand(-1, steps).flatten()
        target = state.slots.to(device)[:, None].expand(-1, steps, -1, -1).flatten(0, 1)[rows, step_info[:, 1]]
        composite, lifted, placed = self.composite(previous, moved[:, :2], target, wrap(board_angle - moved[:, 2]))
        g_before, g_after = seen.whole[before], seen.whole[before + 1]
        z, mu_q, logvar_q = self._gaussian(self.posterior, torch.cat([g_before, g_after], 1), generator)
        _, mu_p, logvar_p = self._gaussian(self.prior, torch.cat([g_before, self.concepts(g_before, step_vectors)], 1),
                                           generator)
        predicted = self.fill(composite, previous, lifted, placed, z)
        mse = F.mse_loss(predicted, following)
        kl = kl_divergence(mu_q, logvar_q, mu_p, logvar_p)
        locate = find_loss + read_loss + angle_loss + offset_loss / CELL ** 2 + slot_loss + relation_loss
        return {"loss": mse + self.config.beta * kl + self.config.locate_weight * locate, "mse": mse, "kl": kl,
                "locate": locate, "frames": predicted.view(batch, steps, *predicted.shape[1:])}

    # --- imagining ----------------------------------------------------------------------
    def plan_step(self, frame: torch.Tensor, vectors: torch.Tensor, glyphs: torch.Tensor) -> dict[str, torch.Tensor]:
        """What the finders read in `frame` [N, 3, 64, 64] for one step's phrases (vectors [N, roles, D],
        glyphs [N, 4]: the object's letter and color, the reference's or -1): source, target, turn."""
        seen = self.see(frame)
        n, size = frame.shape[0], seen.size
        which = torch.arange(n, device=frame.device)
        _, source, angle = self.best_match(seen, which, self.candidates(seen, which, vectors[:, 1]), glyphs[:, :2],
                                           vectors[:, 1])
        angle = self.settle_turn(frame, source, angle, glyphs[:, 0])
        slots = self.slots(seen)
        board_angle = torch.atan2(slots[:, -1, 0] - slots[:, 0, 0], slots[:, -1, 1] - slots[:, 0, 1])
        relation = self.relation(vectors[:, 2]).argmax(1)
        slot = relation
        if (relation >= N_SLOTS).any():  # left or right of a reference (a plan's first step names a slot)
            # the reference stands on the board: which slot holds it
            at, _, _ = self.best_match(seen, which, nearest_cell(slots, size), glyphs[:, 2:], vectors[:, 3])
            beside = at + torch.where(relation == RELATIONS.index("left_of"), -1, 1)
            slot = torch.where(relation < N_SLOTS, relation, beside.clamp(0, N_SLOTS - 1))
        return {"source": source, "target": slots[which, slot], "turn": wrap(board_angle - angle),
                "whole": seen.whole, "slot": slot}

    @torch.no_grad()
    def generate(self, first: torch.Tensor, vectors: torch.Tensor, steps: int,
                 generator: torch.Generator | None = None, *, glyphs: torch.Tensor) -> torch.Tensor:
        """first [B, 3, 64, 64] -> [B, steps + 1, 3, 64, 64]; glyphs [B, steps, 4]."""
        frames = [first]
        for t in range(steps):
            # rows alike in frame and phrase (samples of one plan, or plans sharing a first step, from one
            # initial frame) find and copy alike: done once each (most of a step's cost is the finders')
            keys = torch.cat([frames[-1].flatten(1), vectors[:, t].flatten(1), glyphs[:, t].to(first.dtype)], 1)
            _, alike = torch.unique(keys, dim=0, return_inverse=True)
            once = torch.full((int(alike.max()) + 1,), len(alike), device=first.device).scatter_reduce(
                0, alike, torch.arange(len(alike), device=first.device), "amin")
            found = self.plan_step(frames[-1][once], vectors[once, t], glyphs[once, t])
            composite, lifted, placed = (x[alike] for x in self.composite(frames[-1][once], found["source"],
                                                                        found["target"], found["turn"]))
            g = found["whole"][alike]
            z, _, _ = self._gaussian(self.prior, torch.cat([g, self.concepts(g, vectors[:, t])], 1), generator)
            frames.append(self.fill(composite, frames[-1], lifted, placed, z))
        return torch.stack(frames, 1)
