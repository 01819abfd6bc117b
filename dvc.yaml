stages:
  params:  # first: the whole params.yaml checked before any stage empties its outputs (stages/params.py)
    cmd: python -m stages.params
    deps:
      - stages/params.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/options.py
      - seepp/core/params.py
      - seepp/core/paths.py
      - seepp/core/registry.py
      - seepp/core/workers.py
    params:
      - params.yaml:
    outs:
      - data/params.checked:  # the same bytes for every valid params.yaml: a valid change re-runs only what it touches
          cache: false
          persist: true  # never emptied before the check: a refused run touches nothing
  render:
    cmd: python -m stages.render
    deps:
      - stages/render.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/palette.py
      - seepp/core/paths.py
      - seepp/core/policy.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/frames.py
      - seepp/data/render.py
      - seepp/data/schemas.py
      - seepp/data/words.py
      - seepp/sim/__init__.py
      - seepp/sim/episode.py
      - seepp/sim/geometry.py
      - seepp/sim/glyphs.py
      - seepp/sim/scene.py
      - seepp/sim/world.py
      - data/params.checked
    params:
      - seed
      - data
      - render
    outs:
      - data/raw
  sides:  # fresh validation, judge and reader scenes, each from its own seeds (seepp/data/sides.py)
    cmd: python -m stages.sides
    deps:
      - stages/sides.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/palette.py
      - seepp/core/paths.py
      - seepp/core/policy.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/frames.py
      - seepp/data/keyframes.py
      - seepp/data/manifest.py
      - seepp/data/render.py
      - seepp/data/schemas.py
      - seepp/data/side_render.py
      - seepp/data/sides.py
      - seepp/data/words.py
      - seepp/sim/__init__.py
      - seepp/sim/camera.py
      - seepp/sim/episode.py
      - seepp/sim/geometry.py
      - seepp/sim/glyphs.py
      - seepp/sim/scene.py
      - seepp/sim/world.py
      - data/params.checked
    params:
      - seed
      - data
      - render
      - sides
    outs:
      - data/sides
  manifest:
    cmd: python -m stages.manifest
    deps:
      - stages/manifest.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/paths.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - data/params.checked
      - data/raw
      - data/sides  # their sizes, listed in metrics/data.json
    params:
      - seed
      - data
    outs:
      - metrics/data.about.json:  # the words beside the numbers (seepp.core.files.write_metrics)
          cache: false
      - data/manifests
      - metrics/data.json:
          cache: false
  planner_train:
    cmd: python -m stages.planner_train
    deps:
      - stages/planner_train.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/paths.py
      - seepp/core/policy.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/data/splits.py
      - seepp/nn/__init__.py
      - seepp/nn/training.py
      - seepp/planner/__init__.py
      - seepp/planner/corpus.py
      - seepp/planner/decoding.py
      - seepp/planner/gpt2.py
      - seepp/planner/letters.py
      - seepp/planner/train.py
      - data/params.checked
      - data/manifests/videos.parquet  # words, scenes and plans: no frame, so a re-render leaves it alone
    params:
      - seed
      - train_seed
      - split
      - planner
    outs:
      - metrics/planner_train.about.json:
          cache: false
      - models/planner
      - metrics/planner_train.json:
          cache: false
      - metrics/curves/planner_train.json:  # per step, for dvc plots
          cache: false
  planner_eval:
    cmd: python -m stages.planner_eval
    deps:
      - stages/planner_eval.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/palette.py
      - seepp/core/paths.py
      - seepp/core/plans.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/data/splits.py
      - seepp/evaluation/__init__.py
      - seepp/evaluation/planner.py
      - seepp/nn/__init__.py
      - seepp/nn/training.py
      - seepp/planner/__init__.py
      - seepp/planner/decoding.py
      - seepp/planner/gpt2.py
      - seepp/planner/letters.py
      - seepp/sim/__init__.py
      - seepp/sim/episode.py
      - seepp/sim/execute.py
      - seepp/sim/geometry.py
      - seepp/sim/glyphs.py
      - seepp/sim/scene.py
      - seepp/sim/world.py
      - data/params.checked
      - data/manifests/videos.parquet
      - models/planner
    params:
      - seed
      - split
      - planner
    outs:
      - metrics/planner.about.json:
          cache: false
      - metrics/planner.json:
          cache: false
  ocr:
    cmd: python -m stages.ocr
    deps:
      - stages/ocr.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/paths.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/frames.py
      - seepp/data/keyframes.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/data/sides.py
      - seepp/data/splits.py
      - seepp/nn/__init__.py
      - seepp/nn/crops.py
      - seepp/nn/letter_pixels.py
      - seepp/nn/training.py
      - seepp/ocr/__init__.py
      - seepp/ocr/augment.py
      - seepp/ocr/evaluate.py
      - seepp/ocr/model.py
      - seepp/ocr/paste.py
      - seepp/ocr/train.py
      - seepp/ocr/world_shift.py
      - seepp/sim/__init__.py
      - seepp/sim/camera.py
      - seepp/sim/geometry.py
      - seepp/sim/glyphs.py
      - seepp/sim/scene.py
      - data/params.checked
      - data/manifests
      - data/sides
    params:
      - seed
      - ocr
    outs:
      - metrics/ocr.about.json:
          cache: false
      - models/ocr
      - metrics/ocr_blur.json:
          cache: false
      - metrics/ocr.json:
          cache: false
      - metrics/curves/ocr.json:  # per step, for dvc plots
          cache: false
  judge:  # the independent judge (stages/judge.py)
    cmd: python -m stages.judge
    deps:
      - stages/judge.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/paths.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/frames.py
      - seepp/data/keyframes.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/data/sides.py
      - seepp/nn/__init__.py
      - seepp/nn/crops.py
      - seepp/nn/training.py
      - seepp/ocr/__init__.py
      - seepp/ocr/augment.py
      - seepp/ocr/evaluate.py
      - seepp/ocr/model.py
      - seepp/ocr/train.py
      - seepp/sim/__init__.py
      - seepp/sim/camera.py
      - seepp/sim/geometry.py
      - seepp/sim/glyphs.py
      - seepp/sim/scene.py
      - data/params.checked
      - data/sides
    params:
      - seed
      - judge
    outs:
      - metrics/judge.about.json:
          cache: false
      - models/judge
      - metrics/judge.json:
          cache: false
      - metrics/curves/judge.json:  # per step, for dvc plots
          cache: false
  text_encoder:
    cmd: python -m stages.text_encoder
    deps:
      - stages/text_encoder.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/palette.py
      - seepp/core/paths.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/frames.py
      - seepp/data/keyframes.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/data/splits.py
      - seepp/nn/__init__.py
      - seepp/nn/crops.py
      - seepp/nn/training.py
      - seepp/sim/__init__.py
      - seepp/sim/camera.py
      - seepp/sim/geometry.py
      - seepp/text/__init__.py
      - seepp/text/encoders.py
      - seepp/text/glyph_clip.py
      - data/params.checked
      - data/manifests
    params:
      - seed
      - text_encoder
    outs:
      - metrics/text_encoder.about.json:
          cache: false
      - models/text_encoder
      - metrics/text_encoder.json:
          cache: false
      - metrics/curves/text_encoder.json:  # per step, for dvc plots
          cache: false

  train:
    cmd: python -m stages.train
    deps:
      - stages/train.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/palette.py
      - seepp/core/params.py
      - seepp/core/paths.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/frames.py
      - seepp/data/keyframes.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/data/splits.py
      - seepp/data/viz.py
      - seepp/nn/__init__.py
      - seepp/nn/crops.py
      - seepp/nn/letter_pixels.py
      - seepp/nn/training.py
      - seepp/sim/__init__.py
      - seepp/sim/camera.py
      - seepp/sim/geometry.py
      - seepp/text/__init__.py
      - seepp/text/encoders.py
      - seepp/text/glyph_clip.py
      - seepp/video/__init__.py
      - seepp/video/backbone.py
      - seepp/video/concepts.py
      - seepp/video/conditioning.py
      - seepp/video/copy_model.py
      - seepp/video/copy_parts.py
      - seepp/video/data.py
      - seepp/video/glyph_prior.py
      - seepp/video/held_out.py
      - seepp/video/imagine.py
      - seepp/video/inputs.py
      - seepp/video/lstm.py
      - seepp/video/model.py
      - seepp/video/resume.py
      - seepp/video/scene_state.py
      - seepp/video/train.py
      - data/params.checked
      - data/manifests
      - models/text_encoder
    params:
      - seed
      - train_seed
      - split
      - model
      - video
    outs:
      - metrics/train.about.json:
          cache: false
      - models/video
      - metrics/train_loss.json:
          cache: false
      - metrics/train.json:
          cache: false
      - metrics/curves/train.json:  # per step, for dvc plots
          cache: false

  evaluate:
    cmd: python -m stages.evaluate
    deps:
      - stages/evaluate.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/palette.py
      - seepp/core/paths.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/frames.py
      - seepp/data/keyframes.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/data/splits.py
      - seepp/data/viz.py
      - seepp/evaluation/__init__.py
      - seepp/evaluation/failures.py
      - seepp/evaluation/image_metrics.py
      - seepp/evaluation/plan_scores.py
      - seepp/evaluation/records.py
      - seepp/evaluation/showcase.py
      - seepp/evaluation/tally.py
      - seepp/evaluation/video.py
      - seepp/nn/__init__.py
      - seepp/nn/crops.py
      - seepp/nn/letter_pixels.py
      - seepp/nn/training.py
      - seepp/ocr/__init__.py
      - seepp/ocr/model.py
      - seepp/planner/__init__.py
      - seepp/planner/decoding.py
      - seepp/planner/gpt2.py
      - seepp/planner/letters.py
      - seepp/sim/__init__.py
      - seepp/sim/camera.py
      - seepp/sim/geometry.py
      - seepp/sim/glyphs.py
      - seepp/sim/scene.py
      - seepp/text/__init__.py
      - seepp/text/encoders.py
      - seepp/text/glyph_clip.py
      - seepp/video/__init__.py
      - seepp/video/backbone.py
      - seepp/video/concepts.py
      - seepp/video/conditioning.py
      - seepp/video/copy_model.py
      - seepp/video/copy_parts.py
      - seepp/video/data.py
      - seepp/video/glyph_prior.py
      - seepp/video/imagine.py
      - seepp/video/lstm.py
      - seepp/video/model.py
      - seepp/video/scene_state.py
      - data/params.checked
      - data/manifests
      - models/video
      - models/ocr
      - models/judge
      - models/planner
      - models/text_encoder
    params:
      - seed
      - split
      - model
      - evaluate
    outs:
      - metrics/video.about.json:
          cache: false
      - metrics/video_per_video.json:
          cache: false
      - metrics/video_keyframes.json:
          cache: false
      - reports/showcase:
          cache: false
      - reports/worst_boards:  # the failure page's imagined boards
          cache: false
      - metrics/video.json:
          cache: false

  spell:
    cmd: python -m stages.spell
    deps:
      - stages/spell.py
      - seepp/agent/__init__.py
      - seepp/agent/evaluate.py
      - seepp/agent/spell.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/palette.py
      - seepp/core/paths.py
      - seepp/core/plans.py
      - seepp/core/progress.py
      - seepp/core/registry.py
      - seepp/core/stats.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/frames.py
      - seepp/data/keyframes.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/data/splits.py
      - seepp/evaluation/__init__.py
      - seepp/evaluation/failures.py
      - seepp/nn/__init__.py
      - seepp/nn/crops.py
      - seepp/nn/letter_pixels.py
      - seepp/nn/training.py
      - seepp/ocr/__init__.py
      - seepp/ocr/model.py
      - seepp/planner/__init__.py
      - seepp/planner/decoding.py
      - seepp/planner/gpt2.py
      - seepp/planner/letters.py
      - seepp/sim/__init__.py
      - seepp/sim/camera.py
      - seepp/sim/episode.py
      - seepp/sim/execute.py
      - seepp/sim/geometry.py
      - seepp/sim/glyphs.py
      - seepp/sim/scene.py
      - seepp/sim/world.py
      - seepp/text/__init__.py
      - seepp/text/encoders.py
      - seepp/text/glyph_clip.py
      - seepp/video/__init__.py
      - seepp/video/backbone.py
      - seepp/video/concepts.py
      - seepp/video/conditioning.py
      - seepp/video/copy_model.py
      - seepp/video/copy_parts.py
      - seepp/video/data.py
      - seepp/video/glyph_prior.py
      - seepp/video/imagine.py
      - seepp/video/lstm.py
      - seepp/video/model.py
      - seepp/video/scene_state.py
      - data/params.checked
      - data/manifests
      - models/video
      - models/ocr
      - models/judge
      - models/planner
      - models/text_encoder
    params:
      - seed
      - split
      - model
      - spell
    outs:
      - metrics/spell.about.json:
          cache: false
      - metrics/spell.json:
          cache: false
      - reports/lost_scenes:  # the failure page's lost loop scenes
          cache: false

  report:
    cmd: python -m stages.report
    always_changed: true
    deps:
      - stages/report.py
      - seepp/core/__init__.py
      - seepp/core/errors.py
      - seepp/core/files.py
      - seepp/core/grammar.py
      - seepp/core/mlflow_models.py
      - seepp/core/mlflow_store.py
      - seepp/core/numbers.py
      - seepp/core/options.py
      - seepp/core/paths.py
      - seepp/core/registry.py
      - seepp/core/stats.py
      - seepp/core/tracking.py
      - seepp/core/workers.py
      - seepp/data/__init__.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/data/splits.py
      - seepp/data/viz.py
      - seepp/evaluation/__init__.py
      - seepp/evaluation/failures.py
      - seepp/evaluation/records.py
      - seepp/report/__init__.py
      - seepp/report/failure_figures.py
      - seepp/report/failures.py
      - seepp/report/figures.py
      - seepp/report/gallery.py
      - seepp/report/headline.py
      - seepp/report/loop_table.py
      - seepp/report/paired_table.py
      - seepp/report/report.py
      - seepp/report/runs.py
      - seepp/report/seeds_table.py
      - seepp/report/tables.py
      - data/params.checked
      - data/manifests  # which showcase videos each run trained on
      - metrics/video.json
      - metrics/planner.json
      - metrics/spell.json
      - reports/worst_boards
      - reports/lost_scenes
    outs:
      - metrics/tables.md:
          cache: false
      - reports/fig5_keyframe_accuracy.png:
          cache: false
      - reports/fig3_qualitative.png:
          cache: false
      - reports/fig4_seen_unseen.png:
          cache: false
      - reports/gallery.html:
          cache: false
      - reports/failures.html:
          cache: false
    metrics:  # the only metrics file: the headline, a run a line in `dvc metrics show` and `dvc exp show`
      - metrics/headline.json:
          cache: false

