"""The `seepp` app itself and what its commands share; the commands live beside it, one module per area."""

from __future__ import annotations

from pathlib import Path

import typer

from seepp.core.errors import SeeppError
from seepp.core.paths import PARAMS_FILE

HELP = {"help_option_names": ["-h", "--help"]}
app = typer.Typer(help="See-PP: language-guided cognitive planning with video prediction.", context_settings=HELP,
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)
bench_app = typer.Typer(help="Measure speed and memory.", no_args_is_help=True, context_settings=HELP)
app.add_typer(bench_app, name="bench")


def _print_version(asked: bool) -> None:
    if asked:
        from seepp import __version__

        typer.echo(f"seepp {__version__}")
        raise typer.Exit()


@app.callback()
def _options(version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                          help="print the version and exit")):
    """See-PP: language-guided cognitive planning with video prediction."""

ParamsOption = typer.Option(PARAMS_FILE, "--params", help="params file")


def video_row(video_id: str, manifests: Path) -> dict:
    """One video's manifest row; one clear line when there is no such video."""
    from seepp.data.manifest import read_videos

    videos = read_videos(manifests)
    rows = [v for v in videos.to_pylist() if v["video_id"] == video_id]
    if not rows:
        raise SeeppError(f"no video {video_id!r} in {manifests} (ids run {videos['video_id'][0]}.."
                         f"{videos['video_id'][-1]})")
    return rows[0]
