"""params.yaml: one dataclass per section, each option with its type, its default, its range and a one-line doc.

The defaults are the default profile: params.yaml holds the same values, each with its option's doc
as its comment (`params_yaml()` writes it; a test keeps the two equal). `load_params` checks the
whole file before any work starts and returns it typed (`Params`): an unknown key anywhere (a typo
in a profile, `dvc exp run -S video.rnn_sise=64`), a wrong type or a value out of range stops the
stage with one line that names the key. Stages and the library take their section (`p.video`).
How an option is declared and checked: seepp.core.options.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass
from pathlib import Path

from seepp.core.grammar import COLORS, LETTERS
from seepp.core.options import as_mapping, coerce, fail, option, options_yaml, parse, read_params_file, top_level
from seepp.core.paths import PARAMS_FILE
from seepp.core.registry import ENCODERS, KEYFRAME_ONLY, MODELS, MODES, SPLITS

__all__ = ["Params", "as_mapping", "check_params", "defaults", "load_params", "params_yaml", "read_params_file"]


@dataclass(frozen=True)
class DataParams:
    seed: int = top_level(0, "the pipeline's seed")
    n_videos: int = option(5154, "videos rendered (the paper's 5154)", low=1)
    n_words: int = option(3368, "distinct 4-letter words among them (the paper's 3368)", low=1)
    word_list: str = option("english-words:web2", "english-words:NAME, or a text file, one 4-letter word a line")
    colors: tuple[str, ...] = option(tuple(COLORS), "the letters' colors", choices=COLORS)
    unseen_letters: tuple[str, ...] = option(("F", "J", "Q", "X"), "never in a training scene of the unseen split")
    random_test_fraction: float = option(0.0904, "the random split's test share (the paper's 466 of 5154 videos)",
                                         above=0, high=1)
    random_test_word_fraction: float = option(0.1312, "words with a video on the random split's test side "
                                                       "(the paper's 442 of 3368)", above=0, high=1)
    random_test_only_fraction: float = option(0.0564, "words with every video on the random split's test side "
                                                      "(the paper's 190 of 3368)", above=0, high=1)
    unseen_word_fraction: float = option(0.1131, "words holding an unseen letter (the paper's 381 of 3368)",
                                         above=0, high=1)
    unseen_video_fraction: float = option(0.0968, "videos spelling such a word: the unseen split's test side "
                                                  "(the paper's 499 of 5154)", above=0, high=1)

    def __post_init__(self):
        if self.n_words > self.n_videos:
            fail(f"data.n_words must be in 1..n_videos ({self.n_videos}), got {self.n_words}")
        if not self.colors or len(set(self.colors)) != len(self.colors):
            fail(f"data.colors must be distinct and not empty, got {list(self.colors)}")
        unseen = self.unseen_letters
        if len(unseen) != 4 or len(set(unseen)) != 4 or not all(ch in LETTERS for ch in unseen):
            fail(f"data.unseen_letters must be 4 distinct capital letters, got {list(unseen)}")


@dataclass(frozen=True)
class RenderParams:
    image_size: int = option(128, "stored frame size in pixels; the models downsample to 64", low=32, high=1024)
    dense: bool = option(False, "store every frame along the arm's path (video.mode=dense needs them), "
                                "not only the 5 keyframes, which need no path")
    frames_per_action: int = option(6, "dense frames per action, the last being its keyframe (render.dense only)",
                                    low=1, high=30)
    videos_per_shard: int = option(25, "videos per Parquet shard of data/raw", low=1)


@dataclass(frozen=True)
class PlannerParams:
    seed: int = top_level(0, "the pipeline's seed")
    train_seed: int | None = top_level(None, "the training's draw; null: the seed")
    base_model: str | None = option(None, "a model to fine-tune (gpt2-medium, or a folder); null: GPT-2 from scratch")
    scene_aware: bool = option(True, "the prompt lists the scene's 6 objects, so plans name colors that exist")
    augment_orders: bool = option(False, "train on every policy-valid order of each training scene")
    recolorings: int = option(4, "extra copies of each scene and plan with the color names permuted", low=0)
    n_layer: int = option(3, "GPT-2 layers", low=1)
    n_embd: int = option(96, "GPT-2 width", low=1)
    n_head: int = option(4, "GPT-2 attention heads", low=1)
    epochs: int = option(6, "passes over the corpus", low=1)
    batch_size: int = option(32, "plans per step", low=1)
    learning_rate: float = option(0.003, "AdamW's peak learning rate (warm-up, then cosine)", above=0)

    def __post_init__(self):
        if self.n_embd % self.n_head:
            fail("planner.n_embd must be a multiple of planner.n_head")


@dataclass(frozen=True)
class ReaderParams:
    """How a reader of frames (the OCR, the judge) is built and trained on rendered frames."""

    seed: int = top_level(0, "the pipeline's seed")
    locator_width: int = option(48, "channels of the net that finds the slots and the letters", low=1)
    glyph_width: int = option(24, "channels of the net that reads one letter (x2, x4 deeper)", low=1)
    hidden: int = option(128, "the glyph reader's hidden width", low=1)
    epochs: int = option(8, "passes over the training frames", low=1)
    batch_size: int = option(64, "frames per step", low=1)
    locator_frames: int = option(16, "of each step's frames, those the locator trains on (its losses level off "
                                     "early; the glyph reader's, on every frame's crops, keep falling)", low=1)
    learning_rate: float = option(0.002, "Adam's peak learning rate", above=0)
    blur_max: float = option(1.5, "training blurs half the frames with a Gaussian of sigma up to this (pixels)")
    noise_max: float = option(0.03, "and adds noise of std up to this (images in 0..1)")


@dataclass(frozen=True)
class OcrParams(ReaderParams):
    """The loop's reader: a reader trained with copies drawn as ecsm_copy draws them."""

    copy_share: float = option(0.75, "of a training keyframe's placed letters, those drawn as a pixel-moving video "
                                     "model draws them (seepp.ocr.paste)", low=0, high=1)
    copy_soften_max: float = option(0.8, "the most such a copy is blurred, with its mask (pixels)", low=0, high=5)
    copy_jitter_px: float = option(1.5, "the most a copy lands off its slot's centre (pixels)", low=0, high=5)
    eval_blur_sigmas: tuple[float, ...] = option((0.5, 1.0, 1.5), "the blur sigmas the test keyframes are read at",
                                                 above=0, high=5)


