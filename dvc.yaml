stages:
  render:
    cmd: python -m stages.render
    deps:
      - stages/render.py
      - seepp/core
      - seepp/sim
      - seepp/data
    params:
      - seed
      - data
      - render
    outs:
      - data/raw
  manifest:
    cmd: python -m stages.manifest
    deps:
      - stages/manifest.py
      - seepp/core
      - seepp/data
      - data/raw
    params:
      - seed
      - data
    outs:
      - metrics/data.about.json:  # the words beside the numbers (seepp.core.files.write_metrics)
          cache: false
      - data/manifests
    metrics:
      - metrics/data.json:
          cache: false
  planner_train:
    cmd: python -m stages.planner_train
    deps:
      - stages/planner_train.py
      - seepp/core
      - seepp/data
      - seepp/nn
      - seepp/planner
      - data/manifests/videos.parquet  # words, scenes and plans: no frame, so a re-render leaves it alone
    params:
      - seed
      - split
      - planner
    outs:
      - metrics/planner_train.about.json:
          cache: false
      - models/planner
    metrics:
      - metrics/planner_train.json:
          cache: false
  planner_eval:
    cmd: python -m stages.planner_eval
    deps:
      - stages/planner_eval.py
      - seepp/core
      - seepp/data
      - seepp/nn
      - seepp/planner
      - seepp/sim
      - seepp/evaluation
      - data/manifests/videos.parquet
      - models/planner
    params:
      - seed
      - split
      - planner
    outs:
      - metrics/planner.about.json:
          cache: false
    metrics:
      - metrics/planner.json:
          cache: false
  ocr:
    cmd: python -m stages.ocr
    deps:
      - stages/ocr.py
      - seepp/core
      - seepp/sim
      - seepp/data
      - seepp/nn
      - seepp/ocr
      - data/manifests
    params:
      - seed
      - ocr
    outs:
      - metrics/ocr.about.json:
          cache: false
      - models/ocr
      - metrics/ocr_blur.json:
          cache: false
    metrics:
      - metrics/ocr.json:
          cache: false
  text_encoder:
    cmd: python -m stages.text_encoder
    deps:
      - stages/text_encoder.py
      - seepp/core
      - seepp/sim
      - seepp/data
      - seepp/nn
      - seepp/text
      - data/manifests
    params:
      - seed
      - text_encoder
    outs:
      - metrics/text_encoder.about.json:
          cache: false
      - models/text_encoder
    metrics:
      - metrics/text_encoder.json:
          cache: false

  train:
    cmd: python -m stages.train
    deps:
      - stages/train.py
      - seepp/core
      - seepp/sim
      - seepp/data
      - seepp/nn
      - seepp/text
      - seepp/video
      - data/manifests
      - models/text_encoder
    params:
      - seed
      - split
      - model
      - video
    outs:
      - metrics/train.about.json:
          cache: false
      - models/video
      - metrics/train_loss.json:
          cache: false
    metrics:
      - metrics/train.json:
          cache: false

  evaluate:
    cmd: python -m stages.evaluate
    deps:
      - stages/evaluate.py
      - seepp/core
      - seepp/sim
      - seepp/data
      - seepp/nn
      - seepp/planner
      - seepp/ocr
      - seepp/text
      - seepp/video
      - seepp/evaluation
      - data/manifests
      - models/video
      - models/ocr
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
      - metrics/video_keyframes.json:
          cache: false
      - reports/showcase:
          cache: false
    metrics:
      - metrics/video.json:
          cache: false

  spell:
    cmd: python -m stages.spell
    deps:
      - stages/spell.py
      - seepp/core
      - seepp/sim
      - seepp/data
      - seepp/nn
      - seepp/planner
      - seepp/ocr
      - seepp/text
      - seepp/video
      - seepp/evaluation
      - seepp/agent
      - data/manifests
      - models/video
      - models/ocr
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
    metrics:
      - metrics/spell.json:
          cache: false

  report:
    cmd: python -m stages.report
    always_changed: true
    deps:
      - stages/report.py
      - seepp/core
      - seepp/sim
      - seepp/data
      - seepp/nn
      - seepp/text
      - seepp/video
      - seepp/evaluation
      - seepp/report
      - data/manifests  # which showcase videos each run trained on
      - metrics/video.json
      - metrics/planner.json
      - metrics/spell.json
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
