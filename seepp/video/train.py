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
- Held out: `video.held_out` training-split videos (drawn from the seed) are never trained
  on; after each epoch their teacher-forced loss and error, and the error of imagining them
  from their first frame, are logged beside the training loss, with what copying the
  previous (or the initial) frame would score, so overfitting and a model that does less
  than nothing both show.
- Deterministic for a seed on one process: the order, the noise and the weights' init are
  all drawn from seeded generators.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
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


@contextmanager
def deterministic_on_cpu(device: torch.device):
    """PyTorch's deterministic algorithms, on the CPU, for the run's length. Without them some
    CPU backward kernels (those that accumulate into indexed rows, as advanced indexing's
    does) add in whatever order the threads finish: two default-profile runs of the same
    code, data and thread count parted at step 3 of 584 and ended 5 % apart in held-out
    imagined MSE. Not on CUDA, where cuBLAS would need its own setting and nothing is
    bit-for-bit between machines anyway."""
    if device.type != "cpu":
        yield
        return
    before = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(before)


def code_digest() -> str:
    """The package's source, hashed: a checkpoint written by other code is never resumed."""
    package = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(str(path.relative_to(package)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def run_key(params: VideoParams, conditioner: Conditioner, data: Sequences, held_out: Sequences | None = None) -> str:
    """What a resumable checkpoint must match: the params, the conditioner, the data and the code."""
    held_ids = held_out.video_ids if held_out is not None else []
    digest = hashlib.sha256(json.dumps([asdict(params), conditioner.spec(), data.video_ids, held_ids, code_digest()],
                                       sort_keys=True).encode())
    digest.update(data.frames.numpy().tobytes())
    return digest.hexdigest()[:16]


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


def _save_atomic(state: dict, path: Path) -> None:
    # Through a file object: given a path, torch names the archive inside after the (temp) file, so the
    # bytes would differ run to run.
    with atomic_path(path) as tmp, open(tmp, "wb") as file:
        torch.save(state, file)


def epoch_order(seed: int, epoch: int, n: int) -> torch.Tensor:
    return torch.randperm(n, generator=torch.Generator().manual_seed(seed * 100_003 + epoch))


def sample_gif(model: torch.nn.Module, data: Sequences, vectors: StepVectors, path: Path, device, seed: int,
               n_videos: int = 2) -> None:
    """The first videos of `data` side by side: each one's ground truth, then a prior sample of it."""
    from seepp.data.viz import side_by_side_gif, step_captions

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
    first = data.videos[int(picked[0])]  # the captions follow the first video's plan
    side_by_side_gif(videos, labels, path, captions=step_captions(first["task"], first["plan"], truth.shape[1]))


def train_video(params: VideoParams, data: Sequences, conditioner: Conditioner, out_dir: Path, run=None,
                show_progress: bool = True, resume_dir: Path = RESUME_DIR, stop_after: int | None = None,
                held_out: Sequences | None = None) -> dict:
    """Trains on `data`, writes out_dir/video.pt, returns the run's numbers (rank 0; other ranks: {}),
    `held_out`'s errors after each epoch among them. `stop_after` ends the run after that many
    steps as if it were killed there (for tests)."""
    from seepp.core.progress import progress_bar

    with distributed() as (rank, world, device), deterministic_on_cpu(device):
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
        optimizer = training.adamw(model.parameters(), params.learning_rate, betas=(params.beta1, 0.999))
        noise = torch.Generator(device=device).manual_seed(params.seed * 1000 + rank)
        resume = Path(resume_dir) / run_key(params, conditioner, data, held_out) / RESUME_FILE
        held_errors = HeldOutErrors(params, held_out, conditioner, device) if held_out is not None and rank == 0 else None
        step, history, held_history = 0, [], []
        state = _resumable(resume, device) if rank == 0 else None
        if world > 1:  # every process resumes, or none: rank 0 decides, having read the file
            decided = [state is not None]
            dist.broadcast_object_list(decided, src=0)
            state = _resumable(resume, device) if decided[0] and rank != 0 else state
        if state is not None:
            model.load_state_dict(state["model"])
            optimizer.load_state_dict(state["optimizer"])
            noise.set_state(state["noise"][rank % len(state["noise"])])  # another process count: noise differs
            step, history, held_history = state["step"], state["history"], state["held_out"]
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
                if last_of_epoch and held_errors is not None:
                    held_history.append({"epoch": step // steps_per_epoch, "step": step, **held_errors(model)})
                    if run is not None:
                        run.log_step(step, **{f"held_out_{k}": v for k, v in held_history[-1].items()
                                              if k in ("loss", "mse", "rollout_mse")})
                if step % params.checkpoint_every == 0 or (last_of_epoch and step < total):
                    _checkpoint(resume, model, optimizer, noise, step, history, held_history, world)
                if last_of_epoch and run is not None and rank == 0:
                    _log_sample(run, model, data, vectors, device, params.seed, step // steps_per_epoch)
                if stop_after is not None and step >= stop_after and step < total:
                    return {}
        seconds = time.perf_counter() - started
        if rank != 0:
            return {}
        out_dir.mkdir(parents=True, exist_ok=True)
        _save_atomic({"config": config.to_dict(), "conditioner": conditioner.saved_spec(), "mode": params.mode,
                      "steps_per_action": (data.frames.shape[1] - 1) // N_SLOTS,
                      "state_dict": {k: v.cpu() for k, v in model.state_dict().items()}}, out_dir / VIDEO_CHECKPOINT)
        shutil.rmtree(resume.parent, ignore_errors=True)
        tail = history[-max(1, len(history) // 10):]
        held = {}
        if held_history:
            best = min(held_history, key=lambda row: row["loss"])
            held = {"held_out": {"videos": len(held_out), **{k: v for k, v in held_history[-1].items() if k != "step"},
                                 "best_epoch": best["epoch"], "best_loss": best["loss"]}}
        return {"model": params.model, "mode": params.mode, "train_videos": len(data), "processes": world,
                "steps": total, "resumed_from": resumed_from, "epochs": params.run_epochs, "global_batch": batch_size,
                "parameters": parameter_count(model),
                "final_loss": round(sum(h[1] for h in tail) / len(tail), 6),
                "final_mse": round(sum(h[2] for h in tail) / len(tail), 6),
                "final_kl": round(sum(h[3] for h in tail) / len(tail), 4),
                **held, "frames_per_second": round(frames_seen * world / seconds, 1) if seconds > 0 else None,
                "history": history, "held_out_history": held_history}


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


def _resumable(path: Path, device) -> dict | None:
    """The checkpoint to resume from, or None: absent, or half-written by a run killed mid-save
    (it is set aside as .corrupt, named, and the run starts over)."""
    if not path.is_file():
        return None
    try:
        state = torch.load(path, weights_only=True, map_location=device)
    except Exception:  # a truncated or foreign file: torch raises one of several types
        state = None
    if isinstance(state, dict) and all(key in state for key in ("model", "optimizer", "noise", "step", "history",
                                                                    "held_out")):
        return state
    path.replace(path.with_suffix(".corrupt"))
    print(f"train: {path} is unreadable (set aside as {path.with_suffix('.corrupt').name}); starting over")
    return None


def _checkpoint(path: Path, model, optimizer, noise, step: int, history: list, held_history: list, world: int) -> None:
    """Every process's noise state, gathered; rank 0 writes."""
    states = [noise.get_state()]
    if world > 1:
        states = [None] * world
        dist.all_gather_object(states, noise.get_state())
    if not dist.is_initialized() or dist.get_rank() == 0:
        _save_atomic({"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                      "noise": [s.cpu() for s in states], "step": step, "history": history,
                      "held_out": held_history}, path)


def _log_sample(run, model, data, vectors, device, seed: int, epoch: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"epoch_{epoch:03d}.gif"
        sample_gif(model, data, vectors, path, device, seed)
        run.client.log_artifact(run.run_id, str(path), "samples")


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
