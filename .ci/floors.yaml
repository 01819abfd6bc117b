# CI's rules, read by `seepp check` (seepp/experiments/gate.py): each broken one fails CI.
# What the runs scored: .ci/baseline.json (the ci profile) and the committed metrics/ (default profile).
exact:  # equal to the baseline's: rendering is deterministic, so a changed dataset needs a new baseline
  metrics/data.json: [content_hash, videos, frames, keyframes, words]
ci:  # learning floors for the run CI has just made (ci profile: 24 videos, seconds of training)
  metrics/planner.json:
    constrained.test_words.task_success: 100  # grammar-constrained decoding always spells the word
    free.unparsed_plans: {max: 0}  # the language model alone has learned to write the grammar's templates
  metrics/ocr.json:
    clean.board.occupied_slots.both: 40  # letters on the board read right (ci scored 65; chance is 1 in 156)
    clean.board.empty_slots_read_empty: 80  # and empty slots read empty (ci scored 100)
  metrics/text_encoder.json:
    pretraining.final_loss: {below: pretraining.first_loss, by: 0.1}  # the glyph CLIP learns (ci: 4.63 -> 3.70)
  metrics/train.json:  # the video model on its 4 held-out training-split videos (ci: 12 steps, it finds no letter yet)
    held_out.mse: {below: held_out.copy_previous_mse, by: 0.5}  # each keyframe from the true previous one (ci: 69 % below)
    held_out.rollout_mse: {below: held_out.copy_initial_mse}  # imagined from the first frame, no worse than copying
    # it (ci: 0.2 % below; 1.8 % before the letters were read from 12 views and cut at their color: a model that finds
    # no letter copies at chance, so the margin is noise; a broken rollout lies far above)
  # Its letters (0 % at ci's scale) have their floors on the committed default-profile run below; its image
  # metrics are held to the baseline by the tolerances.
tolerance:  # how far the run may move from the baseline (the same code on another machine: float noise)
  metrics/planner.json:
    free.test_words.action_success: {drop: 12.5}  # one step of the 2 test words' 8
  metrics/ocr.json:
    clean.board.occupied_slots.both: {drop: 15}
    clean.inventory.f1: {drop: 15}
  metrics/text_encoder.json:
    pretraining.final_loss: {rise: 0.3}
  metrics/train.json:
    final_mse: {rise: 0.001}
  metrics/video.json:
    image_vs_truth.mean_over_samples.ssim: {drop: 0.05}
    image_vs_truth.mean_over_samples.psnr: {drop: 2}
committed:  # the default profile's results as committed (HEAD); the gate also checks dvc.lock against the tree
  metrics/planner.json:
    constrained.test_words.task_success: 100
    free.test_words.task_success: 99  # issue 19's 99: 100.0 at 6 epochs with the texts the dataset lacks (99.32
    # without them; 95.25 naming letters, when 90 was the floor); the paper's blind GPT-2-medium scored 86.99
    free.novel_test_words.task_success: 97  # issue 19's 97 on the 190 test words never seen in training: 100.0 (98.95)
    free.simulator_spelled: 97  # 100.0: the free plans spelled in pybullet, colors copied from the scene (97.85
    # before the texts the dataset lacks); issue 19's 95
    free.videos_by_letters.repeated.valid_plans: 95  # 100.0 of the 93 test videos whose word repeats a letter (95.70)
  metrics/ocr.json:
    clean.board.occupied_slots.both: 95  # the letters on the board (empty slots, half of all, left out)
    clean.inventory.exact_match: 97  # 99.06 with its world shifted in training (99.44 before), filled up to six
    # letters, on no test scene of either split (99.53 when it trained on the unseen split's; 98.37 before; 94.59
    # with 4 px heat cells, 5 epochs): what the loop starts from
  metrics/judge.json:  # the independent judge on the validation sides' true keyframes, before it reads any imagined frame
    validation.random.occupied_slots.both: 99  # 100.0 of 1000 board letters
    validation.unseen.occupied_slots.both: 99  # 99.7 of 1000, F J Q X learned from its own fresh scenes
  metrics/video.json:  # the default model, ecsm_copy, on the random split
    ocr_vs_plan.final_board.by_judge.both: 96  # the headline: 97.05 of 3728 slots by the judge (its ceiling on the
    # true final keyframes 99.95; the OCR, the loop's copy-trained reader, 99.2); issue 43's target is 98
    readers.ground_truth_final.by_judge.both: 99  # the judge's ceiling: 100.0 of 1864 true final-board slots
    final_frame_letter.accuracy: 90  # ecsm_copy by the OCR: 99.25 over 3728 slots; chance 1 in 26
    ocr_vs_plan.per_keyframe.3.both: 60  # the final imagined keyframe, letter & color against the plan (issue 14's bar)
    image_vs_truth.mean_over_samples.ssim: 0.862  # copying the initial frame as every keyframe scores 0.861 (ecsm_copy 0.956)
  metrics/train.json:  # its 16 held-out training-split videos, imagined from their first frame
    held_out.rollout_mse: {below: held_out.copy_initial_mse, by: 0.5}  # 0.000842 against copying's 0.006399
  metrics/spell.json:  # the see-plan-predict-act loop on the random split's 466 test scenes, from pixels
    success.imagined_k8.success: 95  # 98.28: the imagination check at K = 8, issue 20's 95 (97.42 before the OCR's
    # world shift, 96.57 before the planner's fix; the floor was 87 until the check passed 95)
    success.free_plan.success: {at_most: success.imagined_k8.success, margin: 2}  # non-inferiority: imagining
    # may not cost more than 2 points (9 of 466 scenes) against the greedy free plan. No gain is asked: the paired
    # test finds none (metrics/spell.json paired: 0 rescued / 2 lost, p = 0.5; 98.71 against 98.28)
    seen.exact: 97  # 98.07: test scenes whose initial frame's OCR inventory is the scene's six objects exactly
