"""See-PP's glyph CLIP: a small open_clip CLIP pretrained here on rendered glyph/caption pairs.

Real CLIP ties the word "F" to what an F looks like; its weights cannot be downloaded
here, so the pipeline brings that prior itself: every letter in many fonts (those that
ship with matplotlib), in the 6 scene colors and others, at any angle, scale and place,
blurred or not, on plain, table, board or noisy backgrounds, each with a caption such as
"a purple letter F" or "the purple F". Trained with open_clip's own contrastive loss,
saved as a state dict that open_clip loads with `pretrained=<path>`.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import matplotlib
import numpy as np
import torch
from PIL import Image, ImageDraw, ImageFilter, ImageFont

from seepp.core.grammar import COLORS, LETTERS, Obj
from seepp.core.palette import BOARD_RGBA, RGB, SLOT_LINE_RGBA, TABLE_RGBA
from seepp.core.params import GlyphClipParams
from seepp.nn import training
from seepp.text.encoders import GLYPH_CLIP, GLYPH_CLIP_CONFIG, register_glyph_clip

FONT_DIR = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
TRAIN_FONTS = ("DejaVuSans.ttf", "DejaVuSans-Bold.ttf", "DejaVuSans-Oblique.ttf", "DejaVuSansMono.ttf",
               "DejaVuSansMono-Bold.ttf", "DejaVuSerif.ttf", "STIXGeneral.ttf", "STIXGeneralBol.ttf",
               "cmr10.ttf", "cmss10.ttf", "cmtt10.ttf", "cmb10.ttf")
HELD_OUT_FONTS = ("DejaVuSerif-Bold.ttf", "STIXGeneralItalic.ttf")  # never seen in training: the evaluation's
# Colors beyond the scene's 6, so "purple" is learned against more than five other names.
OTHER_COLORS = {"black": (0.05, 0.05, 0.05), "white": (0.97, 0.97, 0.97), "gray": (0.5, 0.5, 0.5),
                "pink": (1.0, 0.55, 0.75), "brown": (0.45, 0.27, 0.1), "cyan": (0.1, 0.85, 0.9)}
ALL_COLORS = {**RGB, **OTHER_COLORS}
CAPTIONS = ("a {color} letter {letter}", "the {color} {letter}", "{color} {letter}",
            "a picture of a {color} {letter}", "the letter {letter} in {color}")
GLYPH_CLIP_FILE = "glyph_clip.pt"
# Letters on the board stand upright, those on the table lie at any angle. Rotation makes
# letters far harder to learn from scratch (N/Z, M/W, b/q): with every glyph at any angle the
# letter was not learned at all in 1500 steps; with half of them upright it is learned first
# upright and then carried over to the turned ones.
UPRIGHT_ANGLE = 15.0
UPRIGHT_SHARE = 0.5
NEIGHBOUR_SHARE = 0.3  # glyphs with other letters beside them, as in the next board slots
LOW_RES_SHARE = 0.4  # glyphs drawn at 10-20 px and enlarged


def _jittered(rgb, rng: np.random.Generator) -> tuple[int, ...]:
    """A color as a lit surface shows it: brighter or darker, slightly off."""
    shade = rng.uniform(0.7, 1.2)
    return tuple(int(np.clip((c * shade + rng.normal(0, 0.03)) * 255, 0, 255)) for c in rgb)


def _background(size: int, rng: np.random.Generator) -> Image.Image:
    kind = rng.integers(5)
    if kind == 0:
        return Image.new("RGB", (size, size), _jittered(TABLE_RGBA[:3], rng))
    if kind == 1:  # the board seen from a slot: a dark band on the table, light lines between the slots
        image = Image.new("RGB", (size, size), _jittered(TABLE_RGBA[:3], rng))
        draw = ImageDraw.Draw(image)
        top = rng.uniform(-0.1, 0.2) * size
        draw.rectangle((0, top, size, top + rng.uniform(0.7, 1.0) * size), fill=_jittered(BOARD_RGBA[:3], rng))
        line = _jittered(SLOT_LINE_RGBA[:3], rng)
        for side in (-1, 1):
            x = size / 2 + side * rng.uniform(0.38, 0.5) * size
            draw.line((x, 0, x, size), fill=line, width=max(1, size // 32))
        return image
    if kind == 2:
        return Image.new("RGB", (size, size), _jittered(BOARD_RGBA[:3], rng))
    if kind == 3:
        return Image.new("RGB", (size, size), tuple(int(v) for v in rng.integers(0, 256, 3)))
    noise = rng.normal(rng.uniform(60, 200), rng.uniform(5, 40), (size, size, 3))
    return Image.fromarray(np.clip(noise, 0, 255).astype(np.uint8))


def _draw_centred(layer: Image.Image, letter: str, font, offset) -> None:
    draw = ImageDraw.Draw(layer)
    left, top, right, bottom = draw.textbbox((0, 0), letter, font=font)
    x = (layer.width - (right - left)) / 2 - left + offset[0]
    y = (layer.height - (bottom - top)) / 2 - top + offset[1]
    draw.text((x, y), letter, fill=255, font=font)


@cache
def _font(font_file: str, size: int) -> ImageFont.FreeTypeFont:
    return ImageFont.truetype(str(FONT_DIR / font_file), size)  # loading one cost as much as drawing a glyph


def render_glyph(letter: str, color: str, font_file: str, rng: np.random.Generator, size: int,
                 max_angle: float = 180.0) -> Image.Image:
    """One letter, drawn at twice the size and shrunk (anti-aliased), turned by up to max_angle degrees.

    Some look the way a letter cut from a 64 px scene frame does: neighbours in the next
    board slots showing at the edges, or drawn small and enlarged (the OCR's crops are
    16 px, a board letter about 9 px tall)."""
    big = 2 * size
    font = _font(font_file, int(big * rng.uniform(0.45, 0.8)))
    shift = rng.uniform(-0.12, 0.12, 2) * big
    layer, neighbours = Image.new("L", (big, big), 0), Image.new("L", (big, big), 0)
    _draw_centred(layer, letter, font, shift)
    if rng.random() < NEIGHBOUR_SHARE:
        pitch = rng.uniform(0.6, 0.85) * big
        for side in (-1, 1):
            _draw_centred(neighbours, LETTERS[rng.integers(len(LETTERS))], font, (shift[0] + side * pitch, shift[1]))
    angle = rng.uniform(-max_angle, max_angle)
    layer, neighbours = (x.rotate(angle, resample=Image.BILINEAR) for x in (layer, neighbours))
    ink = _jittered(ALL_COLORS[color], rng)
    image = _background(big, rng)
    while np.abs(np.asarray(image, dtype=float).mean((0, 1)) - ink).sum() < 90:  # a letter one can see
        image = _background(big, rng)
    other = tuple(ALL_COLORS)[rng.integers(len(ALL_COLORS))]
    image.paste(Image.new("RGB", (big, big), _jittered(ALL_COLORS[other], rng)), (0, 0), neighbours)
    image.paste(Image.new("RGB", (big, big), ink), (0, 0), layer)
    if rng.random() < LOW_RES_SHARE:
        small = int(rng.integers(10, 21))
        image = image.resize((small, small), Image.BOX).resize((size, size), Image.BILINEAR)
    else:
        image = image.resize((size, size), Image.BOX)
    if rng.random() < 0.5:
        image = image.filter(ImageFilter.GaussianBlur(rng.uniform(0.3, 1.2)))
    return image


def glyph_batch(n: int, rng: np.random.Generator, fonts: tuple[str, ...], colors: tuple[str, ...],
                size: int, upright: float = UPRIGHT_SHARE) -> tuple[torch.Tensor, list[tuple[str, str]], list[str]]:
    """n random glyph images [n, 3, size, size] in [0, 1], their (color, letter), their captions.
    A share `upright` of them stands within UPRIGHT_ANGLE of upright, the rest at any angle."""
    images, labels, captions = [], [], []
    for _ in range(n):
        letter, color = LETTERS[rng.integers(len(LETTERS))], colors[rng.integers(len(colors))]
        max_angle = UPRIGHT_ANGLE if rng.random() < upright else 180.0
        image = render_glyph(letter, color, fonts[rng.integers(len(fonts))], rng, size, max_angle)
        images.append(torch.from_numpy(np.array(image)).permute(2, 0, 1))
        labels.append((color, letter))
        captions.append(CAPTIONS[rng.integers(len(CAPTIONS))].format(color=color, letter=letter))
    return torch.stack(images).float().div_(255.0), labels, captions


def normalize(images: torch.Tensor) -> torch.Tensor:
    """open_clip's image normalization (OpenAI CLIP's mean and std)."""
    from open_clip.constants import OPENAI_DATASET_MEAN, OPENAI_DATASET_STD

    mean = torch.tensor(OPENAI_DATASET_MEAN, device=images.device)[:, None, None]
    std = torch.tensor(OPENAI_DATASET_STD, device=images.device)[:, None, None]
    return (images - mean) / std


def pretrain_glyph_clip(params: GlyphClipParams, out_dir: Path, run=None, show_progress: bool = True) -> dict:
    """Contrastive pretraining; saves out_dir/glyph_clip.pt.

    Rendering a glyph costs about as much as a training step spends on it, so batches come
    from a pool of rendered glyphs of which `refresh` are rendered anew each step: over a run
    the model sees pool_size + steps * refresh distinct images at a fraction of the cost."""
    import open_clip
    from open_clip.loss import ClipLoss

    from seepp.core.progress import progress_bar

    register_glyph_clip()
    torch.manual_seed(params.seed)
    rng = np.random.default_rng(params.seed)
    device = training.device()
    model = open_clip.create_model(GLYPH_CLIP, pretrained=None, output_dict=True).to(device)
    tokenizer = open_clip.get_tokenizer(GLYPH_CLIP)
    size = GLYPH_CLIP_CONFIG["vision_cfg"]["image_size"]
    optimizer = training.adamw(model.parameters(), params.learning_rate, weight_decay=0.1)
    schedule = training.warmup_cosine(optimizer, params.steps)
    contrastive = ClipLoss()
    colors = tuple(ALL_COLORS)
    pool, _, captions = glyph_batch(params.pool_size, rng, TRAIN_FONTS, colors, size)
    tokens = tokenizer(captions)
    model.train()
    losses = []
    with progress_bar("glyph clip", total=params.steps, enabled=show_progress) as advance:
        for step in range(params.steps):
            fresh = torch.from_numpy(rng.choice(params.pool_size, params.refresh, replace=False))
            pool[fresh], _, captions = glyph_batch(params.refresh, rng, TRAIN_FONTS, colors, size)
            tokens[fresh] = tokenizer(captions)
            batch = torch.from_numpy(rng.choice(params.pool_size, params.batch_size, replace=False))
            out = model(normalize(pool[batch].to(device)), tokens[batch].to(device))
            loss = contrastive(out["image_features"], out["text_features"], out["logit_scale"])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
            with torch.no_grad():  # CLIP's clamp of the learned temperature
                model.logit_scale.clamp_(0, math.log(100))
            losses.append(loss.item())
            if run is not None:
                run.log_step(step, loss=losses[-1], lr=schedule.get_last_lr()[0])
            advance()
    training.save_checkpoint(model.cpu().state_dict(), out_dir / GLYPH_CLIP_FILE)
    tail = max(1, params.steps // 10)
    return {"steps": params.steps, "batch_size": params.batch_size,
            "distinct_images": params.pool_size + params.steps * params.refresh,
            "first_loss": round(float(np.mean(losses[:tail])), 4),
            "final_loss": round(float(np.mean(losses[-tail:])), 4),
            "parameters": sum(p.numel() for p in model.parameters())}


def scene_objects_texts() -> tuple[list[Obj], list[str]]:
    """The 156 scene objects and the grammar's text for each ("the purple F")."""
    objects = [Obj(color, letter) for letter in LETTERS for color in COLORS]
    return objects, [o.text for o in objects]


