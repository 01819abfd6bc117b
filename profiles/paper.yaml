# The paper's scale (5154 videos over 3368 words), for a machine with many cores:
# `seepp repro --profile paper`.
data:
  n_videos: 5154
  n_words: 3368
render:
  image_size: 128
  frames_per_action: 8
  videos_per_shard: 50
