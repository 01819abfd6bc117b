# The robustness suite's options (robustness/dvc.yaml; `seepp robust` overrides them). Written by
# seepp.experiments.robustness_suite.options_text() from RobustnessOptions.
scenes: 80  # fresh scenes per condition (the control and each axis at each strength); 200 tell a 10 % drop, in about 65 minutes on 2 cores
axes: [font, camera, light, colors, board_pose, letter_size, repeats, rare_letters, clutter]  # the axes to run
k: 8  # plans per scene, as spell.k
check: 8  # the K the loop's checks are scored at (at most k)
lost_pictures: 4  # lost scenes pictured per condition (reports/robustness/)
seeds: suite  # suite: the committed suite's scenes; tuning: the same conditions on seeds of their own, where a fix is chosen (never on the suite's)
