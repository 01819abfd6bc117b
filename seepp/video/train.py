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

import shutil
import tempfile
import time
from pathlib import Path

import torch
import torch.distributed as dist

from seepp.core.errors import SeeppError
from seepp.core.grammar import N_SLOTS
from seepp.core.params import VideoParams
from seepp.core.paths import RESUME_DIR, VIDEO_CHECKPOINT
from seepp.nn import training
from seepp.video.conditioning import Conditioner
from seepp.video.data import Sequences, to_float, to_uint8
from seepp.video.held_out import HeldOutErrors
from seepp.video.imagine import rollout
from seepp.video.inputs import CopySupervision, StepVectors, model_config
from seepp.video.model import build_model, parameter_count
from seepp.video.resume import RESUME_FILE, deterministic_on_cpu, distributed, resume_state, run_key, save_resume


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
        torch.manual_seed(draw := params.seed if params.train_seed is None else params.train_seed)  # init, order, noise
        vectors = StepVectors(conditioner, data)
        config = model_config(params, conditioner)
        model = build_model(config).to(device)
        supervise = CopySupervision(params, data, conditioner) if params.model == "ecsm_copy" else None
        optimizer = training.adamw(model.parameters(), params.learning_rate, betas=(params.beta1, 0.999))
        noise = torch.Generator(device=device).manual_seed(draw * 1000 + rank)
        resume = Path(resume_dir) / run_key(params, conditioner, data, held_out) / RESUME_FILE
        held_errors = HeldOutErrors(params, held_out, conditioner, device) if held_out is not None and rank == 0 else None
        step, history, held_history = _resume(resume_state(resume, rank, world, device), model, optimizer, noise,
                                              rank, total, resume)
        trained = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
        model.train()
        started, frames_seen, resumed_from = time.perf_counter(), 0, step
        with progress_bar(f"train {params.model}", total=total, enabled=show_progress and rank == 0) as advance:
            advance(step)
            while step < total:
                epoch, position = divmod(step, steps_per_epoch)
                batch = epoch_order(draw, epoch, len(data))[position * batch_size:(position + 1) * batch_size]
                frames, step_vectors, extra = _batch(data, batch[rank::world], vectors, supervise, step, device)
                numbers = _train_step(trained, optimizer, frames, step_vectors, noise, extra, world)
                step += 1
                frames_seen += frames.shape[0] * (frames.shape[1] - 1)
                history.append([step, *numbers.tolist()])
                if run is not None and rank == 0:
                    run.log_step(step, **dict(zip(("loss", "mse", "kl"), history[-1][1:])))
                advance()
                last_of_epoch = step % steps_per_epoch == 0
                if last_of_epoch and held_errors is not None:
                    held_history.append(_held_out_scores(held_errors, model, run, step, step // steps_per_epoch))
                if step % params.checkpoint_every == 0 or (last_of_epoch and step < total):
                    save_resume(resume, model, optimizer, noise, step, history, held_history, world)
                if last_of_epoch and run is not None and rank == 0:
                    _log_sample(run, model, data, vectors, device, params.seed, step // steps_per_epoch)
                if stop_after is not None and step >= stop_after and step < total:
                    return {}
        seconds = time.perf_counter() - started
        if rank != 0:
            return {}
        _save_model(model, config, conditioner, params, data, out_dir / VIDEO_CHECKPOINT)
        shutil.rmtree(resume.parent, ignore_errors=True)
        return {"model": params.model, "mode": params.mode, "train_videos": len(data), "processes": world,
                "steps": total, "resumed_from": resumed_from, "epochs": params.run_epochs, "global_batch": batch_size,
                "parameters": parameter_count(model), **_final_numbers(history, held_history, held_out),
                "frames_per_second": round(frames_seen * world / seconds, 1) if seconds > 0 else None,
                "history": history, "held_out_history": held_history}


def _resume(state: dict | None, model, optimizer, noise, rank: int, total: int, path: Path) -> tuple[int, list, list]:
    """The step, loss history and held-out history to go on from: a checkpoint's, loaded into the model,
    the optimizer and the noise, or a fresh run's."""
    if state is None:
        return 0, [], []
    model.load_state_dict(state["model"])
    optimizer.load_state_dict(state["optimizer"])
    noise.set_state(state["noise"][rank % len(state["noise"])])  # another process count: noise differs
    if rank == 0:
        print(f"train: resuming from step {state['step']} of {total} ({path})")
    return state["step"], state["history"], state["held_out"]


def _held_out_scores(held_errors: HeldOutErrors, model, run, step: int, epoch: int) -> dict:
    scores = {"epoch": epoch, "step": step, **held_errors(model)}
    if run is not None:
        run.log_step(step, **{f"held_out_{k}": v for k, v in scores.items() if k in ("loss", "mse", "rollout_mse")})
    return scores


def _batch(data: Sequences, videos: torch.Tensor, vectors: StepVectors, supervise, step: int, device):
    """One process's share of a step: its frames, their phrase vectors and ecsm_copy's extra inputs."""
    frames = to_float(data.frames[videos]).to(device)
    step_vectors = vectors(videos)
    extra = {}
    if supervise is not None:
        frames, extra = supervise(frames, videos, step)
    return frames, None if step_vectors is None else step_vectors.to(device), extra


def _train_step(trained, optimizer, frames, step_vectors, noise, extra: dict, world: int) -> torch.Tensor:
    """One optimizer step; the global batch's loss, MSE and KL (averaged over the processes), on the CPU."""
    out = trained(frames, step_vectors, noise, **extra)
    optimizer.zero_grad()
    out["loss"].backward()
    optimizer.step()
    numbers = torch.stack([out["loss"].detach(), out["mse"].detach(), out["kl"].detach()]).cpu()
    if world > 1:
        dist.all_reduce(numbers)
        numbers /= world
    return numbers


def _save_model(model, config, conditioner: Conditioner, params: VideoParams, data: Sequences, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    training.save_checkpoint({"config": config.to_dict(), "conditioner": conditioner.saved_spec(), "mode": params.mode,
                              "steps_per_action": (data.frames.shape[1] - 1) // N_SLOTS,
                              "state_dict": {k: v.cpu() for k, v in model.state_dict().items()}}, path)


def _final_numbers(history: list, held_history: list, held_out: Sequences | None) -> dict:
    """The last tenth of the steps' mean loss, MSE and KL; the held-out videos' last and best epoch."""
    tail = history[-max(1, len(history) // 10):]
    held = {}
    if held_history:
        best = min(held_history, key=lambda row: row["loss"])
        held = {"held_out": {"videos": len(held_out), **{k: v for k, v in held_history[-1].items() if k != "step"},
                             "best_epoch": best["epoch"], "best_loss": best["loss"]}}
    return {"final_loss": round(sum(h[1] for h in tail) / len(tail), 6),
            "final_mse": round(sum(h[2] for h in tail) / len(tail), 6),
            "final_kl": round(sum(h[3] for h in tail) / len(tail), 4), **held}


def _log_sample(run, model, data, vectors, device, seed: int, epoch: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"epoch_{epoch:03d}.gif"
        sample_gif(model, data, vectors, path, device, seed)
        run.client.log_artifact(run.run_id, str(path), "samples")
