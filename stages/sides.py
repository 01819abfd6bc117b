"""DVC stage `sides`: params (seed, data, render, sides) -> data/sides (fresh validation, judge and reader scenes)."""

from seepp.core.errors import run_stage
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import SIDES_DIR
from seepp.core.tracking import tracked_run
from seepp.data.side_render import render_sides


def main():
    params = load_params()
    with tracked_run("sides", {"data": as_mapping(params.data), "render": as_mapping(params.render),
                               "sides": as_mapping(params.sides)}) as run:
        summary = render_sides(params.data, params.render, params.sides, SIDES_DIR)
        run.log_metrics(summary)
    print("sides: " + ", ".join(f"{side} {s['videos']} videos" for side, s in summary.items()))


if __name__ == "__main__":
    run_stage(main)
