"""params.yaml: one dataclass per section, each field with its type, its default and a one-line doc.

The defaults are the default profile (params.yaml holds the same values, written out for DVC
and for reading; a test keeps the two equal). `load_params` checks the whole file before any
work starts: an unknown key anywhere (a typo in a profile, `dvc exp run -S video.rnn_sise=64`),
a wrong type or a value out of range stops the stage with one line that names the key.
"""

from __future__ import annotations

import difflib
import types
import typing
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import ClassVar

import yaml

from seepp.core.errors import SeeppError
from seepp.core.grammar import COLORS, LETTERS
from seepp.core.paths import PARAMS_FILE
from seepp.core.registry import ENCODERS, KEYFRAME_ONLY, MODELS, MODES, SPLITS


def option(default, doc: str):
    """A field of a params section: its default and its one-line doc."""
    return field(default=default, metadata={"doc": doc})


def top_level(default, doc: str):
    """A field a section takes from params.yaml's top level (the seed, the model), not from its own keys."""
    return field(default=default, metadata={"doc": doc, "top_level": True})


def _fail(message: str):
    raise SeeppError(f"params: {message}")


def _unknown_key(where: str, key: str, known: list[str]):
    name = f"{where}.{key}" if where else str(key)
    nearest = difflib.get_close_matches(str(key), known, n=1, cutoff=0.5)
    hint = f"; did you mean {where + '.' if where else ''}{nearest[0]}?" if nearest else f"; known: {', '.join(known)}"
    _fail(f"unknown key {name}{hint}")


def _coerce(value, kind, name: str, top: dict):
    """value as `kind` (a dataclass section, int, float, bool, str, X | None, tuple[X, ...])."""
    if is_dataclass(kind):
        return _parse(kind, value, name, top)
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, name, top)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            _fail(f"{name} must be a list, got {value!r}")
        return tuple(_coerce(item, args[0], f"{name}[{i}]", top) for i, item in enumerate(value))
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, kind) or (kind in (int, float) and isinstance(value, bool)):
        _fail(f"{name} must be {kind.__name__}, got {value!r}")
    return value


def _parse(cls, mapping, where: str, top: dict):
    if not isinstance(mapping, dict):
        _fail(f"{where or 'the file'} must be a mapping of keys, got {mapping!r}")
    own = [f for f in fields(cls) if not f.metadata.get("top_level")]
    for key in mapping:
        if key not in {f.name for f in own}:
            _unknown_key(where, key, [f.name for f in own])
    hints = typing.get_type_hints(cls)
    values = {}
    for f in fields(cls):
        if f.metadata.get("top_level"):
            values[f.name] = top[f.name]
        elif f.name in mapping:
            values[f.name] = _coerce(mapping[f.name], hints[f.name], f"{where}.{f.name}" if where else f.name, top)
        else:
            values[f.name] = f.default if f.default is not MISSING else f.default_factory()
            if is_dataclass(values[f.name]):  # a section left out: its defaults, with this file's top-level values
                values[f.name] = _parse(hints[f.name], {}, f"{where}.{f.name}" if where else f.name, top)
    return cls(**values)


class Section:
    """A params section: `from_params` reads it out of the whole (checked) params mapping."""

    PATH: ClassVar[str]  # where it sits in params.yaml, e.g. "text_encoder.glyph_clip"

    @classmethod
    def from_params(cls, params: dict):
        value = check_params(params)
        for name in cls.PATH.split("."):
            value = getattr(value, name)
        return value


