"""What the training loops share: where they run, their learning-rate schedule, the convolutions'
memory layout, and writing and reading back their checkpoints."""

from __future__ import annotations

import math
from pathlib import Path

import torch

from seepp.core.errors import SeeppError
from seepp.core.files import atomic_path


def device() -> torch.device:
    """CUDA where torch sees a GPU, the CPU otherwise."""
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def warmup_cosine(optimizer: torch.optim.Optimizer, total_steps: int) -> torch.optim.lr_scheduler.LambdaLR:
    """Linear warm-up over the first 5% of the steps, then cosine decay towards zero."""
    warmup = max(1, total_steps // 20)
    return torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: min(1.0, (s + 1) / warmup) * 0.5 * (1 + math.cos(math.pi * s / total_steps)))


def save_checkpoint(state, path: Path) -> None:
    """torch.save, whole or not at all: killed mid-write, the old file (or none) stays, never half of one.
    Through a file object, since given a path torch names the archive inside after the (temp) file and
    the bytes would differ run to run."""
    with atomic_path(Path(path)) as tmp, open(tmp, "wb") as file:
        torch.save(state, file)


def load_checkpoint(path: Path, fix: str, keys: tuple[str, ...] = ()) -> dict:
    """A checkpoint's tensors (weights only: no pickled code runs), or one line naming the file
    and `fix` (what rewrites it) when it is empty, truncated, not a checkpoint or lacks `keys`."""
    path = Path(path)
    try:
        if path.stat().st_size == 0:
            raise SeeppError(f"{path} is empty: {fix}")
        state = torch.load(path, weights_only=True, map_location="cpu")
    except SeeppError:
        raise
    except Exception as error:  # torch raises RuntimeError, UnpicklingError, EOFError, ... for a damaged file
        raise SeeppError(f"{path} is not a readable checkpoint ({type(error).__name__}): {fix}") from None
    missing = [key for key in keys if not isinstance(state, dict) or key not in state]
    if missing:
        raise SeeppError(f"{path} is not this kind of checkpoint (no {', '.join(missing)}): {fix}")
    return state


def load_weights(module: torch.nn.Module, state_dict: dict, path: Path, fix: str) -> None:
    """module.load_state_dict, with wrong keys or shapes one line naming the file."""
    try:
        module.load_state_dict(state_dict)
    except (RuntimeError, KeyError, TypeError, ValueError) as error:
        first = str(error).strip().splitlines()[0][:160] if str(error).strip() else type(error).__name__
        raise SeeppError(f"{path} does not fit the model it describes ({first}): {fix}") from None


def channels_last(images: torch.Tensor) -> torch.Tensor:
    # the CPU's convolutions over small frames and crops run 1.2-1.6x as fast so (the values are the same)
    return images.contiguous(memory_format=torch.channels_last)


def adamw(parameters, learning_rate: float, weight_decay: float = 0.0,
          betas: tuple[float, float] = (0.9, 0.999)) -> torch.optim.AdamW:
    """AdamW (Adam when weight_decay is 0) on torch's fused kernel, one pass over all the parameters
    where the default makes several per tensor: the glyph CLIP's step (a 4.7M-parameter token table)
    went from 41 to 5 ms on the CPU."""
    return torch.optim.AdamW(parameters, lr=learning_rate, betas=betas, weight_decay=weight_decay, fused=True)
