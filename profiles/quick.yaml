# The whole pipeline in 18 minutes on 2 cores: `seepp repro --profile quick`. A fifth of the
# default's videos at 64 px, the same models at their default sizes and epochs (the glyph CLIP for
# fewer steps), so its planner, OCR and ecsm_copy are the default's trained on less. What it reaches,
# measured (its ecsm_copy does not yet imagine legible boards): docs/results.md ("The quick profile").
data:
  n_videos: 1000
  n_words: 700
render:
  image_size: 64  # the models read 64 px: only the figures lose detail
sides:
  validation_videos: 40
  judge_videos: 500
  reader_videos: 120
text_encoder:
  glyph_clip:
    steps: 400
    pool_size: 8192
    eval_images: 780
evaluate:
  showcase: 2
spell:
  k: 4
  checks: [2, 4]
