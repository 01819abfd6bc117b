"""Image metrics of imagined frames against the ground truth, frame by frame.

Frames are uint8 [H, W, 3]. MSE is over pixels in [0, 1]; PSNR in dB with peak 1 (an
identical pair is infinite, reported as the cap 100 dB); SSIM is scikit-image's, over the
color image (channel_axis), data range 255; LPIPS is lpips' AlexNet variant (lower is
closer), available only where torchvision's AlexNet weights are on disk; ColorVideoVDP
(cvvdp) scores a whole video in JOD (10: indistinguishable).
"""

from __future__ import annotations

import contextlib
import io
import warnings
from pathlib import Path

import numpy as np

PSNR_CAP = 100.0
ALEXNET_WEIGHTS = "alexnet-owt-7be5be79.pth"  # what lpips' AlexNet trunk loads through torchvision


def mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean((a.astype(np.float64) / 255 - b.astype(np.float64) / 255) ** 2))


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    error = mse(a, b)
    return PSNR_CAP if error == 0 else min(PSNR_CAP, float(10 * np.log10(1.0 / error)))


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    from skimage.metrics import structural_similarity

    return float(structural_similarity(a, b, channel_axis=-1, data_range=255))


def alexnet_weights() -> Path | None:
    import torch

    path = Path(torch.hub.get_dir()) / "checkpoints" / ALEXNET_WEIGHTS
    return path if path.is_file() else None


class Lpips:
    """lpips' AlexNet distance, or None from `load` where the AlexNet weights are absent
    (lpips would try to download them)."""

    def __init__(self, model):
        self.model = model

    @classmethod
    def load(cls) -> Lpips | None:
        """The trunk's weights are read by us, not by torchvision (which unpickles them whole,
        code and all, with no hash check): their SHA-256 must begin with the hash torchvision
        names the file by, and they are loaded as tensors only."""
        path = alexnet_weights()
        if path is None:
            return None
        from seepp.core.errors import SeeppError
        from seepp.core.files import file_sha256
        from seepp.nn.training import load_checkpoint, load_weights

        expected = ALEXNET_WEIGHTS.rsplit("-", 1)[1].split(".")[0]
        if not file_sha256(path).startswith(expected):
            raise SeeppError(f"{path}: its SHA-256 does not begin {expected}, as torchvision's AlexNet weights' does: "
                             "delete it (LPIPS is then reported n/a) or replace it with the real file")
        import lpips
        from torchvision.models import alexnet

        fix = "delete it (LPIPS is then reported n/a) or replace it with torchvision's file"
        trunk = alexnet(weights=None)
        load_weights(trunk, load_checkpoint(path, fix), path, fix)
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():  # lpips prints its set-up and
            warnings.simplefilter("ignore", UserWarning)  # calls torchvision's deprecated `pretrained=`
            model = lpips.LPIPS(net="alex", pnet_rand=True, verbose=False)  # pnet_rand: no download
        for part in (model.net.slice1, model.net.slice2, model.net.slice3, model.net.slice4, model.net.slice5):
            for index, layer in part.named_children():  # lpips names each layer by its index in AlexNet's features
                layer.load_state_dict(trunk.features[int(index)].state_dict())
        return cls(model.eval())

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """[n, H, W, 3] pairs -> n distances."""
        import torch

        def tensor(x):
            return torch.from_numpy(x).permute(0, 3, 1, 2).float() / 127.5 - 1

        with torch.no_grad():
            return self.model(tensor(a), tensor(b)).flatten().numpy()


class ColorVideoVdp:
    """ColorVideoVDP (cvvdp), offline, for a standard 4K display; a video's score in JOD."""

    def __init__(self, frames_per_second: float):
        import pycvvdp
        import torch

        self.fps = frames_per_second
        self.metric = pycvvdp.cvvdp(display_name="standard_4k", device=torch.device("cpu"), quiet=True)

    def __call__(self, test: np.ndarray, reference: np.ndarray) -> float:
        """[T, H, W, 3] uint8 videos of the same shape."""
        with contextlib.redirect_stderr(io.StringIO()):  # cvvdp's per-frame progress bar
            jod, _ = self.metric.predict(test, reference, dim_order="FHWC", frames_per_second=self.fps)
        return float(jod)
