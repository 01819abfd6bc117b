"""Training a video model: a plain loop, checkpointed, resumable, data-parallel under torchrun.

- Batches: each epoch's order is a permutation drawn from (seed, epoch) alone; a step's
  global batch is split across processes (`torchrun --nproc_per_node N`: DDP, gloo on the
  CPU, NCCL on GPUs), and DDP averages the gradients, so N processes take the steps one
  process would, up to BatchNorm statistics, which each process keeps over its share.
- Checkpoints: every `checkpoint_every` steps, written whole then renamed, under
  checkpoints/video/<run key>/ (DVC empties models/video before a run, so they cannot live
  there). The key is a digest of everything that decides the run: params, conditioner,
  data. A run that finds a checkpoint under its key resumes from it: model, optimizer, the
  z-noise generator, the step, the loss history. Finished, it deletes it.
- Deterministic for a seed on one process: the order, the noise and the weights' init are
  all drawn from seeded generators.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from contextlib import contextmanager
from dataclasses import asdict, replace
from pathlib import Path

import torch
import torch.distributed as dist

from seepp.core.errors import SeeppError
from seepp.core.files import atomic_path
from seepp.core.grammar import N_SLOTS
from seepp.core.params import VideoParams
from seepp.core.paths import RESUME_DIR, VIDEO_CHECKPOINT
from seepp.nn import training
from seepp.video.conditioning import Conditioner
from seepp.video.data import Sequences, to_float, to_uint8
from seepp.video.imagine import rollout
from seepp.video.model import VideoConfig, build_model, parameter_count

RESUME_FILE = "last.pt"


def model_config(params: VideoParams, conditioner: Conditioner) -> VideoConfig:
    """The network's shape: the params' sizes, and what the conditioner feeds it."""
    language = conditioner.dim > 0
    copy = params.model == "ecsm_copy"
    return VideoConfig(
        kind=params.model, g_dim=params.g_dim, z_dim=params.z_dim, rnn_size=params.rnn_size,
        predictor_layers=params.predictor_layers, prior_layers=params.prior_layers,
        nf=params.copy.width if copy else params.nf, beta=params.beta, vector_dim=conditioner.dim,
        n_slots=(conditioner.dim if params.model == "csm" else params.n_slots) if language else 0,
        slot_dim=params.slot_dim if language else 0, concept_dim=params.concept_dim if language else 0,
        locate_weight=params.copy.locate_weight if copy else 0.0)


class StepVectors:
    """Each video's per-step constituent vectors as indices into one table of distinct rows,
    so the encoder runs once per distinct text, never per training step."""

    def __init__(self, conditioner: Conditioner, data: Sequences):
        self.table = None
        if conditioner.encoder is None:
            return
        rows = [conditioner.texts(task, labels) for task, labels in zip(data.tasks, data.labels)]
        distinct = sorted({row for video in rows for row in video})
        where = {row: i for i, row in enumerate(distinct)}
        self.table = conditioner.vectors(distinct)  # [U, roles, dim]
        self.index = torch.tensor([[where[row] for row in video] for video in rows])

    def __call__(self, videos: torch.Tensor) -> torch.Tensor | None:
        return None if self.table is None else self.table[self.index[videos]]


@contextmanager
def distributed():
    """(rank, world size, device); under torchrun, a process group for the run's length."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1:
        yield 0, 1, training.device()
        return
    cuda = torch.cuda.is_available()
    dist.init_process_group("nccl" if cuda else "gloo")
    try:
        local = int(os.environ.get("LOCAL_RANK", "0"))
        device = torch.device(f"cuda:{local}") if cuda else torch.device("cpu")
        if cuda:
            torch.cuda.set_device(device)
        yield dist.get_rank(), world, device
    finally:
        dist.destroy_process_group()


