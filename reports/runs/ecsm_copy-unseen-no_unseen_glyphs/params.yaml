# The default profile: `dvc repro` end to end on a 2-core laptop. Written by
# seepp.core.params.params_yaml() from the dataclasses there (their docs are these comments);
# profiles/*.yaml override these keys through `dvc exp run -S`.
seed: 0  # the pipeline's seed: every stage's randomness derives from it
train_seed:       # the planner's and the video model's training draw (initial weights, batch order, augmentation); null: the seed. The data, held-out videos and evaluation keep the seed (`seepp ablate --train-seeds 1,2`)
split: unseen  # random | unseen: which split the training and evaluation stages use
model: ecsm_copy  # ecsm_copy | ecsm | ecsm_noplan | csm | svg_lp: the video model trained

data:  # the dataset
  n_videos: 5154  # videos rendered (the paper's 5154)
  n_words: 3368  # distinct 4-letter words among them (the paper's 3368)
  word_list: english-words:web2    # english-words:NAME, or a text file, one 4-letter word a line
  colors:                                             # the letters' colors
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
  random_test_fraction: 0.0904  # the random split's test share (the paper's 466 of 5154 videos)
  random_test_word_fraction: 0.1312  # words with a video on the random split's test side (the paper's 442 of 3368)
  random_test_only_fraction: 0.0564  # words with every video on the random split's test side (the paper's 190 of 3368)
  unseen_word_fraction: 0.1131  # words holding an unseen letter (the paper's 381 of 3368)
  unseen_video_fraction: 0.0968  # videos spelling such a word: the unseen split's test side (the paper's 499 of 5154)

render:  # the renderer
  image_size: 128  # stored frame size in pixels; the models downsample to 64
  dense: false  # store every frame along the arm's path (video.mode=dense needs them), not only the 5 keyframes, which need no path
  frames_per_action: 6  # dense frames per action, the last being its keyframe (render.dense only)
  videos_per_shard: 25  # videos per Parquet shard of data/raw

planner:  # the GPT-2 planner
  base_model:       # a model to fine-tune (gpt2-medium, or a folder); null: GPT-2 from scratch
  scene_aware: true  # the prompt lists the scene's 6 objects, so plans name colors that exist
  augment_orders: false  # train on every policy-valid order of each training scene
  recolorings: 4  # extra copies of each scene and plan with the color names permuted
  n_layer: 3  # GPT-2 layers
  n_embd: 96  # GPT-2 width
  n_head: 4  # GPT-2 attention heads
  epochs: 6  # passes over the corpus
  batch_size: 32  # plans per step
  learning_rate: 0.003  # AdamW's peak learning rate (warm-up, then cosine)

ocr:  # the OCR, the loop's reader (trained on the random split's training frames that are on no test side, and sides.reader)
  locator_width: 48  # channels of the net that finds the slots and the letters
  glyph_width: 24  # channels of the net that reads one letter (x2, x4 deeper)
  hidden: 128  # the glyph reader's hidden width
  epochs: 8  # passes over the training frames
  batch_size: 64  # frames per step
  locator_frames: 16  # of each step's frames, those the locator trains on (its losses level off early; the glyph reader's, on every frame's crops, keep falling)
  learning_rate: 0.002  # Adam's peak learning rate
  blur_max: 1.5  # training blurs half the frames with a Gaussian of sigma up to this (pixels)
  noise_max: 0.03  # and adds noise of std up to this (images in 0..1)
  copy_share: 0.75  # of a training keyframe's placed letters, those drawn as a pixel-moving video model draws them (seepp.ocr.paste)
  copy_soften_max: 0.8  # the most such a copy is blurred, with its mask (pixels)
  copy_jitter_px: 1.5  # the most a copy lands off its slot's centre (pixels)
  eval_blur_sigmas:                  # the blur sigmas the test keyframes are read at

  - 0.5
  - 1.0
  - 1.5
sides:  # fresh scenes beside the dataset: validation sides, the judge's and the OCR's own
  validation_videos: 100  # each split's validation side: fresh scenes of its test side's words, where every choice is made (the test side is read only to report)
  judge_videos: 2000  # the judge's training scenes: words outside the dataset, any letter among the distractors
  reader_videos: 450  # scenes of words outside the dataset holding an unseen letter: where the OCR learns them, as it trains on no test scene of either split

