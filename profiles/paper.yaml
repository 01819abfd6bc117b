# The paper's scale (5154 videos over 3368 words), for a machine with many cores:
# `seepp repro --profile paper`.
data:
  n_videos: 5154
  n_words: 3368
render:
  dense: true  # the paper's videos: every frame of the arm's path
  image_size: 128
  frames_per_action: 8
  videos_per_shard: 50
planner:
  base_model: gpt2-medium  # fine-tuned as in the paper; needs the weights (hub access or a local folder)
  scene_aware: false  # the paper's planner is blind
  epochs: 5
  batch_size: 16
  learning_rate: 0.0001
ocr:
  locator_width: 64
  glyph_width: 32
  epochs: 20
  batch_size: 128
  locator_frames: 128  # all of them: on a GPU the locator's half of the step costs little
text_encoder:
  glyph_clip:
    steps: 20000
    batch_size: 512
    pool_size: 131072
    refresh: 256
video:
  g_dim: 128
  rnn_size: 256
  nf: 64
  n_slots: 64
  concept_dim: 64
  batch_size: 100
  epochs: 300
  checkpoint_every: 500
  copy:
    width: 32
    epochs: 60
evaluate:
  samples: 4  # the laptop default is 2: on a GPU the extra samples cost little