def _accuracy(predicted: list[Obj], truth: list[tuple[str, str]]) -> dict:
    n = len(truth)
    letter = sum(p.letter == t[1] for p, t in zip(predicted, truth))
    color = sum(p.color == t[0] for p, t in zip(predicted, truth))
    both = sum(p.letter == t[1] and p.color == t[0] for p, t in zip(predicted, truth))
    return {"images": n, "letter": round(100 * letter / n, 2), "color": round(100 * color / n, 2),
            "both": round(100 * both / n, 2)} if n else {"images": 0}


@torch.no_grad()
def zero_shot(model, tokenizer, images: torch.Tensor, labels: list[tuple[str, str]]) -> dict:
    """Each image's nearest of the 156 texts "the {color} {L}" (6 scene colors x 26 letters):
    accuracy of its letter, its color and both (chance: 3.8%, 16.7%, 0.6%)."""
    objects, texts = scene_objects_texts()
    text = model.encode_text(tokenizer(texts))
    text = text / text.norm(dim=-1, keepdim=True)
    side = model.visual.image_size
    side = side[0] if isinstance(side, (tuple, list)) else side
    predicted = []
    for start in range(0, len(images), 256):
        batch = torch.nn.functional.interpolate(images[start:start + 256], size=(side, side), mode="bilinear",
                                                align_corners=False)
        features = model.encode_image(normalize(batch))
        features = features / features.norm(dim=-1, keepdim=True)
        predicted += [objects[i] for i in (features @ text.T).argmax(1).tolist()]
    return _accuracy(predicted, labels)


