import copy
from pathlib import Path

import pytest
import yaml

from seepp.core.params import check_params
from seepp.experiments import profiles
from seepp.sim.world import World

REPO = Path(__file__).resolve().parent.parent


def start_stage_call(call: str, params: dict, written: Path, pattern: str):
    """Run `call` (Python reading the checked params as `p`) in a subprocess as a DVC stage runs its main
    (seepp.core.errors.run_stage); return the process once a file matching `pattern` is under `written`,
    the call still running."""
    import json
    import subprocess
    import sys
    import time

    script = (f"import json; from seepp.core.errors import run_stage; from seepp.core.params import check_params; "
              f"from seepp.data.render import render_dataset; from seepp.data.side_render import render_sides; "
              f"p = check_params(json.loads({json.dumps(json.dumps(params))})); run_stage(lambda: {call})")
    process = subprocess.Popen([sys.executable, "-c", script])
    deadline = time.time() + 240
    while not list(written.glob(pattern)) and process.poll() is None and time.time() < deadline:
        time.sleep(0.1)
    assert list(written.glob(pattern)) and process.poll() is None, f"nothing matching {pattern} while it ran"
    return process


def children(pid: int) -> list[int]:
    """The processes whose parent is `pid`."""
    found = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            if f"\nPPid:\t{pid}\n" in status.read_text():
                found.append(int(status.parent.name))
        except OSError:
            continue
    return found


def _alive(pid: int) -> bool:
    try:
        return "\nState:\tZ" not in Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False


def outlived(pids: list[int], seconds: float = 20) -> list[int]:
    """Those of `pids` still alive after up to `seconds` (the resource tracker of a spawn pool, not a
    worker of it, exits on its own a moment after its parent)."""
    import time

    deadline = time.time() + seconds
    while any(_alive(pid) for pid in pids) and time.time() < deadline:
        time.sleep(0.2)
    return [pid for pid in pids if _alive(pid)]


@pytest.fixture(scope="session", autouse=True)
def _tracking_store(tmp_path_factory):
    """Every test's MLflow runs (and their artifacts, kept beside the store) go to a temporary
    store, never the repository's mlflow.db and mlruns/; a test may point at its own."""
    import os

    saved = os.environ.get("SEEPP_MLFLOW_URI")
    os.environ["SEEPP_MLFLOW_URI"] = f"sqlite:///{tmp_path_factory.mktemp('mlflow') / 'mlflow.db'}"
    yield
    if saved is None:
        os.environ.pop("SEEPP_MLFLOW_URI")
    else:
        os.environ["SEEPP_MLFLOW_URI"] = saved


@pytest.fixture(scope="session")
def default_params() -> dict:
    return yaml.safe_load((REPO / "params.yaml").read_text())


@pytest.fixture
def tiny_params(default_params) -> dict:
    """A dataset small enough to render in seconds, with every split side populated."""
    params = copy.deepcopy(default_params)
    params["data"].update(n_videos=6, n_words=5)
    params["render"].update(image_size=64, frames_per_action=2, videos_per_shard=2)
    return params


@pytest.fixture(scope="session")
def world():
    w = World(64)
    yield w
    w.close()


@pytest.fixture(scope="session")
def ci_params(default_params) -> dict:
    """params.yaml with the ci profile applied, as `seepp repro --profile ci` does."""
    return profiles.applied(default_params, profiles.overrides("ci", REPO / "profiles"))


@pytest.fixture(scope="session")
def ci_dataset(ci_params, tmp_path_factory) -> Path:
    """The ci profile's dataset (24 videos at 64 px), rendered once per test session:
    the manifests folder."""
    from seepp.data.manifest import build_manifest
    from seepp.data.render import render_dataset

    root = tmp_path_factory.mktemp("ci_data")
    render_dataset(check_params(ci_params).data, check_params(ci_params).render, root / "raw", workers=2, show_progress=False)
    build_manifest(check_params(ci_params).data, root / "raw", root / "manifests")
    return root / "manifests"


@pytest.fixture(scope="session")
def ci_video(ci_dataset, ci_params) -> dict:
    """The ci dataset's random split as the video models see it: keyframe sequences."""
    from seepp.data.manifest import read_frames, read_videos
    from seepp.data.splits import train_test
    from seepp.video.data import read_sequences

    train, test = train_test(read_videos(ci_dataset).to_pylist(), "random")
    frames = read_frames(ci_dataset)
    return {"params": ci_params, "train": train, "test": test, "frames": frames,
            "data": read_sequences(frames, train, "keyframe"), "test_data": read_sequences(frames, test, "keyframe")}


@pytest.fixture(scope="session")
def tiny_ocr(ci_dataset, ci_params, tmp_path_factory):
    """The OCR trained as the ci profile trains it, on the ci dataset's random-split training frames."""
    from seepp.data.keyframes import frame_set
    from seepp.data.manifest import read_frames, read_videos
    from seepp.data.splits import train_test
    from seepp.ocr.model import OcrReader
    from seepp.ocr.paste import CopyPainter, copy_sources
    from seepp.ocr.train import train_ocr
    from seepp.ocr.world_shift import WorldShift

    train, test = train_test(read_videos(ci_dataset).to_pylist(), "random")
    frames = read_frames(ci_dataset)
    out = tmp_path_factory.mktemp("ocr")
    data = frame_set(frames, train)
    params = check_params(ci_params).ocr
    summary = train_ocr(data, params, out, show_progress=False, paint=CopyPainter(copy_sources(train, data), params),
                        shift=WorldShift())
    return {"dir": out, "reader": OcrReader(out), "frames": frames, "train": train, "test": test, "summary": summary}


@pytest.fixture
def git(tmp_path):
    """A git repository in tmp_path with a committer; -> run(*args) -> stdout."""
    import subprocess

    def run(*args):
        return subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True, text=True).stdout.strip()

    run("init", "-q")
    run("config", "user.email", "t@t")
    run("config", "user.name", "t")
    return run


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: subprocesses, torchrun and kill-and-resume; `pytest -m 'not slow'` is "
                                       "the quick loop, CI runs every test")
