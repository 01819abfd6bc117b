"""DVC stage `text_encoder`: the frozen text encoder ECSM embeds instructions with.

`clip` with no `pretrained`: pretrain See-PP's glyph CLIP on rendered glyph/caption pairs
(models/text_encoder/glyph_clip.pt), then measure its zero-shot reading of held-out glyphs
and of letters cut from the random split's test frames (metrics/text_encoder.json).
`clip` with a tag or a checkpoint: load it and measure the same. `minilm`, `onehot`: text
only, nothing to train here. In every case models/text_encoder/encoder.json says which.
"""

from seepp.core.errors import run_stage
from seepp.core.files import write_json, write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import MANIFEST_DIR, SPEC_FILE, TEXT_ENCODER_DIR, TEXT_ENCODER_METRICS, curve_file
from seepp.core.tracking import tracked_run
from seepp.data.manifest import read_frames, read_videos
from seepp.data.splits import train_test
from seepp.text.encoders import ClipEncoder, MiniLMEncoder
from seepp.text.glyph_clip import (
    GLYPH_CLIP_FILE,
    UPRIGHT_ANGLE,
    held_out_glyphs,
    pretrain_glyph_clip,
    scene_crops,
    zero_shot,
)


def main():
    params = load_params()
    choice = params.text_encoder
    TEXT_ENCODER_DIR.mkdir(parents=True, exist_ok=True)
    spec, metrics = {"name": choice.name}, {"encoder": choice.name}
    with tracked_run("text_encoder", {"seed": params.seed, "text_encoder": as_mapping(choice)}) as run:
        if choice.name == "clip":
            glyph = choice.glyph_clip
            pretrained = choice.pretrained
            if pretrained is None:
                metrics["pretraining"] = pretrain_glyph_clip(glyph, TEXT_ENCODER_DIR, run)
                pretrained = str(TEXT_ENCODER_DIR / GLYPH_CLIP_FILE)
            encoder = ClipEncoder(choice.model, pretrained, cache_dir=None)
            spec |= {"model": choice.model, "pretrained": pretrained, "identity": encoder.identity, "dim": encoder.dim}
            _, test = train_test(read_videos(MANIFEST_DIR).to_pylist(), "random")
            crops = scene_crops(read_frames(MANIFEST_DIR), test)
            metrics["zero_shot"] = {
                **{f"held_out_glyphs_{pose}": zero_shot(
                    encoder.model, encoder.tokenizer, *held_out_glyphs(glyph.eval_images, glyph.seed, pose == "upright"))
                   for pose in ("upright", "any_angle")},
                **{f"scene_{kind}": zero_shot(encoder.model, encoder.tokenizer, *crops[kind]) for kind in crops},
                "how": "nearest of the 156 texts 'the {color} {L}'; held-out glyphs in fonts training never used, "
                       f"upright (within {UPRIGHT_ANGLE:g} degrees) or at any angle; "
                       "scene crops: 16 px around each letter of the random split's test videos, initial frame "
                       "(letters at any angle) and final frame (the word on the board)"}
        else:
            encoder = MiniLMEncoder(cache_dir=None) if choice.name == "minilm" else None
            spec |= {"identity": encoder.identity, "dim": encoder.dim} if encoder else {}
            metrics["zero_shot"] = "n/a: a text-only encoder"
        run.log_metrics(metrics)
        write_json(TEXT_ENCODER_DIR / SPEC_FILE, spec)
        run.log_model(TEXT_ENCODER_DIR, "text_encoder")
    write_metrics(TEXT_ENCODER_METRICS, metrics, first=("zero_shot",))
    write_json(curve_file("text_encoder"), run.curve())  # [] unless glyph CLIP was trained
    if isinstance(metrics["zero_shot"], dict):
        shot = metrics["zero_shot"]
        print(f"text_encoder: glyph CLIP zero-shot letter and color, held-out glyphs upright "
              f"{shot['held_out_glyphs_upright']['both']}%, at any angle {shot['held_out_glyphs_any_angle']['both']}%; "
              f"scene letters on the board {shot['scene_on_board'].get('both', 'n/a')}%, "
              f"on the table {shot['scene_off_board'].get('both', 'n/a')}%")
    else:
        print(f"text_encoder: {choice.name}")


if __name__ == "__main__":
    run_stage(main)
