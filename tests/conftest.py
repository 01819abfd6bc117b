import copy
from pathlib import Path

import pytest
import yaml

from seepp.sim.world import World

REPO = Path(__file__).resolve().parent.parent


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
