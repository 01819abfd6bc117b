"""`seepp repro` and `ablate`: runs of the pipeline, in the clone or in a profile's own workspace."""

from __future__ import annotations

from pathlib import Path

import typer

from seepp.cli.app import app, example, print_table
from seepp.core.errors import SeeppError
from seepp.core.params import load_params
from seepp.core.paths import PARAMS_FILE
from seepp.core.registry import MODELS, SPLITS
from seepp.experiments.ablation import VARIANTS


def _dry_run(params: dict, arguments: list[str]) -> None:
    """What `dvc repro` (or `dvc exp run` with these -S values) would run here, a row a stage."""
    from seepp.experiments.dryrun import dvc_status, would_run
    from seepp.experiments.deps import pipeline_stages

    settings = {i + 1 for i, word in enumerate(arguments) if word in ("-S", "--set-param")}
    targets = [word for i, word in enumerate(arguments) if i not in settings and not word.startswith("-")]
    runs = would_run(Path.cwd(), params, dvc_status(Path.cwd()), targets)
    if not runs:
        typer.echo("nothing would run: every stage is up to date")
        return
    print_table(f"would run {len(runs)} of {len(pipeline_stages(Path.cwd()))} stages (nothing was run):",
                ["stage", "why"], [[run.name, "; ".join(run.reasons + [f"after {', '.join(run.after)}"] * bool(run.after))]
                                   for run in runs])


def _enter_profile_workspace(profile: str, workspace: Path | None) -> None:
    """Bring the profile's workspace up to date with this working tree and move into it."""
    import os

    from seepp.experiments.workspaces import profile_workspace, sync_workspace

    target = sync_workspace(Path.cwd(), workspace if workspace is not None else profile_workspace(profile))
    typer.echo(f"profile {profile}: runs in {target} (its own copy of this working tree)", err=True)
    os.chdir(target)


@app.command(short_help="Every model on every split, as DVC experiments.",
             epilog=example("seepp ablate --models csm,ecsm --splits random",
                            "seepp ablate --models ecsm_copy,ecsm --splits random --train-seeds 1,2",
                            "seepp ablate --models ecsm_copy --splits unseen --variants other_fonts"))
def ablate(models: str = typer.Option(",".join(MODELS), help="video models, comma-separated"),
           splits: str = typer.Option(",".join(SPLITS), help="splits, comma-separated"),
           modes: str = typer.Option("keyframe", help="keyframe and/or dense, comma-separated"),
           profile: str = typer.Option(None, help="a profile in profiles/ under every experiment (e.g. ci)"),
           train_seeds: str = typer.Option(None, help="training seeds, comma-separated, each a run of its own "
                                                      "(NAME-seedN); default: the pipeline's seed alone"),
           variants: str = typer.Option(None, help="ecsm_copy's strict zero-shot variants, comma-separated, each a "
                                                   f"run of its own (NAME-VARIANT; {', '.join(VARIANTS)}); "
                                                   "default: the model as it is"),
           jobs: int = typer.Option(1, help="experiments run at once, each with its share of the cores for torch"),
           run: bool = typer.Option(True, help="--no-run: only save the finished experiments of these names")):
    """Every model on every split as DVC experiments: queue them, run the queue, save each run's results under
    reports/runs/, then run the report stage. The combination the workspace already has is left to `dvc repro`.
    With --profile, all of it happens in the profile's workspace (as `seepp repro --profile`)."""
    from seepp.experiments import profiles
    from seepp.experiments.ablation import combinations, report_stage, run_name, run_queue, save_runs

    profile_arguments = profiles.set_arguments(profile) if profile is not None else []  # a bad name: refused first
    if profile is not None:
        _enter_profile_workspace(profile, None)
    params = load_params(PARAMS_FILE)
    own = run_name(params.model, params.split, params.video.mode, params.train_seed)
    draws = [None]
    if train_seeds:
        try:
            draws = [int(seed) for seed in train_seeds.split(",")]
        except ValueError:
            raise SeeppError(f"--train-seeds {train_seeds!r}: whole numbers, comma-separated (e.g. 1,2)") from None
        if any(seed < 0 for seed in draws):
            raise SeeppError(f"--train-seeds {train_seeds!r}: each at least 0")
    runs = combinations(*(value.split(",") for value in (models, splits, modes)), draws,
                        variants.split(",") if variants else [None], params.data.unseen_letters)
    if profile is None:
        runs = [(name, arguments) for name, arguments in runs if name != own]
    if not runs:
        raise SeeppError(f"nothing to run: {own} is the workspace's own run (`dvc repro`)")
    if run:
        run_queue(Path.cwd(), runs, profile_arguments, jobs, typer.echo)
    failed = save_runs(Path.cwd(), [name for name, _ in runs], typer.echo)
    report_stage(Path.cwd(), typer.echo)
    if failed:
        raise SeeppError(f"experiments that did not finish: {', '.join(failed)} (`dvc queue logs NAME` says why)")


