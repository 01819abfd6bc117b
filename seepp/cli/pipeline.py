"""`seepp report`, `exps`, `validate`, `check`, `docs`, `pull`, `bundle`, `deps`: results, CI's gate, the models, the stages' deps."""

from __future__ import annotations

from pathlib import Path

import typer

from seepp.cli.app import app, at_least, example, output_width, print_table, writable_file, writable_folder
from seepp.core.errors import SeeppError
from seepp.core.params import load_params
from seepp.core.paths import (FIGURES_DIR, JUDGE_DIR, OCR_DIR, PLANNER_DIR, SIDES_DIR, TABLES,
                              VIDEO_DIR)
from seepp.core.registry import SPLITS
from seepp.experiments.gate import BASELINE, FLOORS
from seepp.experiments.validation import TUNABLE


@app.command(short_help="The paper's tables, figures and gallery from every run.",
             epilog=example("seepp report --out outputs/tables.md"))
def report(out: Path = typer.Option(TABLES, help="markdown file to write"),
           figures: Path = typer.Option(FIGURES_DIR, help="folder for the figures")):
    """The paper's tables with every evaluated run (workspace, DVC experiments, saved ablation runs) beside the
    paper's rows, its Figs. 3, 4 and 5, and reports/gallery.html."""
    from seepp.report.report import write_report

    writable_file(out, "--out", ".md")
    writable_folder(figures, "--figures")
    runs = write_report(Path.cwd(), out, figures)
    typer.echo(f"{out}: {len(runs)} evaluated run(s)" + ("" if runs else " (run `dvc repro evaluate` first)"))


def _cell(value, form: str = "", paired=None) -> str:
    if value is None:
        return "-"
    text = format(value, form) if isinstance(value, float) else str(value)
    return text + (f" ({format(paired, form)})" if isinstance(paired, float) else "")


@app.command(short_help="Every evaluated run's headline numbers, a row each.",
             epilog=example("seepp exps --all", "seepp exps --restore   (then: dvc exp show)"))
def exps(as_json: bool = typer.Option(False, "--json", help="print JSON"),
         every: bool = typer.Option(False, "--all", help="also runs at other params than the workspace's"),
         restore: bool = typer.Option(False, "--restore", help="make each run saved in reports/runs/ a DVC "
                                                               "experiment of HEAD again, then list")):
    """Every evaluated run (the workspace, DVC experiments, saved ablation runs) in one table a terminal
    can show: SSIM beside copying the initial frame, the final board's letter & color read by the
    independent judge and by the OCR (the loop's reader), what it trained on, its held-out error, how
    often its imagination-checked plans spelled the word in pybullet (`--json`: a few numbers more)."""
    import json

    from seepp.report.runs import gather_runs, headline

    if restore:
        from seepp.experiments.ablation import restore_runs

        restored = restore_runs(Path.cwd(), lambda line: typer.echo(line, err=True))
        typer.echo(f"{len(restored)} saved run(s) restored as DVC experiments: `dvc exp show` lists them", err=True)
    rows = [headline(run) for run in gather_runs(Path.cwd(), comparable_only=not every)]
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    if not rows:
        raise SeeppError("no evaluated run here (`dvc repro evaluate`, or `seepp ablate`)")
    headers = ["run", "model", "split", "SSIM", "judge L&C %", "OCR L&C %", "trained on", "held-out MSE", "spelled %"]
    table = [[row["run"], row["model"] + ("" if row["mode"] == "keyframe" else f" ({row['mode']})"), row["split"],
              _cell(row["ssim"], ".3f", row["copy_initial_ssim"]), _cell(row["judge_both"], ".2f"),
              _cell(row["ocr_both"], ".2f"), _cell(row["train_videos"]),
              _cell(row["held_out_imagined_mse"], ".5f", row["held_out_copy_initial_mse"]),
              _cell(row["spelled_imagination_checked"], ".1f", row["spelled_free_plan"])] for row in rows]
    print_table("evaluated runs" + ("" if every else " at the workspace's params (--all: every run)"), headers, table,
                right=tuple(headers[3:]),
                note="In brackets: copying the initial frame. L&C: letter & color on the final keyframe against the "
                     "plan, the constrained planner feeding it, read by the independent judge (-: not re-judged) and "
                     "by the OCR (the loop's reader). Trained on: training videos (held-out ones apart). Spelled: the "
                     "`spell` stage's imagination-checked plans spelling the word in pybullet (the free plan alone).")