def held_out_glyphs(n: int, seed: int, upright: bool) -> tuple[torch.Tensor, list[tuple[str, str]]]:
    """Glyph renders in fonts training never used, in the scene's 6 colors, upright or at any angle."""
    images, labels, _ = glyph_batch(n, np.random.default_rng(seed + 1 + upright), HELD_OUT_FONTS, COLORS,
                                    GLYPH_CLIP_CONFIG["vision_cfg"]["image_size"], upright=float(upright))
    return images, labels


def scene_crops(frames, videos: list[dict]) -> dict[str, tuple[torch.Tensor, list[tuple[str, str]]]]:
    """16 px crops around the letters of rendered scene frames (each video's initial frame:
    the 6 letters lying at any angle; its final frame: the word upright on the board)."""
    from seepp.data.keyframes import frame_set
    from seepp.nn.crops import crops_at, images_to_tensor

    data = frame_set(frames, videos, keyframes_only=True)
    images = images_to_tensor(data.images)
    out = {"off_board": ([], []), "on_board": ([], [])}
    for i in range(len(data)):
        board = data.boards[i]
        if len(data.off_board[i]) == len(data.scenes[i]):  # nothing placed yet
            centres = [(row, col) for _, row, col in data.off_board[i]]
            labels = [(obj.color, obj.letter) for obj, _, _ in data.off_board[i]]
            kind = "off_board"
        elif all(cell["letter"] for cell in board):
            centres = data.slot_pixels[i].tolist()
            labels = [(cell["color"], cell["letter"]) for cell in board]
            kind = "on_board"
        else:
            continue
        out[kind][0].append(crops_at(images[i:i + 1], torch.tensor([centres], dtype=torch.float32)))
        out[kind][1].extend(labels)
    return {kind: (torch.cat(crops) if crops else torch.zeros(0, 3, 16, 16), labels)
            for kind, (crops, labels) in out.items()}
