stages:
  render:
    cmd: python stages/render.py
    deps:
      - stages/render.py
      - seepp/sim
      - seepp/language/grammar.py
      - seepp/data/words.py
      - seepp/data/schemas.py
      - seepp/config.py
    params:
      - seed
      - data
      - render
    outs:
      - data/raw
  manifest:
    cmd: python stages/manifest.py
    deps:
      - stages/manifest.py
      - seepp/data/manifest.py
      - seepp/data/schemas.py
      - seepp/config.py
      - data/raw
    params:
      - seed
      - data
    outs:
      - data/manifests
    metrics:
      - metrics/data.json:
          cache: false
  planner:
    cmd: python stages/planner.py
    deps:
      - stages/planner.py
      - seepp/language/grammar.py
      - seepp/language/planner.py
      - seepp/language/plan_eval.py
      - seepp/sim
      - seepp/data/manifest.py
      - seepp/data/splits.py
      - seepp/training.py
      - seepp/tracking.py
      - data/manifests
    params:
      - seed
      - split
      - planner
    outs:
      - models/planner
    metrics:
      - metrics/planner.json:
          cache: false
  ocr:
    cmd: python stages/ocr.py
    deps:
      - stages/ocr.py
      - seepp/ocr
      - seepp/data/frames.py
      - seepp/data/manifest.py
      - seepp/data/splits.py
      - seepp/language/grammar.py
      - seepp/config.py
      - seepp/training.py
      - seepp/tracking.py
      - data/manifests
    params:
      - seed
      - ocr
    outs:
      - models/ocr
      - metrics/ocr_blur.json:
          cache: false
    metrics:
      - metrics/ocr.json:
          cache: false
  text_encoder:
    cmd: python stages/text_encoder.py
    deps:
      - stages/text_encoder.py
      - seepp/language/__init__.py
      - seepp/language/encoders.py
      - seepp/language/glyph_clip.py
      - seepp/language/grammar.py
      - seepp/sim/world.py
      - seepp/ocr/model.py
      - seepp/ocr/train.py
      - seepp/ocr/geometry.py
      - seepp/data/frames.py
      - seepp/data/manifest.py
      - seepp/data/splits.py
      - seepp/training.py
      - seepp/tracking.py
      - data/manifests
    params:
      - seed
      - text_encoder
    outs:
      - models/text_encoder
    metrics:
      - metrics/text_encoder.json:
          cache: false

  train:
    cmd: python stages/train.py
    deps:
      - stages/train.py
      - seepp/video
      - seepp/language/encoders.py
      - seepp/language/grammar.py
      - seepp/language/glyph_clip.py  # ecsm_copy's shape prior renders its fonts
      - seepp/ocr/geometry.py  # ecsm_copy's supervision: the simulator's state through the camera
      - seepp/sim/world.py
      - seepp/data/frames.py
      - seepp/data/manifest.py
      - seepp/data/splits.py
      - seepp/config.py
      - seepp/training.py
      - seepp/tracking.py
      - data/manifests
      - models/text_encoder
    params:
      - seed
      - split
      - model
      - video
    outs:
      - models/video
      - metrics/train_loss.json:
          cache: false
    metrics:
      - metrics/train.json:
          cache: false

  evaluate:
    cmd: python stages/evaluate.py
    deps:
      - stages/evaluate.py
      - seepp/evaluate
      - seepp/video
      - seepp/ocr/geometry.py
      - seepp/ocr/model.py
      - seepp/language/planner.py
      - seepp/language/grammar.py
      - seepp/language/encoders.py
      - seepp/data/frames.py
      - seepp/data/manifest.py
      - seepp/data/splits.py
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
      - metrics/video_keyframes.json:
          cache: false
      - reports/showcase:
          cache: false
    metrics:
      - metrics/video.json:
          cache: false

  report:
    cmd: python stages/report.py
    always_changed: true
    deps:
      - stages/report.py
      - seepp/evaluate/report.py
      - seepp/evaluate/showcase.py
      - data/manifests  # which showcase videos each run trained on
      - metrics/video.json
      - metrics/planner.json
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

plots:
  - ocr_blur:
      title: OCR accuracy on test keyframes under Gaussian blur (sigma 0 = clean)
      template: linear
      x: sigma
      y:
        metrics/ocr_blur.json: [letter, color, both, occupied_both, inventory_f1]
  - train_loss:
      title: Video model training loss (per step, thinned)
      template: linear
      x: step
      y:
        metrics/train_loss.json: [mse, kl]
  - video_keyframes:
      title: OCR on imagined keyframes against the plan (the paper's Fig. 5)
      template: linear
      x: keyframe
      y:
        metrics/video_keyframes.json: [letter, color, both]