def _ui_ready(address: str, exited) -> bool:
    """Wait until MLflow's UI answers, then send it one GraphQL query (the first imports mlflow.server.auth);
    False if the server exits first."""
    import time
    import urllib.request

    while exited() is None:
        try:
            urllib.request.urlopen(f"{address}/health", timeout=2)
        except OSError:
            time.sleep(0.3)
            continue
        query = urllib.request.Request(f"{address}/graphql", data=b'{"query": "query { __typename }"}',
                                       headers={"Content-Type": "application/json"})
        try:
            urllib.request.urlopen(query, timeout=30)
        except OSError:  # an MLflow without GraphQL: nothing to warm up
            pass
        return True
    return False


@app.command(short_help="MLflow's UI on this project's runs (the address of their list).",
             epilog=example("seepp ui", "seepp ui --port 5001"))
def ui(port: int = typer.Option(5000, help="the port on 127.0.0.1 to serve it on")):
    """Serve MLflow's UI on the project's store (mlflow.db beside dvc.yaml, or $SEEPP_MLFLOW_URI) and print
    the address of the seepp experiment's runs once it answers: the UI's front page opens on GenAI's
    overview, which this project has nothing for. Ctrl-C stops it."""
    import signal
    import subprocess
    import sys

    from seepp.core.tracking import EXPERIMENT, open_store, tracking_uri
    from seepp.core.workers import die_with_parent

    at_least(port, 1, "--port", 65535)
    uri = tracking_uri()
    if uri.startswith("sqlite:///") and not Path(uri[len("sqlite:///"):]).is_file():
        raise SeeppError(f"no MLflow store at {uri[len('sqlite:///'):]}: run a stage first (`dvc repro`)")
    from mlflow.tracking import MlflowClient

    open_store()  # a store copied or moved with its mlruns/ serves its own artifacts
    experiment = MlflowClient(uri).get_experiment_by_name(EXPERIMENT)
    if experiment is None:
        raise SeeppError(f"the store {uri} has no {EXPERIMENT} experiment: run a stage first (`dvc repro`)")
    # one worker, warmed up before the address is printed: MLflow 3.18's first requests race on importing
    # mlflow.server.auth, and its assistant endpoints answer 500 while they do. Without Flask-WTF (mlflow[auth])
    # that import fails, so every GraphQL request retries it and reopens the race.
    server = subprocess.Popen([sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", uri, "--host",
                               "127.0.0.1", "--port", str(port), "--workers", "1"],
                              preexec_fn=lambda: die_with_parent(signal.SIGTERM))  # killed, this takes it along
    try:
        if not _ui_ready(f"http://127.0.0.1:{port}", server.poll):
            raise SeeppError(f"mlflow ui stopped (exit {server.poll()}); is port {port} taken? (`seepp ui --port N`)")
        typer.echo(f"runs: http://127.0.0.1:{port}/#/experiments/{experiment.experiment_id}/runs", err=True)
        server.wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.terminate()
        server.wait()


@app.command(short_help="The video model on its split's validation side: choose here.",
             epilog=example("seepp validate --split unseen",
                            "seepp validate --videos 100 --set ANGLE_VIEWS=6 --set FOREIGN_INK=0.3"))
