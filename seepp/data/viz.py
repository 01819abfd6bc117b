"""Looking at the dataset: a keyframe strip with the plan as captions, a GIF of the frames."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib
import pyarrow as pa
from PIL import Image, ImageDraw, ImageFont

_FONT_FILE = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"


def decode_png(data: bytes) -> Image.Image:
    return Image.open(io.BytesIO(data)).convert("RGB")


def keyframe_strip(video: dict, frames: pa.Table, tile: int = 192) -> Image.Image:
    """The 5 keyframes side by side; under each, the instruction that led to it."""
    keyframes = sorted((row for row in frames.to_pylist() if row["keyframe_index"] is not None),
                       key=lambda row: row["keyframe_index"])
    captions = [f"{video['video_id']}: {video['task']}"] + list(video["plan"])
    font = ImageFont.truetype(str(_FONT_FILE), max(10, tile // 16))
    line_height = font.size + 3
    wrapped = [_wrap(text, font, tile - 8) for text in captions]
    caption_height = line_height * max(len(lines) for lines in wrapped) + 8
    strip = Image.new("RGB", (tile * len(keyframes), tile + caption_height), "white")
    draw = ImageDraw.Draw(strip)
    for k, row in enumerate(keyframes):
        strip.paste(decode_png(row["image_png"]).resize((tile, tile), Image.NEAREST), (k * tile, 0))
        for j, line in enumerate(wrapped[k]):
            draw.text((k * tile + 4, tile + 4 + j * line_height), line, fill="black", font=font)
    return strip


def step_captions(task: str, plan: list[str] | None, n_frames: int) -> list[str]:
    """Each frame's caption: the task on the initial frame, then the instruction that led to
    (keyframes) or is under way in (dense frames) each later one; the task alone without a plan."""
    if not plan:
        return [task] * n_frames
    per_action = max(1, (n_frames - 1) // len(plan))
    return [task] + [plan[min((t - 1) // per_action, len(plan) - 1)] for t in range(1, n_frames)]


def _captioned(images: list[Image.Image], captions: list[str] | None, font) -> list[Image.Image]:
    """Each image above its caption, wrapped to the image's width; one caption height for all,
    since a GIF's frames share one size."""
    if captions is None:
        return images
    wrapped = [_wrap(caption, font, images[0].width - 8) for caption in captions]
    line_height = font.size + 3
    height = images[0].height + line_height * max(map(len, wrapped)) + 6
    out = []
    for image, lines in zip(images, wrapped):
        canvas = Image.new("RGB", (image.width, height), "white")
        canvas.paste(image, (0, 0))
        draw = ImageDraw.Draw(canvas)
        for j, line in enumerate(lines):
            draw.text((4, image.height + 3 + j * line_height), line, fill="black", font=font)
        out.append(canvas)
    return out


def frames_gif(frames: pa.Table, path: Path, tile: int = 192, ms_per_frame: int = 120, task: str | None = None) -> None:
    """The video's frames; with `task`, each captioned with the instruction under way."""
    font = ImageFont.truetype(str(_FONT_FILE), max(10, tile // 16))
    images = [decode_png(png).resize((tile, tile), Image.NEAREST) for png in frames["image_png"].to_pylist()]
    captions = None if task is None else [action or task for action in frames["action"].to_pylist()]
    images = _captioned(images, captions, font)
    images[0].save(path, save_all=True, append_images=images[1:], duration=ms_per_frame, loop=0)


def side_by_side_gif(videos: list, labels: list[str], path: Path, tile: int = 128, ms_per_frame: int = 500,
                     captions: list[str] | None = None) -> None:
    """Videos ([T, H, W, 3] uint8 each, the same T) side by side, each under its label; with
    `captions` (one per frame), each frame over its caption (step_captions)."""
    font = ImageFont.truetype(str(_FONT_FILE), max(10, tile // 10))
    header = font.size + 8
    images = []
    for t in range(len(videos[0])):
        canvas = Image.new("RGB", (tile * len(videos), tile + header), "white")
        draw = ImageDraw.Draw(canvas)
        for k, (video, label) in enumerate(zip(videos, labels)):
            canvas.paste(Image.fromarray(video[t]).resize((tile, tile), Image.NEAREST), (k * tile, header))
            draw.text((k * tile + 4, 3), label, fill="black", font=font)
        images.append(canvas)
    images = _captioned(images, captions, font)
    images[0].save(path, save_all=True, append_images=images[1:], duration=ms_per_frame, loop=0)


def _wrap(text: str, font, width: int) -> list[str]:
    """Words of `text` in lines no wider than `width` pixels in `font` (measured, not estimated)."""
    lines, line = [], ""
    for word in text.split():
        trial = f"{line} {word}" if line else word
        if line and font.getlength(trial) > width:
            lines.append(line)
            trial = word
        line = trial
    return lines + [line] if line else lines


def labelled_rows(rows: list[tuple[str, object]], lines: list[str], tile: int = 96, label_width: int = 220):
    """Rows of frames ([N, H, W, 3] uint8 each), each after its label, under a header of text lines."""
    font = ImageFont.truetype(str(_FONT_FILE), 13)
    line_height = font.size + 4
    n_frames = max((len(frames) for _, frames in rows), default=5)
    width = label_width + tile * n_frames
    wrapped = [part for line in lines for part in _wrap(line, font, width - 12)]
    header = line_height * len(wrapped) + 8
    image = Image.new("RGB", (width, header + tile * len(rows) + 4), "white")
    draw = ImageDraw.Draw(image)
    for j, line in enumerate(wrapped):
        draw.text((6, 4 + j * line_height), line, fill="black", font=font)
    for r, (label, frames) in enumerate(rows):
        top = header + r * tile
        for j, part in enumerate(_wrap(label, font, label_width - 12)):
            draw.text((6, top + tile // 3 + j * line_height), part, fill="black", font=font)
        for k, frame in enumerate(frames):
            image.paste(Image.fromarray(frame).resize((tile, tile), Image.NEAREST), (label_width + k * tile, top))
    return image
