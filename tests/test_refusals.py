"""Nothing lost when a run is refused or killed: a ci-profile workspace with real data and models, a bad
parameter in each section, a profile that is not a name, bad input to the commands, a killed `seepp repro`."""

import copy
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from seepp.core.params import params_yaml
from seepp.experiments import profiles
from seepp.experiments.workspaces import sync_workspace
from tests.conftest import REPO

pytestmark = pytest.mark.slow  # DVC and the commands in subprocesses, on a workspace trained for a minute

# One bad value per section (and the top level), each the kind a typo or a wrong profile makes.
BAD = [
    ("seed", -1), ("split", "randon"), ("model", "gpt4"),
    ("data.n_videos", "abc"), ("render.image_size", 0), ("planner.epochs", 0), ("ocr.copy_share", 2.0),
    ("text_encoder.name", "bert"), ("text_encoder.glyph_clip.steps", 0), ("video.rnn_sise", 64),
    ("video.copy.width", 0), ("evaluate.samples", 0), ("spell.k", 0),
]


def run(args, cwd, timeout=1800):
    env = {**os.environ, "PYTHONPATH": str(cwd), "DVC_NO_ANALYTICS": "1"}
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def seepp(*args, cwd=REPO):
    return run([sys.executable, "-m", "seepp.cli", *args], cwd)


def snapshot(root: Path) -> dict[str, str]:
    """Every file under data/ and models/, by path: its SHA-256."""
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for folder in ("data", "models") for p in sorted((root / folder).rglob("*")) if p.is_file()}


def set_key(params: dict, key: str, value) -> dict:
    out = copy.deepcopy(params)
    *parents, last = key.split(".")
    node = out
    for part in parents:
        node = node[part]
    node[last] = value
    return out


STAGES = ("params", "render", "sides", "manifest", "planner_train", "planner_eval", "ocr", "judge", "text_encoder",
          "train", "evaluate", "spell", "report")


@pytest.fixture(scope="module")
def workspace(tmp_path_factory, default_params):
    """A copy of the working tree on the ci profile, the whole pipeline run with DVC one stage at a time
    (each one's time kept), then DVC's cache deleted: nothing to fall back on."""
    root = sync_workspace(REPO, tmp_path_factory.mktemp("workspace"))
    ci = profiles.applied(default_params, profiles.overrides("ci", REPO / "profiles"))
    (root / "params.yaml").write_text(yaml.safe_dump(ci, sort_keys=False))
    subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qam", "ci"], cwd=root, check=True,
                   capture_output=True)
    seconds = {}
    for stage in STAGES:
        start = time.perf_counter()
        made = run(["dvc", "repro", "--single-item", stage], root)
        assert made.returncode == 0, made.stdout[-2000:] + made.stderr[-2000:]
        seconds[stage] = time.perf_counter() - start
    subprocess.run(["rm", "-rf", str(root / ".dvc" / "cache")], check=True)
    WORKSPACE_SECONDS.update(seconds)
    return root, ci


WORKSPACE_SECONDS: dict[str, float] = {}  # how long each stage took in the workspace's own run


@pytest.mark.parametrize("key, value", BAD, ids=[key for key, _ in BAD])
def test_a_refused_run_leaves_data_and_models_byte_identical(workspace, key, value):
    root, ci = workspace
    before = snapshot(root)
    assert {"models/video/video.pt", "models/ocr/ocr.pt", "data/raw/index.json"} <= set(before)
    params = (root / "params.yaml").read_text()
    try:
        (root / "params.yaml").write_text(yaml.safe_dump(set_key(ci, key, value), sort_keys=False))
        result = run(["dvc", "repro"], root)
        assert result.returncode != 0
        assert f"error: params: {key}" in result.stderr + result.stdout or "unknown key" in result.stderr
        assert "Running stage 'render'" not in result.stdout  # the params stage stopped it first
    finally:
        (root / "params.yaml").write_text(params)
    assert snapshot(root) == before


def test_dvc_exp_run_with_a_bad_value_is_refused_the_same_way(workspace):
    """`dvc exp run` first checks the workspace out from DVC's cache (DVC's own step, before any stage), so
    it runs here with the cache it keeps by default; the params stage then refuses as under `dvc repro`."""
    root, _ = workspace
    assert run(["dvc", "commit", "--force"], root).returncode == 0  # the outputs into the cache
    before = snapshot(root)
    try:
        result = run(["dvc", "exp", "run", "-S", "data.n_videos=abc"], root)
        assert result.returncode != 0 and "data.n_videos must be int" in result.stderr + result.stdout
        assert "Running stage 'render'" not in result.stdout
    finally:
        run(["git", "checkout", "params.yaml"], root)
        subprocess.run(["rm", "-rf", str(root / ".dvc" / "cache")], check=True)
    assert snapshot(root) == before


