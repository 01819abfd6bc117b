"""DVC stage `planner_eval`: models/planner on the split's test videos -> metrics/planner.json.

The paper's measures on the test words, and every test video's plan executed by the
scripted policy in pybullet on the video's own scene (so this, not training, re-runs when
the simulated world changes).
"""

from seepp.core.errors import run_stage
from seepp.core.files import write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import MANIFEST_DIR, PLANNER_DIR, PLANNER_METRICS
from seepp.core.tracking import tracked_run
from seepp.data.manifest import read_videos
from seepp.data.splits import train_test
from seepp.evaluation.planner import evaluate
from seepp.planner.decoding import Planner


def main():
    params = load_params()
    planner_params, split = params.planner, params.split
    train, test = train_test(read_videos(MANIFEST_DIR).to_pylist(), split)
    with tracked_run("planner_eval", {"seed": params.seed, "split": split, "planner": as_mapping(planner_params)}) as run:
        metrics = evaluate(Planner(PLANNER_DIR), train, test, image_size=64)
        metrics |= {"split": split, "base_model": planner_params.base_model or "none: trained from scratch",
                    "scene_aware": planner_params.scene_aware}
        run.log_metrics(metrics)
    write_metrics(PLANNER_METRICS, metrics, first=("free", "constrained"))
    free, constrained = metrics["free"]["test_words"], metrics["constrained"]["test_words"]
    print(f"planner_eval: task success on {free['words']} test words: {free['task_success']}% free, "
          f"{constrained['task_success']}% constrained")


if __name__ == "__main__":
    run_stage(main)
