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
  augment_orders: true  # train on every policy-valid order of each training scene, not only its own
  recolorings: 4  # extra copies of each scene and plan with the color names permuted
  n_layer: 3
  n_embd: 96
  n_head: 4
  epochs: 12
  batch_size: 32
  learning_rate: 0.003

ocr:  # trained on the random split's training frames whatever `split` says; scored on its test keyframes
  locator_width: 48  # channels of the net that finds the slots and the letters
  glyph_width: 24  # channels of the net that reads one letter (x2, x4 deeper)
  hidden: 128
  epochs: 10
  batch_size: 64
  learning_rate: 0.002
  blur_max: 1.5  # training blurs half the frames with a Gaussian of sigma up to this (pixels)
  noise_max: 0.03  # and adds noise of std up to this (images in 0..1)
  eval_blur_sigmas: [0.5, 1.0, 1.5]

text_encoder:  # the frozen text encoder ECSM embeds instructions with
  name: clip  # clip | minilm | onehot
  model: seepp-glyph-clip  # an open_clip model (clip only)
  pretrained: null  # an open_clip tag (needs the model hub) or a checkpoint path; null: pretrain the glyph CLIP here
  glyph_clip:  # See-PP's own small CLIP, pretrained on rendered glyph/caption pairs
    steps: 1500
    batch_size: 128
    learning_rate: 0.002
    eval_images: 1560  # held-out glyph renders for the zero-shot measure