def validate(videos: int = typer.Option(None, help="the first N validation videos (default: all)"),
             split: str = typer.Option(None, help="the validation side of this split (default: the workspace's; "
                                       "the unseen one's words hold F, J, Q and X)"),
             samples: int = typer.Option(1, help="z samples per video"),
             sets: list[str] = typer.Option([], "--set", help="NAME=VALUE: an ecsm_copy imagining constant, for "
                                            f"this run only ({', '.join(TUNABLE)})"),
             as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """The workspace's video model imagines its split's validation videos (never a training or test scene) as
    the evaluate stage imagines the test ones: the constrained planner's plans, the final board read by the
    independent judge and by the OCR, the judge's ceiling on the true board. Every choice (a constant, an
    epoch, a threshold) is made here; the test side is read by `evaluate` alone, to report."""
    import json

    from seepp.core.workers import default_workers
    from seepp.experiments.validation import parse_sets
    from seepp.experiments.validation import validate as run_validation

    if videos is not None:
        at_least(videos, 1, "--videos")
    at_least(samples, 1, "--samples", 16)
    chosen = parse_sets(sets)
    if split is not None and split not in SPLITS:
        raise SeeppError(f"--split must be one of {', '.join(SPLITS)}, got {split!r}")
    params = load_params()
    result = run_validation(params, SIDES_DIR, VIDEO_DIR, PLANNER_DIR, OCR_DIR, JUDGE_DIR, videos, samples, chosen,
                            default_workers(), show_progress=not as_json, split=split)
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    typer.echo(f"{result['model']} on {result['side']} ({result['videos']} videos, {samples} sample"
               f"{'s' * (samples > 1)}{', ' + ', '.join(f'{k}={v}' for k, v in chosen.items()) if chosen else ''})")
    rows = [[name, f"{reading['both']:.2f}", str(reading["slots"])] for name, reading in
            (("judge", result["judge_final_board"]), ("judge on the true board", result["judge_ceiling"]),
             ("OCR", result["ocr_final_board"]))]
    print_table("final board, letter & color", ["read by", "%", "slots"], rows, right=("%", "slots"))
    typer.echo(f"videos the judge reads a slot wrong in: {', '.join(result['judge_missed']) or 'none'}")


@app.command(short_help="CI's gate: what moved, the rules, dvc.lock against code.",
             epilog=example("seepp check --run /tmp/ci-run --all"))
def check(update: bool = typer.Option(False, "--update", help="write the baseline from the metrics on disk instead"),
          baseline: Path = typer.Option(BASELINE, help="the committed baseline"),
          floors: Path = typer.Option(FLOORS, help="the rules: exact values, floors, tolerances"),
          run: Path = typer.Option(None, help="where the ci run's metrics are (default: here; `./dev.sh test` "
                                   "runs it in a scratch copy)"),
          every: bool = typer.Option(False, "--all", help="list every metric that moved, not a line per file")):
    """CI's gate, after `seepp repro --profile ci`: what moved against the committed baseline; the rules of
    .ci/floors.yaml (the dataset's hash, learning floors, tolerances, the committed results' floors); and the
    committed dvc.lock against the committed code. Exit 2 when anything is broken."""
    import textwrap

    from seepp.experiments.gate import check as run_check
    from seepp.experiments.gate import moved_summary, write_baseline

    if update:
        written = write_baseline(Path.cwd(), baseline, run)
        typer.echo(f"{baseline}: {sum(map(len, written['metrics'].values()))} metrics at {written['commit'][:10]}")
        return
    moved, broken = run_check(Path.cwd(), baseline, floors, run)
    if moved and every:
        print_table(f"metrics that moved against {baseline}", ["file", "metric", "baseline", "now", "change"],
                    [[row["file"], row["key"], *("-" if row[k] is None else str(row[k])
                                                 for k in ("old", "new", "change"))] for row in moved],
                    right=("baseline", "now", "change"))
    elif moved:
        typer.echo(f"{len(moved)} metrics moved against {baseline} (`--all` lists each):")
        for line in moved_summary(moved):
            typer.echo(textwrap.fill(line, output_width(), initial_indent="  ", subsequent_indent="    "))
    else:
        typer.echo(f"no metric moved against {baseline}")
    for line in broken:
        typer.echo(line, err=True)
    if broken:
        raise SeeppError(f"{len(broken)} rule(s) broken (the lines above; rules in {floors})")
    typer.echo(f"every rule holds ({floors}) and the committed dvc.lock matches the committed code")


@app.command(short_help="Rewrite the docs' tables from metrics/tables.md.",
             epilog=example("seepp docs --check"))
def docs(check: bool = typer.Option(False, "--check", help="only say which documents are stale (exit 2 if any)")):
    """Rewrite the tables of README.md and docs/*.md that are generated from metrics/tables.md.

    Example: `dvc repro report && seepp docs`, then commit metrics/tables.md with the documents."""
    from seepp.report.docs import refresh

    stale = refresh(Path.cwd(), write=not check)
    if check and stale:
        raise SeeppError(f"stale tables in {', '.join(map(str, stale))}: run `seepp docs`")
    typer.echo(f"rewrote {', '.join(map(str, stale))}" if stale else "every generated table matches metrics/tables.md")


@app.command(short_help="The default run's trained models, from remote/ (offline).",
             epilog=example("seepp pull", "seepp spell \"Spell the word QUIZ\" --seed 2"))
def pull():
    """Fetch the default run's trained models (planner, OCR, judge, text encoder, video model: about 31 MB)
    from remote/, the DVC remote kept in the repository, into models/, each file's md5 checked by DVC against
    dvc.lock: a fresh clone plans, imagines and spells in minutes, without an hour of training. The MLflow runs
    that trained them come too (remote/runs.json.gz), into this clone's store, the models registered."""
    from seepp.experiments.bundle import pull as pull_models
    from seepp.experiments.bundled_runs import import_runs

    stages = pull_models(Path.cwd())
    typer.echo(f"models/ holds the outputs of {', '.join(stages)} as dvc.lock names them")
    imported = import_runs(Path.cwd())
    if imported:
        typer.echo(f"MLflow: the {imported} runs that made them, the models registered (`seepp ui`)")


@app.command(short_help="Write the workspace's models into remote/ (then commit it).",
             epilog=example("seepp bundle && git add remote dvc.lock"))
def bundle():
    """After a retraining on the default profile or an ablation: push the models dvc.lock names to remote/, and
    each saved run's own models (reports/runs/, so `seepp rejudge` re-reads it without retraining), and remove
    the objects there none of them names; beside them, the MLflow runs that made the workspace's models
    (remote/runs.json.gz). Commit remote/ with dvc.lock."""
    from seepp.experiments.bundle import bundle as bundle_models
    from seepp.experiments.bundled_runs import RUNS_FILE, export_runs

    done = bundle_models(Path.cwd())
    typer.echo(f"remote/: {done['objects']} objects for {', '.join(done['stages'])} and the saved runs; "
               f"{done['removed']} removed")
    if done["runs_without_models"]:
        typer.echo(f"saved runs whose models are not in this clone's cache (re-reading them retrains them): "
                   f"{', '.join(done['runs_without_models'])}", err=True)
    typer.echo(f"{RUNS_FILE}: the {export_runs(Path.cwd())} MLflow runs that made them (with `seepp pull`, they travel)")


@app.command(short_help="Each stage's code deps in dvc.yaml against its imports.",
             epilog=example("seepp deps --write"))
def deps(write: bool = typer.Option(False, "--write", help="rewrite dvc.yaml's code deps instead of listing "
                                    "the differences")):
    """Each stage's code deps in dvc.yaml against the files its script imports (so a change re-runs exactly the
    stages that run it). Exit 2 while they differ, unless --write rewrote them.

    Example: after adding an import to seepp/video/train.py, `seepp deps --write`, then commit dvc.yaml."""
    from seepp.experiments.deps import mismatches, write_deps

    if write:
        changed = write_deps(Path.cwd())
        typer.echo(f"dvc.yaml: code deps of {', '.join(changed)} rewritten" if changed else "dvc.yaml: up to date")
        return
    wrong = mismatches(Path.cwd())
    for stage, (missing, extra) in wrong.items():
        typer.echo(f"{stage}: " + "; ".join([*(f"imports {d}, not a dep" for d in missing),
                                              *(f"dep {d}, not imported" for d in extra)]))
    if wrong:
        raise SeeppError(f"{len(wrong)} stage(s) whose deps differ from their imports: `seepp deps --write`")
    typer.echo("dvc.yaml: every stage's code deps are the files it imports")
