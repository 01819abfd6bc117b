# The whole pipeline in about 16 minutes on 2 cores (measured; about 20 on a slow day of this machine):
# `seepp repro --profile quick`. A fifth of the default's videos at 64 px, the same models at their default
# sizes; the minutes go to ecsm_copy (3 epochs at batches of 8: its validation boards read 79.4 % by the
# judge, 48.8 % at the default's 2 epochs of 16), taken from the planner's epochs, the glyph CLIP's steps
# and the evaluation's z samples (the readers keep theirs: at 4 OCR epochs the loop's inventory was read
# exactly on 5 % of test frames, 56 % at 8). What it reaches: docs/results.md ("The quick profile").
data:
  n_videos: 1000
  n_words: 700
render:
  image_size: 64  # the models read 64 px: only the figures lose detail
sides:
  validation_videos: 40
  judge_videos: 500
  reader_videos: 120
planner:
  epochs: 4
video:
  batch_size: 8  # twice the steps of the default's 16 in the same frames: 3 epochs read as 4 did at 16
  copy:
    epochs: 3
text_encoder:
  glyph_clip:
    steps: 250
    pool_size: 8192
    eval_images: 780
evaluate:
  samples: 1
  showcase: 2
spell:
  k: 4
  checks: [2, 4]