judge:  # the independent judge: a reader trained on sides.judge's rendered frames alone (no copies, no model's output), the epoch read best on the validation sides kept
  locator_width: 48  # channels of the net that finds the slots and the letters
  glyph_width: 24  # channels of the net that reads one letter (x2, x4 deeper)
  hidden: 128  # the glyph reader's hidden width
  epochs: 8  # passes over the training frames
  batch_size: 64  # frames per step
  locator_frames: 16  # of each step's frames, those the locator trains on (its losses level off early; the glyph reader's, on every frame's crops, keep falling)
  learning_rate: 0.002  # Adam's peak learning rate
  blur_max: 1.5  # training blurs half the frames with a Gaussian of sigma up to this (pixels)
  noise_max: 0.03  # and adds noise of std up to this (images in 0..1)

text_encoder:  # the frozen text encoder
  name: clip  # clip | minilm | onehot: the frozen encoder ECSM embeds instructions with
  model: seepp-glyph-clip  # an open_clip model (clip only)
  pretrained:       # an open_clip tag or a checkpoint path; null: pretrain the glyph CLIP here
  glyph_clip:  # See-PP's own small CLIP, pretrained on rendered glyphs
    steps: 1500  # contrastive training steps
    batch_size: 128  # glyph/caption pairs per step
    learning_rate: 0.001  # AdamW's peak learning rate
    pool_size: 16384  # glyphs kept rendered; each step draws its batch from them
    refresh: 32  # glyphs of the pool rendered anew each step
    eval_images: 1560  # held-out glyph renders (each pose) for the zero-shot measure

video:  # the video model
  mode: keyframe  # keyframe (5 frames a video) | dense (every frame)
  g_dim: 64  # the encoder's output (SVG-LP: 128)
  z_dim: 10  # the latent's size
  rnn_size: 128  # LSTM width (SVG-LP: 256)
  predictor_layers: 2  # the frame predictor's LSTM layers
  prior_layers: 1  # layers of the Gaussian-LSTM prior and posterior
  nf: 32  # the encoder's first width (SVG-LP: 64); ecsm_copy's is video.copy.width
  n_slots: 32  # ECSM's concept slots (CSM has one per concept of its dictionary)
  slot_dim: 8  # each slot's key size
  concept_dim: 32  # each constituent's composed concept vector c^j
  beta: 0.0001  # the KL term's weight
  learning_rate: 0.002  # Adam's learning rate
  beta1: 0.9  # Adam's beta1
  batch_size: 16  # the global batch, over all processes
  epochs: 7  # passes over the training videos (ecsm_copy: video.copy.epochs)
  checkpoint_every: 200  # steps between resumable checkpoints
  held_out: 16  # training-split videos kept out of training: their loss and errors, logged each epoch, show overfitting
  copy:  # ecsm_copy only (seepp/video/copy_model.py)
    width: 16  # the letter finder's channels at 64 px (x2 at 32 px, x4 below), and the fill decoder's: ecsm_copy's network width, in place of video.nf
    epochs: 2  # ecsm_copy's epochs, in place of video.epochs (its step costs more; it needs fewer)
    pasted_letters: 2  # font-rendered letters pasted on the table of each training video: the prior
    locate_weight: 0.1  # the finders' losses (where each letter, slot, relation is) beside the pixels'
    hidden_letters:     # letters the glyph prior and the angle templates never show (strict zero-shot: the unseen split's F, J, Q, X)
    - F
    - J
    - Q
    - X
    prior_fonts: all  # the glyph prior's fonts: all (the glyph CLIP's, the scene's among them) | other (none of the scene's typeface; the templates in another font)

evaluate:  # the video model on its split's test videos
  samples: 2  # z samples per test video (image metrics: mean over them and best of them)
  showcase: 3  # test videos of each split every run imagines, for the report's figures and gallery

spell:  # see, plan, predict, act on the split's test scenes
  k: 8  # plans per test scene: the greedy free plan, then k - 1 sampled (each imagined once)
  checks:         # the K at which the imagination and symbolic checks are scored: each the first K of the k plans
  - 4
  - 8
