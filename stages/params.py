"""DVC stage `params`, the first: the whole params.yaml checked before any stage empties its outputs.

DVC removes a stage's outputs just before running its command, so a stage that found its own
section wrong would stop with one clear line and its data gone. Every stage depends on this one's
output, so a bad value anywhere stops the run here, before any output is touched. The output's
content never changes, so a valid change re-runs only the stages whose own params it touches.
"""

from seepp.core.errors import run_stage
from seepp.core.files import atomic_path
from seepp.core.params import load_params
from seepp.core.paths import PARAMS_CHECKED

CHECKED = "params.yaml passed seepp.core.params.check_params\n"  # the same bytes for every valid params.yaml


def main():
    load_params()
    if not PARAMS_CHECKED.is_file() or PARAMS_CHECKED.read_text() != CHECKED:
        with atomic_path(PARAMS_CHECKED) as tmp:
            tmp.write_text(CHECKED)
    print("params: params.yaml is valid")


if __name__ == "__main__":
    run_stage(main)
