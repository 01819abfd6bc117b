"""The `seepp` app itself and what its commands share; the commands live beside it, one module per area."""

from __future__ import annotations

from pathlib import Path

import typer

from seepp.core.errors import SeeppError
from seepp.core.paths import PARAMS_FILE

HELP = {"help_option_names": ["-h", "--help"]}
app = typer.Typer(help="See-PP: language-guided cognitive planning with video prediction.", context_settings=HELP,
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None)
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


def video_id_of(text: str) -> str:
    """A video id as typed, checked for its shape before it names a file or a row (ids are like v00007)."""
    import re

    if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", text):
        raise SeeppError(f"no video {text!r}: a video id is letters, digits, - and _ (like v00007)")
    return text


def video_row(video_id: str, manifests: Path, columns: list[str] | None = None) -> dict:
    """One video's manifest row (or those columns of it); one clear line when there is no such video."""
    from seepp.data.manifest import read_videos

    videos = read_videos(manifests, ["video_id", *(columns or [])] if columns else None)
    rows = [v for v in videos.to_pylist() if v["video_id"] == video_id]
    if not rows:
        raise SeeppError(f"no video {video_id!r} in {manifests} (ids run {videos['video_id'][0]}.."
                         f"{videos['video_id'][-1]})")
    return rows[0]


OUTPUTS = Path("outputs")  # where commands write what they make unless told otherwise (ignored by git)


def writable_file(path: Path, what: str, suffix: str | None = None) -> Path:
    """An output file's folder made and tried before any work: a read-only or impossible path is one
    line now, not a traceback after the work (or after half the outputs are written)."""
    if suffix and path.suffix.lower() != suffix:
        raise SeeppError(f"{what} {path}: the output is a {suffix[1:].upper()} (name it {suffix})")
    writable_folder(path.parent, what)
    if path.is_dir():
        raise SeeppError(f"{what} {path} is a folder")
    return path


def read_json_file(path: Path, what: str):
    """A JSON file given as input, or one line saying why it cannot be read."""
    import json

    try:
        return json.loads(Path(path).read_text())
    except OSError as error:
        raise SeeppError(f"{what} {path}: cannot read it ({error.strerror or type(error).__name__})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise SeeppError(f"{what} {path}: not JSON ({error})") from None


def writable_folder(folder: Path, what: str) -> Path:
    import tempfile

    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise SeeppError(f"{what}: cannot write into {folder} ({error.strerror or type(error).__name__})") from None
    return folder


def at_least(value: int, least: int, option: str, most: int | None = None) -> int:
    """An integer option within its bounds, or one line naming them."""
    if value < least or (most is not None and value > most):
        bound = f"from {least} to {most}" if most is not None else f"at least {least}"
        raise SeeppError(f"{option} must be {bound}, got {value}")
    return value


def task_of(text: str) -> tuple[str, str]:
    """(the task in the grammar's words, its word) from what a user types: the task itself, in any
    case ("spell the word mate"), or the bare word ("mate")."""
    import re

    from seepp.core.grammar import parse_task

    typed = " ".join(text.split())
    match = re.fullmatch(r"(?:spell the word )?([A-Za-z0-9]+)", typed, flags=re.IGNORECASE)
    task = f"Spell the word {match[1].upper()}" if match else typed
    return task, parse_task(task)


def found(path: Path, option: str) -> Path:
    """A default input path that is missing outside the repository says so (not that data is missing)."""
    if not path.exists() and not path.is_absolute() and not Path("dvc.yaml").is_file():
        raise SeeppError(f"{path} is relative to the See-PP repository, and {Path.cwd()} is not one (no dvc.yaml): "
                         f"run seepp there, or give {option}")
    return path


def model_at(path: Path, option: str) -> Path:
    """A model folder about to load: `found`, and a workspace's missing default model says how to get it in
    a minute and how to train it."""
    found(path, option)
    if not path.exists() and not path.is_absolute() and path.parts[:1] == ("models",):
        from seepp.experiments.bundle import producing_stage

        stage = producing_stage(Path.cwd(), path)
        train = f"`dvc repro {stage}` trains it" if stage else "`dvc repro` trains them"
        raise SeeppError(f"no trained model in {path}: `seepp pull` fetches the default run's models (a minute, "
                         f"offline); {train} (with the data it needs, about an hour on 2 cores)")
    return path


def note_small_models() -> None:
    """One line on stderr when this workspace's params (so its models) are the ci profile's: seconds of
    training on 24 videos, so poor plans and imagined frames are expected, not a bug."""
    import sys

    from seepp.experiments.profiles import profile_of

    from seepp.core.params import check_params, read_params_file

    if not PARAMS_FILE.is_file():
        return  # outside the repository: nothing to say
    params = read_params_file(PARAMS_FILE)  # a broken params.yaml is an error here as in every stage
    check_params(params)
    if profile_of(params) == "ci":
        print("note: params.yaml is the ci profile's, so the models here are ci-sized (seconds of training on "
              "24 videos): `dvc repro` trains the default ones", file=sys.stderr)


def example(*commands: str) -> str:
    """A command's help epilog: its examples, kept as written (click's \\b: no re-wrapping); a line that starts
    with a space goes on the command above it."""
    several = sum(not line.startswith(" ") for line in commands) > 1
    return "\b\nExample" + "s" * several + ":\n" + "\n".join(f"  {line}" for line in commands)


def output_width() -> int:
    """$COLUMNS, else the terminal's columns, else 80 (a pipe, a CI log)."""
    import shutil

    return shutil.get_terminal_size((80, 24)).columns


def print_table(title: str, headers: list[str], rows: list[list[str]], right: tuple[str, ...] = (),
                note: str | None = None, width: int | None = None) -> None:
    """Plain text within `width` (default: `output_width()`): aligned columns where they fit, else one block
    per row (its first cell, then `header: cell` a line), so nothing is cut to an ellipsis."""
    import textwrap

    width = width or output_width()
    sizes = [max([len(header), *(len(row[i]) for row in rows)]) for i, header in enumerate(headers)]
    lines = textwrap.wrap(title, width)
    if sum(sizes) + 2 * (len(sizes) - 1) <= width:
        def line(cells):
            return "  ".join(cell.rjust(size) if header in right else cell.ljust(size)
                             for cell, size, header in zip(cells, sizes, headers)).rstrip()

        lines += [line(headers), line(["-" * size for size in sizes]), *map(line, rows)]
    else:
        label = max(map(len, headers[1:]))
        for row in rows:
            lines += ["", *textwrap.wrap(f"{headers[0]}: {row[0]}", width)]
            lines += [textwrap.fill(f"  {header.ljust(label)}  {cell}", width, subsequent_indent=" " * (label + 4))
                      for header, cell in zip(headers[1:], row[1:])]
    if note:
        lines += [""] + textwrap.wrap(note, width)
    typer.echo("\n".join(lines))
