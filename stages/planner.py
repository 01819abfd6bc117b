"""DVC stage `planner`: manifests -> models/planner (GPT-2), metrics/planner.json."""

from seepp.config import MANIFEST_DIR, load_params
from seepp.data.manifest import read_videos
from seepp.data.splits import split_name, train_test
from seepp.errors import run_or_exit
from seepp.files import write_json
from seepp.language.plan_eval import evaluate
from seepp.language.planner import PLANNER_DIR, PLANNER_METRICS, Planner, PlannerParams, train_planner
from seepp.tracking import tracked_run


def main():
    params = load_params()
    planner_params, split = PlannerParams.from_params(params), split_name(params)
    train, test = train_test(read_videos(MANIFEST_DIR).to_pylist(), split)
    with tracked_run("planner", {"seed": params["seed"], "split": split, "planner": params["planner"]}) as run:
        training = train_planner(train, planner_params, PLANNER_DIR, run)
        metrics = evaluate(Planner(PLANNER_DIR), train, test, image_size=64)
        metrics |= {"split": split, "base_model": planner_params.base_model or "none: trained from scratch",
                    "scene_aware": planner_params.scene_aware,
                    "training": training}
        run.log_metrics(metrics)
    write_json(PLANNER_METRICS, metrics)
    free, constrained = metrics["free"]["test_words"], metrics["constrained"]["test_words"]
    print(f"planner: task success on {free['words']} test words: {free['task_success']}% free, "
          f"{constrained['task_success']}% constrained")


if __name__ == "__main__":
    run_or_exit(main)