@dataclass(frozen=True)
class DataParams(Section):
    PATH = "data"
    seed: int = top_level(0, "the pipeline's seed")
    n_videos: int = option(5154, "videos rendered (the paper's 5154)")
    n_words: int = option(3368, "distinct 4-letter words among them (the paper's 3368)")
    word_list: str = option("english-words:web2", "english-words:NAME, or a text file, one 4-letter word a line")
    colors: tuple[str, ...] = option(tuple(COLORS), "the letters' colors")
    unseen_letters: tuple[str, ...] = option(("F", "J", "Q", "X"), "never in a training scene of the unseen split")
    random_test_fraction: float = option(0.0904, "the random split's test share (the paper's 466 of 5154 videos)")
    random_test_word_fraction: float = option(0.1312, "words with a video on the random split's test side "
                                                       "(the paper's 442 of 3368)")
    random_test_only_fraction: float = option(0.0564, "words with every video on the random split's test side "
                                                      "(the paper's 190 of 3368)")
    unseen_word_fraction: float = option(0.1131, "words holding an unseen letter (the paper's 381 of 3368)")
    unseen_video_fraction: float = option(0.0968, "videos spelling such a word: the unseen split's test side "
                                                  "(the paper's 499 of 5154)")

    def __post_init__(self):
        if self.n_videos <= 0:
            _fail(f"data.n_videos must be positive, got {self.n_videos}")
        if not 0 < self.n_words <= self.n_videos:
            _fail(f"data.n_words must be in 1..n_videos ({self.n_videos}), got {self.n_words}")
        unknown = [c for c in self.colors if c not in COLORS]
        if unknown:
            _fail(f"unknown colors {unknown}; known: {', '.join(COLORS)}")
        if not self.colors or len(set(self.colors)) != len(self.colors):
            _fail(f"data.colors must be distinct and not empty, got {list(self.colors)}")
        unseen = self.unseen_letters
        if len(unseen) != 4 or len(set(unseen)) != 4 or not all(ch in LETTERS for ch in unseen):
            _fail(f"data.unseen_letters must be 4 distinct capital letters, got {list(unseen)}")
        for name in ("random_test_fraction", "random_test_word_fraction", "random_test_only_fraction",
                     "unseen_word_fraction", "unseen_video_fraction"):
            if not 0.0 < getattr(self, name) < 1.0:
                _fail(f"data.{name} must be between 0 and 1, got {getattr(self, name)}")


@dataclass(frozen=True)
class RenderParams(Section):
    PATH = "render"
    image_size: int = option(128, "stored frame size in pixels; the models downsample to 64")
    dense: bool = option(False, "store every frame along the arm's path (video.mode=dense needs them), "
                                "not only the 5 keyframes, which need no path")
    frames_per_action: int = option(6, "dense frames per action, the last being its keyframe (render.dense only)")
    videos_per_shard: int = option(25, "videos per Parquet shard of data/raw")

    def __post_init__(self):
        if not 32 <= self.image_size <= 1024:
            _fail(f"render.image_size must be in 32..1024, got {self.image_size}")
        if not 1 <= self.frames_per_action <= 30:
            _fail(f"render.frames_per_action must be in 1..30, got {self.frames_per_action}")
        if self.videos_per_shard < 1:
            _fail(f"render.videos_per_shard must be positive, got {self.videos_per_shard}")


@dataclass(frozen=True)
class PlannerParams(Section):
    PATH = "planner"
    seed: int = top_level(0, "the pipeline's seed")
    base_model: str | None = option(None, "a model to fine-tune (gpt2-medium, or a folder); null: GPT-2 from scratch")
    scene_aware: bool = option(True, "the prompt lists the scene's 6 objects, so plans name colors that exist")
    augment_orders: bool = option(False, "train on every policy-valid order of each training scene")
    recolorings: int = option(4, "extra copies of each scene and plan with the color names permuted")
    n_layer: int = option(3, "GPT-2 layers")
    n_embd: int = option(96, "GPT-2 width")
    n_head: int = option(4, "GPT-2 attention heads")
    epochs: int = option(6, "passes over the corpus")
    batch_size: int = option(32, "plans per step")
    learning_rate: float = option(0.003, "AdamW's peak learning rate (warm-up, then cosine)")

    def __post_init__(self):
        sizes = (self.n_layer, self.n_embd, self.n_head, self.epochs, self.batch_size)
        if min(sizes) < 1 or self.recolorings < 0:
            _fail("planner sizes, epochs and batch_size must be positive, recolorings >= 0")
        if self.n_embd % self.n_head:
            _fail("planner.n_embd must be a multiple of planner.n_head")
        if self.learning_rate <= 0:
            _fail(f"planner.learning_rate must be positive, got {self.learning_rate}")


