"""A training run's process group, its determinism, and its resumable checkpoints.

Checkpoints are written every `checkpoint_every` steps, whole then renamed, under
checkpoints/video/<run key>/ (DVC empties models/video before a run, so they cannot live
there). The key is a digest of everything that decides the run: params, conditioner, data and
the package's code. A run that finds a checkpoint under its key resumes from it: model,
optimizer, the z-noise generator, the step, the loss history.
"""

from __future__ import annotations

import hashlib
import json
import os
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path

import torch
import torch.distributed as dist

from seepp.core.params import VideoParams
from seepp.nn import training
from seepp.video.conditioning import Conditioner
from seepp.video.data import Sequences

RESUME_FILE = "last.pt"
RESUME_KEYS = ("model", "optimizer", "noise", "step", "history", "held_out")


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
    """PyTorch's deterministic algorithms, on the CPU, for the run's length: without them some CPU
    backward kernels (those that accumulate into indexed rows, as advanced indexing's does) add in
    whatever order the threads finish, and two runs of the same code, data and threads part within a
    few steps (docs/history.md has the measurement). Not on CUDA, where nothing is bit for bit between
    machines anyway."""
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


def resumable(path: Path, device) -> dict | None:
    """The checkpoint to resume from, or None: absent, or half-written by a run killed mid-save
    (it is set aside as .corrupt, named, and the run starts over)."""
    if not path.is_file():
        return None
    try:
        state = torch.load(path, weights_only=True, map_location=device)
    except Exception:  # a truncated or foreign file: torch raises one of several types
        state = None
    if isinstance(state, dict) and all(key in state for key in RESUME_KEYS):
        return state
    path.replace(path.with_suffix(".corrupt"))
    print(f"train: {path} is unreadable (set aside as {path.with_suffix('.corrupt').name}); starting over")
    return None


def save_resume(path: Path, model, optimizer, noise, step: int, history: list, held_history: list, world: int) -> None:
    """Every process's noise state, gathered; rank 0 writes."""
    states = [noise.get_state()]
    if world > 1:
        states = [None] * world
        dist.all_gather_object(states, noise.get_state())
    if not dist.is_initialized() or dist.get_rank() == 0:
        training.save_checkpoint({"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                      "noise": [s.cpu() for s in states], "step": step, "history": history,
                      "held_out": held_history}, path)


def resume_state(path: Path, rank: int, world: int, device) -> dict | None:
    """The checkpoint every process resumes from, or None for all: rank 0 decides, having read the file."""
    state = resumable(path, device) if rank == 0 else None
    if world > 1:
        decided = [state is not None]
        dist.broadcast_object_list(decided, src=0)
        state = resumable(path, device) if decided[0] and rank != 0 else state
    return state
