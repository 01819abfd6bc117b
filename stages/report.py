"""DVC stage `report`: metrics/tables.md (the paper's tables, every evaluated run beside the paper's rows),
the paper's Figs. 3, 4 and 5, reports/gallery.html, and the workspace run's metrics/headline.json.

Always re-run: DVC experiments made since (`dvc exp run -S model=csm`) add rows without
changing any dependency.
"""

from pathlib import Path

from seepp.core.errors import run_stage
from seepp.core.paths import FIGURES_DIR, TABLES
from seepp.core.tracking import tracked_run
from seepp.report.headline import HEADLINE_METRICS, write_headline
from seepp.report.report import write_report


def main():
    with tracked_run("report", {}) as run:
        runs = write_report(Path.cwd(), TABLES, FIGURES_DIR)
        headline = write_headline(Path.cwd(), HEADLINE_METRICS)
        run.log_metrics(headline)
        if run.parent is not None:  # the pipeline's parent run carries its headline
            run.log_metrics(headline, run_id=run.parent)
    print(f"report: {TABLES} and the figures in {FIGURES_DIR}/ from {len(runs)} evaluated run(s)")


if __name__ == "__main__":
    run_stage(main)