@dataclass(frozen=True)
class SidesParams:
    """Fresh scenes beside the dataset (seepp.data.sides): each from its own seeds, so none is a
    training or test scene of either split."""

    validation_videos: int = option(100, "each split's validation side: fresh scenes of its test side's words, "
                                         "where every choice is made (the test side is read only to report)", low=1)
    judge_videos: int = option(2000, "the judge's training scenes: words outside the dataset, any letter among "
                                     "the distractors", low=1)
    reader_videos: int = option(450, "scenes of words outside the dataset holding an unseen letter: where the OCR "
                                     "learns them, as it trains on no test scene of either split", low=0)


@dataclass(frozen=True)
class GlyphClipParams:
    seed: int = top_level(0, "the pipeline's seed")
    steps: int = option(1500, "contrastive training steps", low=1)
    batch_size: int = option(128, "glyph/caption pairs per step", low=1)
    learning_rate: float = option(0.001, "AdamW's peak learning rate", above=0)
    pool_size: int = option(16384, "glyphs kept rendered; each step draws its batch from them", low=1)
    refresh: int = option(32, "glyphs of the pool rendered anew each step", low=1)
    eval_images: int = option(1560, "held-out glyph renders (each pose) for the zero-shot measure", low=1)

    def __post_init__(self):
        if max(self.refresh, self.batch_size) > self.pool_size:
            fail("text_encoder.glyph_clip refresh and batch_size cannot exceed pool_size")


