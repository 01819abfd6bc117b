"""DVC stage `planner_train`: the training side's plans -> models/planner (GPT-2), metrics/planner_train.json.

It reads only the manifests' videos table (words, scenes, plans), never a frame and never
the simulator, so moving the camera or the arm re-runs `planner_eval`, not this.
"""

from seepp.core.errors import run_stage
from seepp.core.files import write_json, write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import MANIFEST_DIR, PLANNER_DIR, PLANNER_TRAIN_METRICS, curve_file
from seepp.core.tracking import tracked_run
from seepp.data.manifest import read_videos
from seepp.data.splits import train_test
from seepp.planner.train import log_mlflow_model, train_planner


def main():
    params = load_params()
    planner_params, split = params.planner, params.split
    train, test = train_test(read_videos(MANIFEST_DIR).to_pylist(), split)
    with tracked_run("planner_train", {"seed": params.seed, "train_seed": params.train_seed, "split": split,
                                       "planner": as_mapping(planner_params)}) as run:
        training = train_planner(train, planner_params, PLANNER_DIR, run, held_out=test)
        log_mlflow_model(run, PLANNER_DIR)
        run.log_metrics(training)
    write_metrics(PLANNER_TRAIN_METRICS, {"split": split, **training}, first=("final_loss",))
    write_json(curve_file("planner_train"), run.curve())
    print(f"planner_train: {training['steps']} steps on {training['examples']} plans, "
          f"final loss {training['final_loss']:.4f}, held-out {training['held_out_loss']:.4f}")


if __name__ == "__main__":
    run_stage(main)