@dataclass(frozen=True)
class OcrParams(Section):
    PATH = "ocr"
    seed: int = top_level(0, "the pipeline's seed")
    locator_width: int = option(48, "channels of the net that finds the slots and the letters")
    glyph_width: int = option(24, "channels of the net that reads one letter (x2, x4 deeper)")
    hidden: int = option(128, "the glyph reader's hidden width")
    epochs: int = option(8, "passes over the training frames")
    batch_size: int = option(64, "frames per step")
    locator_frames: int = option(16, "of each step's frames, those the locator trains on (its losses level off "
                                     "within 3 epochs; the glyph reader's, on every frame's crops, keep falling)")
    learning_rate: float = option(0.002, "Adam's peak learning rate")
    blur_max: float = option(1.5, "training blurs half the frames with a Gaussian of sigma up to this (pixels)")
    noise_max: float = option(0.03, "and adds noise of std up to this (images in 0..1)")
    copy_share: float = option(0.75, "of a training keyframe's placed letters, those drawn as a pixel-moving video "
                                     "model draws them (seepp.ocr.paste)")
    copy_soften_max: float = option(0.8, "the most such a copy is blurred, with its mask (pixels)")
    copy_jitter_px: float = option(1.5, "the most a copy lands off its slot's centre (pixels)")
    eval_blur_sigmas: tuple[float, ...] = option((0.5, 1.0, 1.5), "the blur sigmas the test keyframes are read at")

    def __post_init__(self):
        if not all(0 < s <= 5 for s in self.eval_blur_sigmas):
            _fail(f"ocr.eval_blur_sigmas must be pixels in (0, 5], got {list(self.eval_blur_sigmas)!r}")
        for name in ("locator_width", "glyph_width", "hidden", "epochs", "batch_size", "locator_frames"):
            if getattr(self, name) < 1:
                _fail(f"ocr.{name} must be positive, got {getattr(self, name)}")
        if self.learning_rate <= 0:
            _fail(f"ocr.learning_rate must be positive, got {self.learning_rate}")
        if not 0 <= self.copy_share <= 1:
            _fail(f"ocr.copy_share must be a share in [0, 1], got {self.copy_share}")
        for name in ("copy_soften_max", "copy_jitter_px"):
            if not 0 <= getattr(self, name) <= 5:
                _fail(f"ocr.{name} must be pixels in [0, 5], got {getattr(self, name)}")


@dataclass(frozen=True)
class GlyphClipParams(Section):
    PATH = "text_encoder.glyph_clip"
    seed: int = top_level(0, "the pipeline's seed")
    steps: int = option(1500, "contrastive training steps")
    batch_size: int = option(128, "glyph/caption pairs per step")
    learning_rate: float = option(0.001, "AdamW's peak learning rate")
    pool_size: int = option(16384, "glyphs kept rendered; each step draws its batch from them")
    refresh: int = option(32, "glyphs of the pool rendered anew each step")
    eval_images: int = option(1560, "held-out glyph renders (each pose) for the zero-shot measure")

    def __post_init__(self):
        if min(self.steps, self.batch_size, self.eval_images, self.pool_size, self.refresh) < 1:
            _fail("text_encoder.glyph_clip steps, batch_size, eval_images, pool_size and refresh must be positive")
        if max(self.refresh, self.batch_size) > self.pool_size:
            _fail("text_encoder.glyph_clip refresh and batch_size cannot exceed pool_size")
        if self.learning_rate <= 0:
            _fail(f"text_encoder.glyph_clip.learning_rate must be positive, got {self.learning_rate}")