@dataclass(frozen=True)
class TextEncoderParams:
    name: str = option("clip", "clip | minilm | onehot: the frozen encoder ECSM embeds instructions with",
                       choices=ENCODERS)
    model: str = option("seepp-glyph-clip", "an open_clip model (clip only)")
    pretrained: str | None = option(None, "an open_clip tag or a checkpoint path; null: pretrain the glyph CLIP here")
    glyph_clip: GlyphClipParams = option(GlyphClipParams(), "See-PP's own small CLIP, pretrained on rendered glyphs")


@dataclass(frozen=True)
class CopyParams:
    """ecsm_copy's own options; the paper's four models ignore them."""

    width: int = option(16, "the letter finder's channels at 64 px (x2 at 32 px, x4 below), and the fill decoder's: "
                            "ecsm_copy's network width, in place of video.nf", low=1)
    epochs: int = option(2, "ecsm_copy's epochs, in place of video.epochs (its step costs more; it needs fewer)", low=1)
    pasted_letters: int = option(2, "font-rendered letters pasted on the table of each training video: the prior",
                                 low=0)
    locate_weight: float = option(0.1, "the finders' losses (where each letter, slot, relation is) beside the pixels'",
                                  low=0)
    hidden_letters: tuple[str, ...] = option((), "letters the glyph prior and the angle templates never show "
                                                 "(strict zero-shot: the unseen split's F, J, Q, X)", choices=LETTERS)
    prior_fonts: str = option("all", "the glyph prior's fonts: all (the glyph CLIP's, the scene's among them) | "
                                     "other (none of the scene's typeface; the templates in another font)",
                              choices=("all", "other"))  # seepp.video.glyph_prior.PRIOR_FONTS' keys


@dataclass(frozen=True)
class VideoParams:
    model: str = top_level("ecsm_copy", "the video model the train stage trains")
    seed: int = top_level(0, "the pipeline's seed")
    train_seed: int | None = top_level(None, "the training's draw; null: the seed")
    mode: str = option("keyframe", "keyframe (5 frames a video) | dense (every frame)", choices=MODES)
    g_dim: int = option(64, "the encoder's output (SVG-LP: 128)", low=1)
    z_dim: int = option(10, "the latent's size", low=1)
    rnn_size: int = option(128, "LSTM width (SVG-LP: 256)", low=1)
    predictor_layers: int = option(2, "the frame predictor's LSTM layers", low=1)
    prior_layers: int = option(1, "layers of the Gaussian-LSTM prior and posterior", low=1)
    nf: int = option(32, "the encoder's first width (SVG-LP: 64); ecsm_copy's is video.copy.width", low=1)
    n_slots: int = option(32, "ECSM's concept slots (CSM has one per concept of its dictionary)", low=1)
    slot_dim: int = option(8, "each slot's key size", low=1)
    concept_dim: int = option(32, "each constituent's composed concept vector c^j", low=1)
    beta: float = option(0.0001, "the KL term's weight", low=0)
    learning_rate: float = option(0.002, "Adam's learning rate", above=0)
    beta1: float = option(0.9, "Adam's beta1", low=0, high=0.999999)
    batch_size: int = option(16, "the global batch, over all processes", low=1)
    epochs: int = option(7, "passes over the training videos (ecsm_copy: video.copy.epochs)", low=1)
    checkpoint_every: int = option(200, "steps between resumable checkpoints", low=1)
    held_out: int = option(16, "training-split videos kept out of training: their loss and errors, logged each "
                               "epoch, show overfitting", low=0)
    copy: CopyParams = option(CopyParams(), "ecsm_copy only (seepp/video/copy_model.py)")

    @property
    def run_epochs(self) -> int:
        return self.copy.epochs if self.model == "ecsm_copy" else self.epochs

    def __post_init__(self):
        if self.model in KEYFRAME_ONLY and self.mode != "keyframe":
            fail(f"{self.model} imagines keyframes only (video.mode: keyframe), got {self.mode!r}")


