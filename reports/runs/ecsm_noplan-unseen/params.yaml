# The default profile: `dvc repro` end to end on a 2-core laptop.
# Other profiles (profiles/*.yaml) override these keys through `dvc exp run -S`.
seed: 0
split: unseen  # random | unseen: which split the training stages use
model: ecsm_noplan # ecsm_copy | ecsm | ecsm_noplan | csm | svg_lp: the video model the train stage trains

data:
  n_videos: 5154  # the paper's dataset: 5154 videos over 3368 words
  n_words: 3368
  word_list: english-words:web2  # or a text file, one 4-letter word a line
  colors:
  - red
  - green
  - blue
  - yellow
  - purple
  - orange
  unseen_letters:               # never in a training scene of the unseen split
  - F
  - J
  - Q
  - X
  random_test_fraction: 0.0904  # the paper's 466 of 5154 test videos
  random_test_word_fraction: 0.1312  # spelling 442 of the 3368 words
  random_test_only_fraction: 0.0564  # 190 of which have no training video
  unseen_word_fraction: 0.1131  # the paper's 381 of 3368 words hold an unseen letter
  unseen_video_fraction: 0.0968  # spelled by 499 of the 5154 videos: the unseen split's test side

render:
  image_size: 128  # stored size; the models downsample to 64
  dense: false  # keyframes only (no arm path: ~8 videos/s a core); true for video.mode=dense
  frames_per_action: 6  # with dense: frames per action, the last being its keyframe
  videos_per_shard: 25

planner:
  base_model:       # a model to fine-tune (gpt2-medium, or a folder); null: GPT-2 from scratch, offline
  scene_aware: true  # the prompt lists the scene's 6 objects, so plans name colors that exist
  augment_orders: false  # each training scene in its own order (true: in every policy-valid order, x8 the corpus)
  recolorings: 4  # extra copies of each scene and plan with the color names permuted
  n_layer: 3
  n_embd: 96
  n_head: 4
  epochs: 6  # 4398 steps of 32 over 4688 scenes x 5 colorings (16 epochs: 2.7x the time for 0.7 points of free task success)
  batch_size: 32
  learning_rate: 0.003

ocr:  # trained on the random split's training frames whatever `split` says; scored on its test keyframes
  locator_width: 48  # channels of the net that finds the slots and the letters
  glyph_width: 24  # channels of the net that reads one letter (x2, x4 deeper)
  hidden: 128
  epochs: 8  # over 23440 training frames
  batch_size: 64
  locator_frames: 16  # of each step's frames, those the locator trains on (its losses level off within 3 epochs)
  learning_rate: 0.002
  blur_max: 1.5  # training blurs half the frames with a Gaussian of sigma up to this (pixels)
  noise_max: 0.03  # and adds noise of std up to this (images in 0..1)
  copy_share: 0.75  # of a training keyframe's placed letters, those drawn as ecsm_copy draws them (seepp/ocr/paste.py)
  copy_soften_max: 0.8  # the most such a copy is blurred (pixels)
  copy_jitter_px: 1.5  # the most it lands off its slot's centre (pixels)
  eval_blur_sigmas:
  - 0.5
  - 1.0
  - 1.5

text_encoder:  # the frozen text encoder ECSM embeds instructions with
  name: clip  # clip | minilm | onehot
  model: seepp-glyph-clip  # an open_clip model (clip only)
  pretrained:       # an open_clip tag (needs the model hub) or a checkpoint path; null: pretrain the glyph CLIP here
  glyph_clip:  # See-PP's own small CLIP, pretrained on rendered glyph/caption pairs
    steps: 1500  # the loss still falls at 2500, but the whole run must fit in the hour
    batch_size: 128
    learning_rate: 0.001
    pool_size: 16384  # glyphs kept rendered; batches are drawn from them
    refresh: 32  # glyphs of the pool rendered anew each step
    eval_images: 1560  # held-out glyph renders (each pose) for the zero-shot measure

video:  # the video model (SVG-LP's backbone; the paper profile has SVG-LP's published sizes)
  mode: keyframe  # keyframe (5 frames a video) | dense (every frame)
  g_dim: 64  # the encoder's output (SVG-LP: 128)
  z_dim: 10
  rnn_size: 128  # LSTM width (SVG-LP: 256)
  predictor_layers: 2
  prior_layers: 1  # of the Gaussian-LSTM prior and posterior
  nf: 32  # the encoder's first width (SVG-LP: 64)
  n_slots: 32  # ECSM's concept slots (CSM has one per concept of its dictionary)
  slot_dim: 8
  concept_dim: 32  # each constituent's composed concept vector c^j
  beta: 0.0001
  learning_rate: 0.002
  beta1: 0.9
  batch_size: 16
  epochs: 7  # about the steps 60 epochs took on the 546 videos of the small dataset
  checkpoint_every: 200  # steps
  held_out: 16  # training-split videos kept out of training; their loss, logged each epoch, shows overfitting
  copy:  # ecsm_copy only (seepp/video/copy_model.py)
    width: 16  # the letter finder's channels at 64 px (x2 at 32 px, x4 below), and the fill decoder's
    epochs: 2  # in place of video.epochs (584 steps of 16)
    pasted_letters: 2  # font-rendered letters pasted on the table of each training video: the shape prior
    locate_weight: 0.1  # the finders' losses (where each letter, slot, relation is) beside the pixel loss

evaluate:  # the video model on its split's test videos
  samples: 2  # z samples per test video (image metrics: mean over them and best of them; 4 moved them by 0.01 at 1.3x the time)
  showcase: 3  # test videos of each split that every run imagines, for the report's figures and gallery

spell:  # see, plan, predict, act on the split's test scenes
  k: 8  # plans per test scene: the greedy free plan, then k - 1 sampled (each imagined once)
  checks:         # the K at which the imagination and symbolic checks are scored: each the first K of the k plans
  - 4
  - 8
