"""Training-split videos kept out of training: drawn from the seed, scored after each epoch beside what
copying the previous or the initial frame would score, and the per-epoch curve for `dvc plots`."""

from __future__ import annotations

import random
from dataclasses import replace

import torch

from seepp.core.errors import SeeppError
from seepp.core.params import VideoParams
from seepp.video.conditioning import Conditioner
from seepp.video.data import Sequences, to_float
from seepp.video.imagine import rollout
from seepp.video.inputs import CopySupervision, StepVectors


def hold_out(videos: list[dict], n: int, seed: int) -> tuple[list[dict], list[dict]]:
    """(trained on, held out): n of the training split's videos drawn from the seed, the rest in order."""
    if n >= len(videos):
        raise SeeppError(f"video.held_out {n} leaves none of the split's {len(videos)} training videos to train on")
    held = set(random.Random(seed).sample(range(len(videos)), n))
    return [v for i, v in enumerate(videos) if i not in held], [v for i, v in enumerate(videos) if i in held]


class HeldOutErrors:
    """The model on videos it never trains on, in eval mode, with generators of its own (the
    training's noise is left alone): the teacher-forced loss and error (each frame predicted
    from the true previous one, z from the posterior, as in training) and the error of
    imagining the video from its first frame along its plan (z from the prior, as the
    evaluation does), beside copying the previous frame and copying the initial one."""

    def __init__(self, params: VideoParams, data: Sequences, conditioner: Conditioner, device):
        self.data, self.device, self.seed = data, device, params.seed
        self.vectors = StepVectors(conditioner, data)
        # real frames only: no letters pasted on held-out videos
        self.supervise = (CopySupervision(replace(params, copy=replace(params.copy, pasted_letters=0)), data,
                                          conditioner) if params.model == "ecsm_copy" else None)
        self.frames = frames = to_float(data.frames).to(device)  # the held-out videos are few: once, kept
        self.baselines = {"copy_previous_mse": _mse(frames[:, :-1], frames[:, 1:]),
                          "copy_initial_mse": _mse(frames[:, :1].expand_as(frames[:, 1:]), frames[:, 1:])}

    @torch.no_grad()
    def __call__(self, model: torch.nn.Module) -> dict:
        was_training = model.training
        model.eval()
        videos, frames = torch.arange(len(self.data)), self.frames
        vectors = self.vectors(videos)
        vectors = None if vectors is None else vectors.to(self.device)
        extra = {} if self.supervise is None else self.supervise(frames, videos, 0)[1]
        out = model(frames, vectors, torch.Generator(device=self.device).manual_seed(self.seed), **extra)
        imagined = rollout(model, frames[:, 0], vectors, self.data.labels,
                           torch.Generator(device=self.device).manual_seed(self.seed))
        model.train(was_training)
        return {"loss": round(out["loss"].item(), 6), "mse": round(out["mse"].item(), 6),
                "rollout_mse": _mse(imagined[:, 1:], frames[:, 1:]), **self.baselines}


def _mse(a: torch.Tensor, b: torch.Tensor) -> float:
    return round(torch.mean((a.float() - b.float()) ** 2).item(), 6)


def step_curve(history: list, held_history: list) -> list[dict]:
    """One row per training step, for dvc plots: its loss, error and KL, and the held-out numbers at the
    steps they were taken (None at the others). From the history the checkpoint keeps, so a resumed
    training's curve is the whole one."""
    held = {row["step"]: row for row in held_history}
    return [{"step": h[0], **{name: round(h[i], 6) for i, name in ((1, "loss"), (2, "mse"), (3, "kl"))},
             **{f"held_out_{k}": held.get(h[0], {}).get(k) for k in ("loss", "mse", "rollout_mse")}} for h in history]


def loss_curve(history: list, held_history: list, steps_per_epoch: int) -> list[dict]:
    """One row per epoch, for dvc plots: the epoch's mean training loss, error and KL beside the
    held-out videos' numbers after it (the per-step history is in MLflow)."""
    held = {row["epoch"]: row for row in held_history}
    rows = []
    for start in range(0, len(history), steps_per_epoch):
        chunk = history[start:start + steps_per_epoch]
        epoch = start // steps_per_epoch + 1
        row = {"epoch": epoch, "step": chunk[-1][0],
               **{name: round(sum(h[i] for h in chunk) / len(chunk), 6) for i, name in ((1, "loss"), (2, "mse"), (3, "kl"))}}
        row.update({f"held_out_{k}": v for k, v in held.get(epoch, {}).items() if k not in ("epoch", "step")})
        rows.append(row)
    return rows