@dataclass(frozen=True)
class EvaluateParams:
    samples: int = option(2, "z samples per test video (image metrics: mean over them and best of them)", low=1)
    showcase: int = option(3, "test videos of each split every run imagines, for the report's figures and gallery",
                           low=0)


@dataclass(frozen=True)
class SpellParams:
    k: int = option(8, "plans per test scene: the greedy free plan, then k - 1 sampled (each imagined once)", low=1)
    checks: tuple[int, ...] = option((4, 8), "the K at which the imagination and symbolic checks are scored: "
                                             "each the first K of the k plans", low=1)

    def __post_init__(self):
        if not self.checks or not all(c <= self.k for c in self.checks):
            fail(f"spell.checks must each be from 1 to spell.k, got k={self.k}, checks={list(self.checks)!r}")


@dataclass(frozen=True)
class Params:
    """The whole of params.yaml."""

    seed: int = option(0, "the pipeline's seed: every stage's randomness derives from it", low=0)
    train_seed: int | None = option(None, "the planner's and the video model's training draw (initial weights, "
                                          "batch order, augmentation); null: the seed. The data, held-out videos "
                                          "and evaluation keep the seed (`seepp ablate --train-seeds 1,2`)", low=0)
    split: str = option("random", "random | unseen: which split the training and evaluation stages use",
                        choices=SPLITS)
    model: str = option("ecsm_copy", "ecsm_copy | ecsm | ecsm_noplan | csm | svg_lp: the video model trained",
                        choices=tuple(MODELS))
    data: DataParams = option(DataParams(), "the dataset")
    render: RenderParams = option(RenderParams(), "the renderer")
    planner: PlannerParams = option(PlannerParams(), "the GPT-2 planner")
    ocr: OcrParams = option(OcrParams(), "the OCR, the loop's reader (trained on the random split's training "
                                         "frames that are on no test side, and sides.reader)")
    sides: SidesParams = option(SidesParams(), "fresh scenes beside the dataset: validation sides, the judge's and "
                                               "the OCR's own")
    judge: ReaderParams = option(ReaderParams(), "the independent judge: a reader trained on sides.judge's rendered "
                                                 "frames alone (no copies, no model's output), the epoch read best on "
                                                 "the validation sides kept")
    text_encoder: TextEncoderParams = option(TextEncoderParams(), "the frozen text encoder")
    video: VideoParams = option(VideoParams(), "the video model")
    evaluate: EvaluateParams = option(EvaluateParams(), "the video model on its split's test videos")
    spell: SpellParams = option(SpellParams(), "see, plan, predict, act on the split's test scenes")

    def __post_init__(self):
        if self.video.mode == "dense" and not self.render.dense:
            fail("video.mode: dense needs render.dense: true (the dataset would hold keyframes only)")


TOP_LEVEL = ("seed", "train_seed", "split", "model")


def check_params(params: dict) -> Params:
    """The whole params mapping, checked and typed; SeeppError (one line) on the first fault."""
    if not isinstance(params, dict):
        fail("params.yaml must be a mapping of sections")
    hints = typing.get_type_hints(Params)
    top = {name: coerce(params[name], hints[name], name, {}) if name in params
           else Params.__dataclass_fields__[name].default for name in TOP_LEVEL}
    return parse(Params, params, "", top)


def load_params(path: Path = PARAMS_FILE) -> Params:
    """params.yaml, checked everywhere and typed."""
    return check_params(read_params_file(path))


def defaults() -> dict:
    """The default profile as a params mapping (what params.yaml holds)."""
    return as_mapping(Params())


def params_yaml() -> str:
    """params.yaml as the default profile writes it: every option's default, its doc as its comment."""
    header = ["# The default profile: `dvc repro` end to end on a 2-core laptop. Written by",
              "# seepp.core.params.params_yaml() from the dataclasses there (their docs are these comments);",
              "# profiles/*.yaml override these keys through `dvc exp run -S`."]
    return options_yaml(Params(), header)
