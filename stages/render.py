"""DVC stage `render`: params (seed, data, render) -> data/raw (sharded episodes)."""

from seepp.core.errors import run_stage
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import RAW_DIR
from seepp.core.tracking import tracked_run
from seepp.data.render import render_dataset


def main():
    params = load_params()
    with tracked_run("render", {"data": as_mapping(params.data), "render": as_mapping(params.render)}) as run:
        index = render_dataset(params.data, params.render, RAW_DIR)
        run.log_metrics(index)
    print(f"rendered {index['videos']} videos, {index['frames']} frames, {index['rejected_episodes']} rejected episodes")


if __name__ == "__main__":
    run_stage(main)