@dataclass(frozen=True)
class TextEncoderParams(Section):
    PATH = "text_encoder"
    name: str = option("clip", "clip | minilm | onehot: the frozen encoder ECSM embeds instructions with")
    model: str = option("seepp-glyph-clip", "an open_clip model (clip only)")
    pretrained: str | None = option(None, "an open_clip tag or a checkpoint path; null: pretrain the glyph CLIP here")
    glyph_clip: GlyphClipParams = option(GlyphClipParams(), "See-PP's own small CLIP, pretrained on rendered glyphs")

    def __post_init__(self):
        if self.name not in ENCODERS:
            _fail(f"text_encoder.name must be one of {', '.join(ENCODERS)}, got {self.name!r}")


@dataclass(frozen=True)
class CopyParams(Section):
    """ecsm_copy's own options; the paper's four models ignore them."""

    PATH = "video.copy"
    width: int = option(16, "the letter finder's channels at 64 px (x2 at 32 px, x4 below), and the fill decoder's")
    epochs: int = option(2, "ecsm_copy's epochs, in place of video.epochs (its step costs more; it needs fewer)")
    pasted_letters: int = option(2, "font-rendered letters pasted on the table of each training video: the prior")
    locate_weight: float = option(0.1, "the finders' losses (where each letter, slot, relation is) beside the pixels'")

    def __post_init__(self):
        if min(self.width, self.epochs) < 1 or self.pasted_letters < 0 or self.locate_weight < 0:
            _fail("video.copy width and epochs must be positive, pasted_letters and locate_weight >= 0")


