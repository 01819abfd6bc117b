# The whole pipeline in minutes, for CI: `seepp repro --profile ci`.
data:
  n_videos: 24
  n_words: 20
render:
  image_size: 64
  frames_per_action: 3
  videos_per_shard: 6
planner:
  n_layer: 2
  n_embd: 64
  epochs: 3
  batch_size: 32
ocr:
  epochs: 40
  batch_size: 32
text_encoder:
  glyph_clip:
    steps: 40
    batch_size: 48
    eval_images: 156
