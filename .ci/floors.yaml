# The key metrics and their floors: `seepp check` fails CI when one is below (or missing).
# What the runs scored: .ci/baseline.json (the ci profile) and the committed metrics/ (default profile).
ci:  # the run CI has just made, on the ci profile (24 videos, seconds of training)
  metrics/planner.json:
    constrained.test_words.task_success: 100  # grammar-constrained decoding always spells the word
  metrics/ocr.json:
    clean.board.all_slots.both: 70  # the OCR on ground-truth test keyframes (ci scored 82.5)
  # The video model's numbers: at ci's scale (12 training steps) it finds no letter (0%), so its floors are
  # on the committed default-profile run below; the diff still shows the ci numbers.
committed:  # the default profile's results as committed (HEAD), which dvc.lock vouches for
  metrics/planner.json:
    constrained.test_words.task_success: 100
    free.test_words.task_success: 86.99  # the paper's blind GPT-2-medium planner
  metrics/ocr.json:
    clean.board.all_slots.both: 95
  metrics/video.json:  # the default model, ecsm_copy, on the random split
    final_frame_letter.accuracy: 3.85  # 1 in 26: the imagined boards must beat reading letters at random
    ocr_vs_plan.per_keyframe.3.both: 60  # the final imagined keyframe, letter & color against the plan (issue 14's bar)
    image_vs_truth.mean_over_samples.ssim: 0.862  # copying the initial frame as every keyframe scores 0.862
