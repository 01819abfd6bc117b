"""`seepp robust`: the robustness suite on one axis (or all), beside its matched control, without DVC."""

from __future__ import annotations

from pathlib import Path

import typer

from seepp.cli.app import OUTPUTS, app, at_least, example, model_at, writable_file
from seepp.core.errors import SeeppError
from seepp.core.paths import JUDGE_DIR, OCR_DIR, PLANNER_DIR, VIDEO_DIR


@app.command(short_help="Where it breaks: scores on fresh scenes off the training world.",
             epilog=example("seepp robust --axis font --strength strong --scenes 20",
                            "seepp robust --scenes 20 --json > robust.json"))
def robust(axis: list[str] = typer.Option([], "--axis", help="an axis (repeat for several; default: all of "
                                          "robustness/params.yaml's): font, camera, light, colors, board_pose, "
                                          "letter_size, repeats, rare_letters, clutter"),
           strength: str = typer.Option(None, help="mild or strong (default: both)"),
           scenes: int = typer.Option(None, help="fresh scenes per condition (default: robustness/params.yaml's)"),
           seeds: str = typer.Option(None, help="suite: the committed suite's scenes; tuning: seeds of their own, "
                                     "where a fix is chosen (default: robustness/params.yaml's)"),
           before: Path = typer.Option(None, help="a run's JSON (--json) on the same scenes: compare scene by scene"),
           out: Path = typer.Option(OUTPUTS / "robustness", help="folder for the page (index.html), the figure and the lost scenes"),
           as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Render fresh scenes (seeds of their own) along the named axes, each at its mild and strong strength,
    and a matched control; score on each the OCR and the judge on the truth, ecsm_copy's imagined final
    board, the loop in pybullet (free plan, symbolic and imagination checks, paired), and the relative
    drop from the control. `dvc repro robustness/dvc.yaml` runs the committed suite."""
    import json

    from seepp.core.params import load_params
    from seepp.core.progress import progress_bar
    from seepp.core.workers import default_workers
    from seepp.experiments.robustness import AXES, STRENGTHS
    from seepp.experiments.robustness_compare import before_after, check_comparable
    from seepp.experiments.robustness_compare import summary_lines as compare_lines
    from seepp.experiments.robustness_suite import Models, read_options, run_suite
    from seepp.report.robustness import FIGURE, PAGE, draw_figure, summary_lines, write_page

    for name in axis:
        if name not in AXES:
            raise SeeppError(f"--axis {name!r}: no such axis; the axes: {', '.join(AXES)}")
    if strength is not None and strength not in STRENGTHS:
        raise SeeppError(f"--strength must be one of {', '.join(STRENGTHS)}, got {strength!r}")
    if scenes is not None:
        at_least(scenes, 1, "--scenes")
    writable_file(out / PAGE, "--out")
    earlier = _earlier_run(before) if before is not None else None
    options = read_options(scenes=scenes, axes=tuple(axis) or None, seeds=seeds)
    if earlier is not None:
        check_comparable(earlier, options.seeds)
    params = load_params()
    models = Models.load(model_at(VIDEO_DIR, "--video"), model_at(PLANNER_DIR, "--planner"),
                         model_at(OCR_DIR, "--ocr"), model_at(JUDGE_DIR, "--judge"), params.model)
    metrics = run_suite(models, params.data, params.render, params.split, options, params.seed, default_workers(),
                        lambda label, total: progress_bar(f"robust {label}", total, enabled=not as_json), out,
                        strengths=(strength,) if strength else STRENGTHS)
    draw_figure(metrics, out / FIGURE)
    write_page(metrics, out)
    compared = before_after(earlier, metrics) if earlier is not None else None
    if as_json:
        typer.echo(json.dumps(metrics | ({"before_after": compared} if compared else {}), indent=2))
        return
    typer.echo("\n".join(summary_lines(metrics)))
    typer.echo(f"percent of {options.scenes} scenes (loop, free plan) or of their board slots; the figure and "
               f"the lost scenes: {out / PAGE}")
    if compared:
        typer.echo(f"\nagainst {before}, on the scenes both ran (exact McNemar p):")
        typer.echo("\n".join(compare_lines(compared)))


def _earlier_run(path: Path) -> dict:
    """--before's run: a `seepp robust --json` output, or a committed metrics/robustness.json with its sidecar
    (where the seeds and the per-scene outcomes, being text, are kept)."""
    from seepp.cli.app import read_json_file
    from seepp.core.files import about_path, merge_metrics

    run, sidecar = read_json_file(path, "--before"), about_path(path)
    return merge_metrics(run, read_json_file(sidecar, "--before's sidecar")) if sidecar.is_file() else run