def test_seepp_repro_checks_the_params_its_profile_and_overrides_would_give_before_dvc_runs(workspace):
    root, _ = workspace
    before, lock = snapshot(root), (root / "dvc.lock").read_bytes()
    for args in (["--profile", "ci", "-S", "data.n_videos=abc"], ["--profile", "paper", "-S", "+video.rnn_sise=1"]):
        result = seepp("repro", *args, cwd=root)
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert result.stderr.strip().splitlines()[-1].startswith("error: params: "), result.stderr
        assert "$ dvc" not in result.stderr  # DVC never started
    assert snapshot(root) == before and (root / "dvc.lock").read_bytes() == lock


def test_validate_reads_the_validation_side_and_leaves_the_workspace_as_it_was(workspace):
    """`seepp validate` on the ci workspace: every validation video of the split imagined and read (4 slots
    each, the judge's ceiling beside), a constant set for that run alone, and nothing under data/ or models/
    touched; a bad constant is one line."""
    root, _ = workspace
    before = snapshot(root)
    runs = [seepp("validate", "--json", *extra, cwd=root) for extra in ([], ["--set", "ANGLE_VIEWS=4"])]
    for result in runs:
        assert result.returncode == 0, result.stderr[-2000:]
    plain, tuned = (json.loads(result.stdout) for result in runs)
    assert (plain["model"], plain["side"], plain["videos"], plain["set"]) == ("ecsm_copy", "validation_random", 4, {})
    assert tuned["set"] == {"ANGLE_VIEWS": 4}
    for reading in ("judge_final_board", "ocr_final_board", "judge_ceiling"):
        assert plain[reading]["slots"] == 16 and 0 <= plain[reading]["both"] <= 100
    assert set(plain["judge_missed"]) <= set(plain["judge_hits_per_video"]) == {f"vr{i:05d}" for i in range(4)}
    shown = seepp("validate", "--videos", "1", cwd=root)
    assert shown.returncode == 0 and "judge on the true board" in shown.stdout, shown.stderr[-2000:]
    refused = seepp("validate", "--set", "ANGLE_VIEWS=7", cwd=root)
    assert refused.returncode == 2 and refused.stderr.strip().splitlines() == [
        "error: --set 'ANGLE_VIEWS=7': ANGLE_VIEWS must be a divisor of the reader's 36 angle bins"]
    assert snapshot(root) == before


def test_a_valid_change_re_runs_only_what_it_touches(workspace):
    """The params stage's output is the same bytes for every valid params.yaml: a new planner.epochs re-runs
    the params stage and the planner, not the render, the manifests or the text encoder."""
    root, ci = workspace
    params = (root / "params.yaml").read_text()
    try:
        (root / "params.yaml").write_text(yaml.safe_dump(set_key(ci, "planner.epochs", 2), sort_keys=False))
        status = yaml.safe_load(run(["dvc", "status", "--json"], root).stdout)
    finally:
        (root / "params.yaml").write_text(params)
    changed = {stage for stage, items in status.items()  # (outputs show "not in cache": there is none here)
               if any(isinstance(item, dict) and "changed deps" in item for item in items)}
    assert {"params", "planner_train"} <= changed
    assert not {"render", "manifest", "ocr", "text_encoder", "train"} & changed, status


@pytest.mark.parametrize("name", ["../params", "../dvc", "", "nope", "ci/../ci"])
def test_a_profile_is_a_name_from_profiles(name):
    result = seepp("repro", "--profile", name)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(f"error: no profile {name!r}") and "(ci, paper, quick)" in line