plots:  # `dvc plots show` (offline: .dvc/config's html_template holds vega); templates in .dvc/plots/
  - ocr_blur:
      title: OCR accuracy on test keyframes under Gaussian blur (sigma 0 = clean)
      template: lines  # one color per series, one dash per revision
      x: sigma
      x_label: Gaussian blur sigma (px)
      y_label: accuracy (%)
      y:
        metrics/ocr_blur.json: [letter, color, both, occupied_both, inventory_f1]
  - train_loss:
      title: Video model per epoch, training videos against held-out ones (pixel MSE)
      template: lines_integer_x
      x: epoch
      x_label: epoch
      y_label: MSE per pixel (frames in [0, 1])
      y:
        metrics/train_loss.json: [mse, held_out_mse, held_out_rollout_mse, held_out_copy_initial_mse]
  - planner_curve:
      title: Planner (GPT-2) per step, training loss against the held-out plans' loss
      template: lines_integer_x
      x: step
      x_label: step
      y_label: cross-entropy per token
      y:
        metrics/curves/planner_train.json: [loss, held_out_loss]
  - ocr_curve:
      title: OCR per step, its loss and each part's (where, heat, letter, color)
      template: lines_integer_x
      x: step
      x_label: step
      y_label: loss
      y:
        metrics/curves/ocr.json: [loss_total, loss_where, loss_heat, loss_letter, loss_color]
  - judge_curve:
      title: Judge per step, its loss and each part's (where, heat, letter, color)
      template: lines_integer_x
      x: step
      x_label: step
      y_label: loss
      y:
        metrics/curves/judge.json: [loss_total, loss_where, loss_heat, loss_letter, loss_color]
  - text_encoder_curve:
      title: Glyph CLIP per step, contrastive loss (empty when the stage trains no encoder)
      template: lines_integer_x
      x: step
      x_label: step
      y_label: loss
      y:
        metrics/curves/text_encoder.json: [loss]
  - video_curve:
      title: Video model per step, training loss, pixel MSE and KL; held-out MSE once an epoch
      template: lines_integer_x
      x: step
      x_label: step
      y_label: loss / MSE per pixel
      y:
        metrics/curves/train.json: [loss, mse, kl, held_out_mse, held_out_rollout_mse]
  - video_keyframes:
      title: OCR on imagined keyframes against the plan (the paper's Fig. 5)
      template: lines_integer_x
      x: keyframe
      x_label: keyframe (after action k)
      y_label: accuracy (%)
      y:
        metrics/video_keyframes.json: [letter, color, both]
  - reports/fig3_qualitative.png  # the report's figures, as images
  - reports/fig4_seen_unseen.png
  - reports/fig5_keyframe_accuracy.png