@dataclass(frozen=True)
class VideoParams(Section):
    PATH = "video"
    model: str = top_level("ecsm_copy", "the video model the train stage trains")
    seed: int = top_level(0, "the pipeline's seed")
    mode: str = option("keyframe", "keyframe (5 frames a video) | dense (every frame)")
    g_dim: int = option(64, "the encoder's output (SVG-LP: 128)")
    z_dim: int = option(10, "the latent's size")
    rnn_size: int = option(128, "LSTM width (SVG-LP: 256)")
    predictor_layers: int = option(2, "the frame predictor's LSTM layers")
    prior_layers: int = option(1, "layers of the Gaussian-LSTM prior and posterior")
    nf: int = option(32, "the encoder's first width (SVG-LP: 64)")
    n_slots: int = option(32, "ECSM's concept slots (CSM has one per concept of its dictionary)")
    slot_dim: int = option(8, "each slot's key size")
    concept_dim: int = option(32, "each constituent's composed concept vector c^j")
    beta: float = option(0.0001, "the KL term's weight")
    learning_rate: float = option(0.002, "Adam's learning rate")
    beta1: float = option(0.9, "Adam's beta1")
    batch_size: int = option(16, "the global batch, over all processes")
    epochs: int = option(7, "passes over the training videos (ecsm_copy: video.copy.epochs)")
    checkpoint_every: int = option(200, "steps between resumable checkpoints")
    held_out: int = option(16, "training-split videos kept out of training: their loss and errors, logged each "
                               "epoch, show overfitting")
    copy: CopyParams = option(CopyParams(), "ecsm_copy only (seepp/video/copy_model.py)")

    @property
    def run_epochs(self) -> int:
        return self.copy.epochs if self.model == "ecsm_copy" else self.epochs

    def __post_init__(self):
        if self.model not in MODELS:
            _fail(f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        if self.mode not in MODES:
            _fail(f"video.mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        sizes = (self.g_dim, self.z_dim, self.rnn_size, self.predictor_layers, self.prior_layers, self.nf,
                 self.n_slots, self.slot_dim, self.concept_dim, self.batch_size, self.epochs, self.checkpoint_every)
        if min(sizes) < 1:
            _fail("video sizes, batch_size, epochs and checkpoint_every must be positive")
        if self.held_out < 0:
            _fail(f"video.held_out must be at least 0, got {self.held_out}")
        if self.learning_rate <= 0 or self.beta < 0 or not 0 <= self.beta1 < 1:
            _fail("video.learning_rate must be positive, beta >= 0, 0 <= beta1 < 1")
        if self.model in KEYFRAME_ONLY and self.mode != "keyframe":
            _fail(f"{self.model} imagines keyframes only (video.mode: keyframe), got {self.mode!r}")


@dataclass(frozen=True)
class EvaluateParams(Section):
    PATH = "evaluate"
    samples: int = option(2, "z samples per test video (image metrics: mean over them and best of them)")
    showcase: int = option(3, "test videos of each split every run imagines, for the report's figures and gallery")

    def __post_init__(self):
        if self.samples < 1 or self.showcase < 0:
            _fail("evaluate.samples must be at least 1 and evaluate.showcase at least 0")


@dataclass(frozen=True)
class SpellParams(Section):
    PATH = "spell"
    k: int = option(8, "plans per test scene: the greedy free plan, then k - 1 sampled (each imagined once)")
    checks: tuple[int, ...] = option((4, 8), "the K at which the imagination and symbolic checks are scored: "
                                             "each the first K of the k plans")

    def __post_init__(self):
        if self.k < 1 or not self.checks or not all(1 <= c <= self.k for c in self.checks):
            _fail(f"spell.k must be at least 1 and each of spell.checks from 1 to spell.k, got k={self.k}, "
                  f"checks={list(self.checks)!r}")


@dataclass(frozen=True)
class Params:
    """The whole of params.yaml."""

    seed: int = option(0, "the pipeline's seed: every stage's randomness derives from it")
    split: str = option("random", "random | unseen: which split the training and evaluation stages use")
    model: str = option("ecsm_copy", "ecsm_copy | ecsm | ecsm_noplan | csm | svg_lp: the video model trained")
    data: DataParams = option(DataParams(), "the dataset")
    render: RenderParams = option(RenderParams(), "the renderer")
    planner: PlannerParams = option(PlannerParams(), "the GPT-2 planner")
    ocr: OcrParams = option(OcrParams(), "the OCR (trained on the random split's training frames)")
    text_encoder: TextEncoderParams = option(TextEncoderParams(), "the frozen text encoder")
    video: VideoParams = option(VideoParams(), "the video model")
    evaluate: EvaluateParams = option(EvaluateParams(), "the video model on its split's test videos")
    spell: SpellParams = option(SpellParams(), "see, plan, predict, act on the split's test scenes")

    def __post_init__(self):
        if self.seed < 0:
            _fail(f"seed must be >= 0, got {self.seed}")
        if self.split not in SPLITS:
            _fail(f"split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        if self.video.mode == "dense" and not self.render.dense:
            _fail("video.mode: dense needs render.dense: true (the dataset would hold keyframes only)")


TOP_LEVEL = ("seed", "split", "model")


def check_params(params: dict) -> Params:
    """The whole params mapping, checked and typed; SeeppError (one line) on the first fault."""
    if not isinstance(params, dict):
        _fail("params.yaml must be a mapping of sections")
    hints = typing.get_type_hints(Params)
    top = {name: _coerce(params[name], hints[name], name, {}) if name in params
           else Params.__dataclass_fields__[name].default for name in TOP_LEVEL}
    return _parse(Params, params, "", top)


def load_params(path: Path = PARAMS_FILE) -> dict:
    """params.yaml as a mapping, after `check_params` found nothing wrong anywhere in it."""
    try:
        params = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise SeeppError(f"params file not found: {path}") from None
    except UnicodeDecodeError:
        raise SeeppError(f"{path} is not UTF-8 text") from None
    except yaml.YAMLError as error:
        raise SeeppError(f"{path} is not valid YAML: {str(error).splitlines()[0]}") from None
    check_params(params)
    return params


def defaults() -> dict:
    """The default profile as a params mapping (what params.yaml holds)."""
    def plain(value):
        if is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in fields(value) if not f.metadata.get("top_level")}
        return list(value) if isinstance(value, tuple) else value
    return plain(Params())
