"""A profile runs in a workspace of its own: a copy of the working tree that keeps its own results, so the
default run's tracked results in the clone are never written over."""

import subprocess
import sys

import pytest
import yaml

from seepp.core.errors import SeeppError
from seepp.experiments.profiles import overrides
from seepp.experiments.workspaces import sync_workspace
from tests.conftest import REPO

DVC_YAML = "stages:\n  score:\n    cmd: python score.py\n    outs:\n      - metrics/score.json:\n          cache: false\n"


def tree(root):
    return {p.relative_to(root).as_posix(): p.read_text() for p in root.rglob("*")
            if p.is_file() and ".git" not in p.relative_to(root).parts}


def test_a_workspace_is_the_working_tree_without_the_clones_results_and_keeps_its_own(tmp_path, git):
    source, target = tmp_path, tmp_path.parent / f"{tmp_path.name}-workspace"
    files = {"dvc.yaml": DVC_YAML, "score.py": "v1", "gone.py": "x", "metrics/score.json": "clone's",
             "dvc.lock": "clone's", ".gitignore": "/data/\n"}
    for name, text in files.items():
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        (source / name).write_text(text)
    git("add", "-A")
    git("commit", "-qm", "clone")
    (source / "new.py").write_text("not committed yet")  # untracked, not ignored: a run needs it too
    (source / "data").mkdir()
    (source / "data" / "big.bin").write_text("ignored")

    sync_workspace(source, target)
    assert tree(target) == {"dvc.yaml": DVC_YAML, "score.py": "v1", "gone.py": "x", "new.py": "not committed yet",
                            ".gitignore": "/data/\n"}
    status = subprocess.run(["git", "status", "--porcelain"], cwd=target, capture_output=True, text=True)
    assert status.returncode == 0 and status.stdout == ""  # committed: DVC's experiments need a baseline

    (target / "metrics").mkdir()
    (target / "metrics" / "score.json").write_text("workspace's")  # the workspace's own run
    (target / "dvc.lock").write_text("workspace's")
    (target / "data").mkdir()
    (target / "data" / "cached.bin").write_text("its data")
    (source / "score.py").write_text("v2")
    (source / "gone.py").unlink()
    sync_workspace(source, target)
    assert tree(target) == {"dvc.yaml": DVC_YAML, "score.py": "v2", "new.py": "not committed yet",
                            ".gitignore": "/data/\n", "metrics/score.json": "workspace's", "dvc.lock": "workspace's",
                            "data/cached.bin": "its data"}
    assert tree(source)["metrics/score.json"] == "clone's" and tree(source)["dvc.lock"] == "clone's"


def test_a_workspace_is_refused_inside_the_clone_or_over_other_files(tmp_path, git):
    (tmp_path / "dvc.yaml").write_text(DVC_YAML)
    with pytest.raises(SeeppError, match="a folder of its own"):
        sync_workspace(tmp_path, tmp_path / "docs" / "ci")
    with pytest.raises(SeeppError, match="a folder of its own"):
        sync_workspace(tmp_path, tmp_path)
    other = tmp_path.parent / f"{tmp_path.name}-other"
    other.mkdir()
    (other / "thesis.tex").write_text("mine")
    with pytest.raises(SeeppError, match="holds files but no workspace"):
        sync_workspace(tmp_path, other)
    assert (other / "thesis.tex").read_text() == "mine"


@pytest.mark.slow
def test_seepp_repro_with_a_profile_runs_in_its_workspace_and_leaves_the_clone_as_it_was(tmp_path):
    """Only the params stage, so it takes seconds: the profile's values land in the workspace's params.yaml
    (DVC applies them), the clone's tracked and untracked files stay as they were."""
    def status():
        return subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=REPO,
                              capture_output=True, text=True).stdout

    before, params_before = status(), (REPO / "params.yaml").read_text()
    workspace = tmp_path / "ci"
    result = subprocess.run([sys.executable, "-m", "seepp.cli", "repro", "--profile", "ci", "--workspace",
                             str(workspace), "params"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"runs in {workspace}" in result.stderr
    assert status() == before and (REPO / "params.yaml").read_text() == params_before
    ran_with = yaml.safe_load((workspace / "params.yaml").read_text())
    assert ran_with["data"]["n_videos"] == overrides("ci")["data"]["n_videos"] != yaml.safe_load(params_before)["data"]["n_videos"]
    assert (workspace / "data" / "params.checked").is_file()


def test_workspace_is_only_for_a_profile():
    result = subprocess.run([sys.executable, "-m", "seepp.cli", "repro", "--workspace", "/tmp/x"], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and result.stderr.strip() == (
        "error: --workspace is where a profile runs: give --profile too (`dvc repro` runs here)")
