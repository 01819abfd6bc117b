"""Frames as the models see them: 64x64 RGB, uint8.

The dataset stores PNGs at the render size (128 px on the default profile); every model
(OCR, video) reads them through this one function, so they all see the same pixels.
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image, UnidentifiedImageError

from seepp.core.errors import SeeppError

MODEL_SIZE = 64
MAX_SIDE = 4096  # a user's image larger than this is refused before it is decoded (a 20000 px PNG is 1.2 GB)
EIGHT_BIT = ("1", "L", "LA", "P", "PA", "RGB", "RGBA", "RGBX", "CMYK", "YCbCr")  # what converts to RGB unclipped


def to_model_frame(image: Image.Image, name: str = "image") -> np.ndarray:
    """[64, 64, 3] uint8. A larger or smaller square image is resized by area averaging
    (PIL's box filter, the same as for the dataset's own frames); anything not square
    is refused rather than distorted."""
    width, height = image.size
    if image.mode not in EIGHT_BIT:  # 16-bit or float pixels would clip to white on conversion
        raise SeeppError(f"{name}: {image.mode} pixels (16-bit or float) are not an 8-bit image; save it as 8-bit RGB")
    if width != height:
        raise SeeppError(f"{name}: {width}x{height} is not square; frames are {MODEL_SIZE}x{MODEL_SIZE} "
                         "(a square image of any size is resized)")
    image = image.convert("RGB")
    if width != MODEL_SIZE:
        image = image.resize((MODEL_SIZE, MODEL_SIZE), Image.BOX)
    return np.array(image, dtype=np.uint8)  # a copy: writable, unlike a view of the PIL image


def decode_frame(png: bytes, name: str = "frame") -> np.ndarray:
    return to_model_frame(Image.open(io.BytesIO(png)), name)


def read_image_file(path) -> np.ndarray:
    """An image file from a user, as a model frame; one clear line when it is not an image."""
    try:
        with Image.open(path) as image:
            if max(image.size) > MAX_SIDE:
                raise SeeppError(f"{path}: {image.size[0]}x{image.size[1]} is larger than {MAX_SIDE} px a side; "
                                 f"frames are {MODEL_SIZE}x{MODEL_SIZE}")
            image.load()
            return to_model_frame(image, str(path))
    except Image.DecompressionBombError:  # PIL's own bound, met before ours can look at the size
        raise SeeppError(f"{path}: the image is larger than {MAX_SIDE} px a side; frames are "
                         f"{MODEL_SIZE}x{MODEL_SIZE}") from None
    except FileNotFoundError:
        raise SeeppError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise SeeppError(f"{path} is a folder, not an image") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as error:
        raise SeeppError(f"{path} is not a readable image ({type(error).__name__})") from None


def decode_frames(pngs: list[bytes]) -> np.ndarray:
    """[n, 64, 64, 3] uint8, decoded once (training keeps this array, not the PNGs)."""
    out = np.empty((len(pngs), MODEL_SIZE, MODEL_SIZE, 3), dtype=np.uint8)
    for i, png in enumerate(pngs):
        out[i] = decode_frame(png)
    return out
