# The whole pipeline in minutes, for CI: `seepp repro --profile ci`.
data:
  n_videos: 24
  n_words: 20
render:
  dense: true  # CI keeps the arm's path and the dense models tested
  image_size: 64
  frames_per_action: 3
  videos_per_shard: 6
planner:
  augment_orders: true  # 22 scenes: every order is cheap, and the 3 epochs need it to write the grammar
  n_layer: 2
  n_embd: 64
  epochs: 3
  batch_size: 32
ocr:
  epochs: 40
  batch_size: 32
  locator_frames: 32  # all of them: 40 short epochs, the locator needs every frame
sides:
  validation_videos: 4
  judge_videos: 24
  reader_videos: 4
judge:  # the OCR's ci budget
  epochs: 40
  batch_size: 32
  locator_frames: 32
text_encoder:
  glyph_clip:
    steps: 40
    batch_size: 48
    pool_size: 256
    refresh: 16
    eval_images: 156
video:
  g_dim: 32
  rnn_size: 32
  nf: 8
  n_slots: 8
  slot_dim: 4
  concept_dim: 8
  batch_size: 8
  epochs: 4
  checkpoint_every: 5
  held_out: 4
  copy:
    width: 8
    epochs: 6
evaluate:
  samples: 2
  showcase: 1
