# The default profile: `dvc repro` end to end on a 2-core laptop.
# Other profiles (profiles/*.yaml) override these keys through `dvc exp run -S`.
seed: 0
split: random  # random | unseen: which split the training stages use

data:
  n_videos: 600
  n_words: 500
  word_list: english-words:web2  # or a text file, one 4-letter word a line
  colors: [red, green, blue, yellow, purple, orange]
  unseen_letters: [F, J, Q, X]  # never in a training scene of the unseen split
  random_test_fraction: 0.0904  # the paper's 466 of 5154 test videos
  unseen_word_fraction: 0.1131  # the paper's 381 of 3368 words hold an unseen letter

render:
  image_size: 128  # stored size; the models downsample to 64
  frames_per_action: 6  # dense frames per action, the last being its keyframe
  videos_per_shard: 25

planner:
  base_model: null  # a model to fine-tune (gpt2-medium, or a folder); null: GPT-2 from scratch, offline
  scene_aware: true  # the prompt lists the scene's 6 objects, so plans name colors that exist
  inventory: truth  # where the evaluation's scene inventory comes from: truth | ocr
  augment_orders: true  # train on every policy-valid order of each training scene, not only its own
  recolorings: 4  # extra copies of each scene and plan with the color names permuted
  n_layer: 3
  n_embd: 96
  n_head: 4
  epochs: 12
  batch_size: 32
  learning_rate: 0.003