def code_digest() -> str:
    """The package's source, hashed: a checkpoint written by other code is never resumed."""
    package = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(str(path.relative_to(package)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def run_key(params: VideoParams, conditioner: Conditioner, data: Sequences) -> str:
    """What a resumable checkpoint must match: the params, the conditioner, the data and the code."""
    digest = hashlib.sha256(json.dumps([asdict(params), conditioner.spec(), data.video_ids, code_digest()],
                                       sort_keys=True).encode())
    digest.update(data.frames.numpy().tobytes())
    return digest.hexdigest()[:16]


def _save_atomic(state: dict, path: Path) -> None:
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def epoch_order(seed: int, epoch: int, n: int) -> torch.Tensor:
    return torch.randperm(n, generator=torch.Generator().manual_seed(seed * 100_003 + epoch))


def sample_gif(model: torch.nn.Module, data: Sequences, vectors: StepVectors, path: Path, device, seed: int,
               n_videos: int = 2) -> None:
    """The first videos of `data` side by side: each one's ground truth, then a prior sample of it."""
    from seepp.data.viz import side_by_side_gif

    picked = torch.arange(min(n_videos, len(data)))
    truth = to_float(data.frames[picked]).to(device)
    step_vectors = vectors(picked)
    was_training = model.training
    model.eval()
    imagined = rollout(model, truth[:, 0], None if step_vectors is None else step_vectors.to(device),
                       [data.labels[i] for i in picked.tolist()], torch.Generator(device=device).manual_seed(seed))
    model.train(was_training)
    videos = [to_uint8(x) for pair in zip(truth, imagined) for x in pair]
    labels = [f"{name} {data.video_ids[i]}" for i in picked.tolist() for name in ("truth", "sample")]
    side_by_side_gif(videos, labels, path)


def train_video(params: VideoParams, data: Sequences, conditioner: Conditioner, out_dir: Path, run=None,
                show_progress: bool = True, resume_dir: Path = RESUME_DIR, stop_after: int | None = None) -> dict:
    """Trains, writes out_dir/video.pt, returns the run's numbers (rank 0; other ranks: {}).
    `stop_after` ends the run after that many steps as if it were killed there (for tests)."""
    from seepp.core.progress import progress_bar

    with distributed() as (rank, world, device):
        if params.batch_size % world:
            raise SeeppError(f"video.batch_size {params.batch_size} must divide among {world} processes")
        batch_size = min(params.batch_size, len(data) - len(data) % world)
        steps_per_epoch = len(data) // batch_size
        total = steps_per_epoch * params.run_epochs
        torch.manual_seed(params.seed)
        vectors = StepVectors(conditioner, data)
        config = model_config(params, conditioner)
        model = build_model(config).to(device)
        supervise = CopySupervision(params, data, conditioner) if params.model == "ecsm_copy" else None
        optimizer = torch.optim.Adam(model.parameters(), lr=params.learning_rate, betas=(params.beta1, 0.999))
        noise = torch.Generator(device=device).manual_seed(params.seed * 1000 + rank)
        resume = Path(resume_dir) / run_key(params, conditioner, data) / RESUME_FILE
        step, history = 0, []
        if resume.is_file():
            state = torch.load(resume, weights_only=True, map_location=device)
            model.load_state_dict(state["model"])
            optimizer.load_state_dict(state["optimizer"])
            noise.set_state(state["noise"][rank % len(state["noise"])])  # another process count: noise differs
            step, history = state["step"], state["history"]
            if rank == 0:
                print(f"train: resuming from step {step} of {total} ({resume})")
        trained = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
        model.train()
        started, frames_seen, resumed_from = time.perf_counter(), 0, step
        with progress_bar(f"train {params.model}", total=total, enabled=show_progress and rank == 0) as advance:
            advance(step)
            while step < total:
                epoch, position = divmod(step, steps_per_epoch)
                batch = epoch_order(params.seed, epoch, len(data))[position * batch_size:(position + 1) * batch_size]
                mine = batch[rank::world]
                frames = to_float(data.frames[mine]).to(device)
                step_vectors = vectors(mine)
                extra = {}
                if supervise is not None:
                    frames, extra = supervise(frames, mine, step)
                out = trained(frames, None if step_vectors is None else step_vectors.to(device), noise, **extra)
                optimizer.zero_grad()
                out["loss"].backward()
                optimizer.step()
                step += 1
                frames_seen += frames.shape[0] * (frames.shape[1] - 1)
                numbers = torch.stack([out["loss"].detach(), out["mse"].detach(), out["kl"].detach()]).cpu()
                if world > 1:
                    dist.all_reduce(numbers)
                    numbers /= world
                loss, mse, kl = numbers.tolist()
                history.append([step, loss, mse, kl])
                if run is not None and rank == 0:
                    run.log_step(step, loss=loss, mse=mse, kl=kl)
                advance()
                last_of_epoch = step % steps_per_epoch == 0
                if step % params.checkpoint_every == 0 or (last_of_epoch and step < total):
                    _checkpoint(resume, model, optimizer, noise, step, history, world)
                if last_of_epoch and run is not None and rank == 0:
                    _log_sample(run, model, data, vectors, device, params.seed, step // steps_per_epoch)
                if stop_after is not None and step >= stop_after and step < total:
                    return {}
        seconds = time.perf_counter() - started
        if rank != 0:
            return {}
        out_dir.mkdir(parents=True, exist_ok=True)
        _save_atomic({"config": config.to_dict(), "conditioner": conditioner.spec(), "mode": params.mode,
                      "steps_per_action": (data.frames.shape[1] - 1) // N_SLOTS,
                      "state_dict": {k: v.cpu() for k, v in model.state_dict().items()}}, out_dir / VIDEO_CHECKPOINT)
        shutil.rmtree(resume.parent, ignore_errors=True)
        tail = history[-max(1, len(history) // 10):]
        return {"model": params.model, "mode": params.mode, "train_videos": len(data), "processes": world,
                "steps": total, "resumed_from": resumed_from, "epochs": params.run_epochs, "global_batch": batch_size,
                "parameters": parameter_count(model),
                "final_loss": round(sum(h[1] for h in tail) / len(tail), 6),
                "final_mse": round(sum(h[2] for h in tail) / len(tail), 6),
                "final_kl": round(sum(h[3] for h in tail) / len(tail), 4),
                "frames_per_second": round(frames_seen * world / seconds, 1) if seconds > 0 else None,
                "history": history}


class CopySupervision:
    """ecsm_copy's extra inputs at each training step: the simulator's geometry of the batch's
    keyframes, with font-rendered letters pasted on the table (drawn from the seed and the
    step alone, so a resumed run pastes the same ones), and every object's phrase vector."""

    def __init__(self, params: VideoParams, data: Sequences, conditioner: Conditioner):
        from seepp.video.glyph_prior import GlyphPaster

        self.seed, self.pasted = params.seed, params.copy.pasted_letters
        self.state = data.scene_state()
        self.object_vectors = conditioner.object_vectors()
        self.paster = GlyphPaster(data.frames.shape[-1]) if self.pasted else None

    def __call__(self, frames: torch.Tensor, videos: torch.Tensor, step: int) -> tuple[torch.Tensor, dict]:
        state = self.state[videos]
        if self.paster is not None:
            generator = torch.Generator().manual_seed(self.seed * 1_000_003 + step)
            pasted, objects = self.paster.paste(frames.cpu(), state.objects, state.slots, self.pasted, generator)
            frames, state = pasted.to(frames.device), replace(state, objects=objects)
        return frames, {"state": state, "object_vectors": self.object_vectors}


def _checkpoint(path: Path, model, optimizer, noise, step: int, history: list, world: int) -> None:
    """Every process's noise state, gathered; rank 0 writes."""
    states = [noise.get_state()]
    if world > 1:
        states = [None] * world
        dist.all_gather_object(states, noise.get_state())
    if not dist.is_initialized() or dist.get_rank() == 0:
        _save_atomic({"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                      "noise": [s.cpu() for s in states], "step": step, "history": history}, path)


def _log_sample(run, model, data, vectors, device, seed: int, epoch: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"epoch_{epoch:03d}.gif"
        sample_gif(model, data, vectors, path, device, seed)
        run.client.log_artifact(run.run_id, str(path), "samples")


def loss_curve(history: list, points: int = 400) -> list[dict]:
    """The loss history thinned to about `points` rows (means over windows), for dvc plots."""
    window = max(1, math.ceil(len(history) / points))
    rows = []
    for start in range(0, len(history), window):
        chunk = history[start:start + window]
        rows.append({"step": chunk[-1][0], **{name: round(sum(h[i] for h in chunk) / len(chunk), 6)
                                              for i, name in ((1, "loss"), (2, "mse"), (3, "kl"))}})
    return rows
