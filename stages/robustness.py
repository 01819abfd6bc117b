"""DVC stage `robustness` (robustness/dvc.yaml, its own pipeline: not part of the default `dvc repro`):
the trained models on fresh scenes along named axes off the training distribution -> metrics/robustness.json,
reports/robustness/ (index.html: the figure, the table, the lost scenes of each condition).

Run it by name: `dvc repro robustness/dvc.yaml`. Its options: robustness/params.yaml
(seepp.experiments.robustness_suite.RobustnessOptions); a smoke run: `seepp robust --scenes 20`.
"""

from seepp.core.errors import run_stage
from seepp.core.files import write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import JUDGE_DIR, OCR_DIR, PLANNER_DIR, VIDEO_DIR
from seepp.core.progress import progress_bar
from seepp.core.tracking import tracked_run
from seepp.core.workers import default_workers
from seepp.experiments.robustness_suite import LOST_DIR, METRICS, Models, read_options, run_suite
from seepp.report.robustness import FIGURE, draw_figure, summary_lines, write_page


def main():
    params, options = load_params(), read_options()
    models = Models.load(VIDEO_DIR, PLANNER_DIR, OCR_DIR, JUDGE_DIR, params.model)
    with tracked_run("robustness", {"seed": params.seed, "split": params.split, "model": params.model,
                                    "robustness": as_mapping(options)}) as run:
        metrics = run_suite(models, params.data, params.render, params.split, options, params.seed,
                            default_workers(), lambda label, total: progress_bar(f"robustness {label}", total),
                            LOST_DIR)
        run.log_metrics(metrics)
    write_metrics(METRICS, metrics, first=("control", "axes"))
    draw_figure(metrics, LOST_DIR / FIGURE)
    write_page(metrics, LOST_DIR)
    print("\n".join(summary_lines(metrics)))


if __name__ == "__main__":
    run_stage(main)