@app.command(short_help="Re-read saved runs with this clone's judge and OCR, retraining nothing.",
             epilog=example("seepp rejudge --runs csm-random,ecsm_copy-unseen"))
def rejudge(runs: str = typer.Option(None, help="saved runs (reports/runs/NAME), comma-separated; default: all")):
    """Each run `seepp ablate` saved, read again by this clone's readers (the judge, the OCR): its own models
    (from the DVC cache or remote/) in a scratch workspace with this clone's code, data and readers, where
    `evaluate` and `spell` alone run again; then the report stage. A run whose models are kept nowhere is
    refused (`seepp ablate` retrains it)."""
    from seepp.core.paths import RUNS_DIR
    from seepp.experiments.ablation import report_stage
    from seepp.experiments.rejudge import rejudge_run

    saved = sorted(p.name for p in (Path.cwd() / RUNS_DIR).glob("*") if (p / "dvc.lock").is_file())
    names = runs.split(",") if runs else saved
    unknown = [name for name in names if name not in saved]
    if unknown or not names:
        raise SeeppError(f"no saved run {', '.join(unknown) or '(none here)'} in {RUNS_DIR}/; saved: {', '.join(saved) or 'none'}")
    for name in names:
        rejudge_run(Path.cwd(), name, lambda line: typer.echo(line, err=True))
        typer.echo(f"{RUNS_DIR / name}: read again by this clone's readers")
    report_stage(Path.cwd(), typer.echo)


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
             short_help="Run the DVC pipeline, a profile's params checked first.",
             epilog=example("seepp repro",
                            "seepp repro planner_train",
                            "seepp repro --profile ci   (runs in outputs/profiles/ci/)",
                            "seepp repro --dry -S model=csm   (what that experiment would run)"))
def repro(ctx: typer.Context, profile: str = typer.Option(None, help="a profile in profiles/ (e.g. ci, paper)"),
          workspace: Path = typer.Option(None, help="with --profile: where it runs (default: outputs/profiles/NAME)"),
          dry: bool = typer.Option(False, "--dry", help="say which stages would run and why, run none (-S allowed)")):
    """Run the DVC pipeline: `dvc repro` here, or, with a profile, `dvc exp run -S ...` with its overrides in
    a workspace of its own (a copy of this working tree, brought up to date first), so the default run's
    results here are never written over. The params the run would have (the profile's and any `-S
    key=value` applied) are checked first, before DVC checks anything out."""
    from seepp.core.params import check_params, read_params_file
    from seepp.experiments import profiles
    from seepp.experiments.ablation import dvc_environment
    from seepp.experiments.profiles import with_set_arguments
    from seepp.experiments.running import run_stopping_together

    if workspace is not None and profile is None:
        raise SeeppError("--workspace is where a profile runs: give --profile too (`dvc repro` runs here)")
    arguments = (profiles.set_arguments(profile) if profile is not None else []) + ctx.args
    check_params(with_set_arguments(read_params_file(PARAMS_FILE), arguments))
    if profile is not None:
        _enter_profile_workspace(profile, workspace)
    if dry:
        return _dry_run(with_set_arguments(read_params_file(PARAMS_FILE), arguments), arguments)
    command = ["dvc", "exp", "run", *arguments] if profile is not None else ["dvc", "repro", *ctx.args]
    typer.echo("$ " + " ".join(command), err=True)
    code = run_stopping_together(command, dvc_environment(), lambda line: typer.echo(line, err=True))
    if code:
        raise SeeppError(f"{command[0]} {command[1]} failed (exit {code})")
