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
      - seepp/language
      - seepp/sim
      - seepp/data/splits.py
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