@pytest.mark.parametrize("args, fragment", [
    (["report", "--out", "/proc/nope/t.md"], "--out: cannot write into /proc/nope"),
    (["embed", ""], "the text is empty"),
    (["embed", "x" * 100_000], "the text is 100000 characters: at most 300"),
    (["show", "'; rm -rf /"], "no video \"'; rm -rf /\""),
])
def test_bad_input_is_one_line_naming_what_is_wrong(tmp_path, args, fragment):
    result = seepp(*args, cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr + result.stdout
    (line,) = result.stderr.strip().splitlines()
    assert fragment in line, line


@pytest.mark.parametrize("text, fragment", [("", "holds no params"), ("data: [1, 2\n", "is not valid YAML"),
                                            ("data:\n  n_videos: abc\n", "data.n_videos must be int")])
@pytest.mark.parametrize("command", [["plan", "mate", "--seed", "1"], ["imagine", "mate", "--seed", "1"],
                                     ["read", "frame.png"]])
def test_a_broken_params_yaml_is_an_error_for_every_command_that_reads_it(tmp_path, text, fragment, command):
    (tmp_path / "dvc.yaml").write_text("stages: {}\n")
    (tmp_path / "params.yaml").write_text(text)
    for folder in ("models/planner", "models/video", "models/ocr"):
        (tmp_path / folder).mkdir(parents=True)
    from PIL import Image

    Image.new("RGB", (64, 64)).save(tmp_path / "frame.png")
    result = seepp(*command, cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert fragment in result.stderr.strip().splitlines()[-1], result.stderr


def _stage_processes(root: Path, running: str = "stages.") -> list[int]:
    """Live processes (not zombies) in `root` whose command holds `running` (a stage's script, by default)."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and running in (proc / "cmdline").read_bytes().decode(errors="replace") \
                    and (proc / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z" \
                    and Path(os.readlink(proc / "cwd")) == root:
                found.append(int(proc.name))
        except OSError:
            continue
    return found


def results(root: Path) -> dict:
    """data/ and models/ byte for byte, and every metric but the timings (and where a killed training
    resumed from: the record of the kill, not a result)."""
    from seepp.experiments.gate import TIMING_KEYS, read_metrics

    metrics = {name: {key: value for key, value in values.items()
                      if not key.endswith(TIMING_KEYS) and key != "resumed_from"}
               for name, values in read_metrics(root).items()}
    return {"files": snapshot(root), "metrics": metrics}


@pytest.mark.parametrize("stage", STAGES[1:])
def test_a_stage_killed_mid_run_is_redone_to_the_same_results(workspace, stage):
    """`seepp repro --force --single-item STAGE` SIGKILLed half-way through the stage's time, while the stage
    runs; no process of it runs on, and the next `seepp repro` redoes it to the same bytes (metrics: the same
    values)."""
    root, _ = workspace
    before = results(root)
    process = subprocess.Popen([sys.executable, "-m", "seepp.cli", "repro", "--force", "--single-item", stage],
                               cwd=root, env={**os.environ, "PYTHONPATH": str(root)}, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not any(f"stages.{stage}" in command for command in _stage_commands(root)) and time.time() < deadline:
        time.sleep(0.1)
    deadline = time.time() + WORKSPACE_SECONDS[stage] / 2
    while time.time() < deadline and any(f"stages.{stage}" in command for command in _stage_commands(root)):
        time.sleep(0.05)
    process.kill()
    process.wait(timeout=60)
    deadline = time.time() + 30
    while _stage_processes(root) and time.time() < deadline:
        time.sleep(0.2)
    assert not _stage_processes(root), f"{stage} ran on after seepp repro was killed"
    again = seepp("repro", cwd=root)
    assert again.returncode == 0, again.stderr[-2000:]
    assert results(root) == before


def _stage_commands(root: Path) -> list[str]:
    commands = []
    for pid in _stage_processes(root):
        try:
            commands.append((Path("/proc") / str(pid) / "cmdline").read_bytes().decode(errors="replace"))
        except OSError:
            continue
    return commands


def test_the_params_stage_comes_first_and_every_stage_depends_on_it():
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    assert next(iter(stages)) == "params"
    checked = stages["params"]["outs"][0]
    (path,) = checked
    assert checked[path] == {"cache": False, "persist": True}  # never emptied before the check runs
    for name, stage in stages.items():
        if name != "params":
            assert path in stage["deps"], name
    assert (REPO / "params.yaml").read_text() == params_yaml()


@pytest.mark.parametrize("how, videos", [(signal.SIGTERM, 30), (signal.SIGKILL, 33)], ids=["sigterm", "sigkill"])
def test_killing_seepp_repro_stops_its_stage_and_the_next_run_recovers(workspace, tmp_path, how, videos):
    """SIGTERM is passed to DVC's process group; SIGKILL takes DVC with seepp, and the stage with DVC; the
    next seepp repro finishes the render as an uninterrupted one would have."""
    root, ci = workspace
    params = (root / "params.yaml").read_text()
    # a render long enough to kill, of another size in each case, so each has a stage to run
    bigger = set_key(set_key(ci, "data.n_videos", videos), "data.n_words", videos - 6)
    (root / "params.yaml").write_text(yaml.safe_dump(bigger, sort_keys=False))
    try:
        shards = "data/.raw.*.partial/*.parquet"
        kept = set(root.glob(shards))  # an earlier killed render's shards, kept for its resume
        process = subprocess.Popen([sys.executable, "-m", "seepp.cli", "repro", "render"], cwd=root,
                                   env={**os.environ, "PYTHONPATH": str(root)}, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
        deadline = time.time() + 120
        # killed mid-render: the stage running and a shard of this render written
        while not (_stage_processes(root) and set(root.glob(shards)) - kept) and time.time() < deadline:
            time.sleep(0.2)
        assert _stage_processes(root), "the render never started"
        process.send_signal(how)
        process.wait(timeout=60)
        deadline = time.time() + 30
        while _stage_processes(root, "") and time.time() < deadline:
            time.sleep(0.2)
        assert not _stage_processes(root), "the stage ran on after seepp repro was killed"
        assert not _stage_processes(root, "dvc"), "DVC ran on after seepp repro was killed"
        # seepp repro: a killed DVC not yet reaped (a zombie) still holds DVC's rwlock to `dvc repro`
        again = seepp("repro", "render", cwd=root)
        assert again.returncode == 0, again.stderr[-2000:]
        fresh = run([sys.executable, "-m", "seepp.cli", "render", "--out", str(tmp_path / "raw"), "--quiet"], root)
        assert fresh.returncode == 0, fresh.stderr
        assert {p.name: p.read_bytes() for p in (root / "data" / "raw").iterdir()} == \
               {p.name: p.read_bytes() for p in (tmp_path / "raw").iterdir()}  # as an uninterrupted render
    finally:
        (root / "params.yaml").write_text(params)
