"""`seepp repro --dry`: which stages a run would re-run and why, on a real DVC pipeline (DVC's own --dry fails
on this project's pipeline: see seepp/experiments/dryrun.py)."""

import subprocess
import sys

import pytest

from seepp.experiments.dryrun import dvc_status, would_run
from tests.conftest import REPO

# the project's pipeline in small: a checker whose output never changes, two stages with params, one after a metric
DVC_YAML = """stages:
  params:
    cmd: python -c "import pathlib; pathlib.Path('data').mkdir(exist_ok=True); pathlib.Path('data/params.checked').write_text('ok')"
    params:
      - params.yaml:
    outs:
      - data/params.checked:
          cache: false
  one:
    cmd: python one.py
    deps: [data/params.checked, one.py]
    params: [a]
    outs: [one.txt]
  two:
    cmd: python -c "import shutil, pathlib; shutil.copy('one.txt', 'two.txt'); pathlib.Path('m.json').write_text('{}')"
    deps: [one.txt]
    params: [b]
    outs: [two.txt]
    metrics:
      - m.json:
          cache: false
  three:
    cmd: python -c "import shutil; shutil.copy('m.json', 'three.txt')"
    deps: [m.json]
    outs: [three.txt]
"""


@pytest.fixture
def pipeline(tmp_path, git):
    (tmp_path / "dvc.yaml").write_text(DVC_YAML)
    (tmp_path / "params.yaml").write_text("a: 1\nb: {c: 1}\n")
    (tmp_path / "one.py").write_text("import pathlib; pathlib.Path('one.txt').write_text('1')\n")
    subprocess.run(["dvc", "init", "-q"], cwd=tmp_path, check=True)
    subprocess.run(["dvc", "repro", "-q"], cwd=tmp_path, check=True, capture_output=True)
    git("add", "-A")
    git("commit", "-qm", "ran")
    return tmp_path


def runs(root, a=1, c=1, targets=()):
    return {run.name: (run.reasons, run.after)
            for run in would_run(root, {"a": a, "b": {"c": c}}, dvc_status(root), list(targets))}


def test_what_a_run_would_redo_and_why(pipeline):
    assert runs(pipeline) == {}
    # a param change: its stage and all after it; the checker's output never changes, so nothing follows it
    assert runs(pipeline, a=2) == {"params": (["params a"], []), "one": (["params a"], []), "two": ([], ["one"]),
                                   "three": ([], ["two"])}
    assert runs(pipeline, c=2) == {"params": (["params b.c"], []), "two": (["params b.c"], []), "three": ([], ["two"])}
    assert runs(pipeline, a=2, targets=["two"]).keys() == {"params", "one", "two"}  # dvc repro two: not three
    (pipeline / "one.py").write_text("import pathlib; pathlib.Path('one.txt').write_text('2')\n")
    assert runs(pipeline) == {"one": (["one.py changed"], []), "two": ([], ["one"]), "three": ([], ["two"])}


def test_missing_outputs_come_back_from_the_cache_and_nothing_follows(pipeline):
    (pipeline / "two.txt").unlink()
    assert runs(pipeline) == {"two": (["outputs two.txt missing (restored from DVC's cache if there)"], [])}


@pytest.mark.parametrize("args, fragment", [(["-S", "model=nope"], "model"),
                                            (["nosuch"], "no stage nosuch in dvc.yaml")])
def test_a_dry_run_refuses_bad_input_in_one_line(args, fragment):
    result = subprocess.run([sys.executable, "-m", "seepp.cli", "repro", "--dry", *args], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("error: ") and fragment in line, line
