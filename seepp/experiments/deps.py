"""Each DVC stage's code deps are exactly the files its script imports, found by reading the imports.

A stage that names whole folders re-runs on a docstring fix anywhere in them; one that names
too few files misses a change. `code_deps` follows every `import` of the stage's script, at
the top or inside a function (a lazy import still runs), through the package, so dvc.yaml can
say file by file what a change re-runs: `seepp deps --write` rewrites its code deps, and
tests/test_layout.py fails while they differ.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import yaml

CODE_ROOTS = ("seepp/", "stages/")  # deps in git; the rest (data/, models/, metrics/) are other stages' outs
VERSION_ONLY = "seepp/__init__.py"  # the package's version string: not a dependency of any result
# params.yaml's schema: what a stage reads of it are the values there, which DVC tracks key by key (each
# stage's `params:`), so adding an option re-runs the stages that read its section, not every stage. It stays
# a dep of the scripts whose results its code decides: the params stage (its checks) and the video training
# (VideoParams.run_epochs). tests/test_params.py holds params.yaml to every option's default and the schema's
# classes to fields, checks and that one property, so no other result can hang on its code.
SCHEMA = "seepp/core/params.py"
SCHEMA_LOGIC = ("stages/params.py", "stages/train.py")


def module_file(root: Path, name: str) -> Path | None:
    path = root.joinpath(*name.split("."))
    if (path / "__init__.py").is_file():
        return path / "__init__.py"
    return path.with_suffix(".py") if path.with_suffix(".py").is_file() else None


def imported_names(path: Path) -> set[str]:
    """Every module `path` imports, at the top or inside a function."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names |= {node.module} | {f"{node.module}.{alias.name}" for alias in node.names}
    return names


def package_files(root: Path, path: Path) -> set[Path]:
    """The files of seepp that `path` imports directly (with the packages' __init__ on the way)."""
    files = set()
    for name in imported_names(path):
        parts = name.split(".")
        if parts[0] == "seepp":
            files |= {f for i in range(1, len(parts) + 1) if (f := module_file(root, ".".join(parts[:i])))}
    return files


def closure(root: Path, script: Path) -> set[Path]:
    """`script` and every file of seepp it imports, directly or through another."""
    seen, todo = set(), [script]
    while todo:
        path = todo.pop()
        if path not in seen:
            seen.add(path)
            todo += package_files(root, path)
    return seen


PIPELINE = "dvc.yaml"  # the default `dvc repro`
# Pipelines run by name only (`dvc repro robustness/dvc.yaml`), their paths the repository's (wdir ..)
OWN_PIPELINES = ("robustness/dvc.yaml",)


def pipeline_stages(root: Path, pipeline: str = PIPELINE) -> dict[str, dict]:
    """A pipeline file's stages by name, in pipeline order."""
    return yaml.safe_load((root / pipeline).read_text())["stages"] or {}


def pipelines(root: Path) -> list[str]:
    """The pipeline files whose code deps are kept: dvc.yaml, and those of OWN_PIPELINES present."""
    return [PIPELINE, *(p for p in OWN_PIPELINES if (root / p).is_file())]


OUTPUT_KINDS = ("outs", "metrics", "plots")  # every way dvc.yaml names what a stage writes


def output_paths(stage: dict, kinds: tuple[str, ...] = ("outs",)) -> list[str]:
    """A dvc.yaml stage's paths under `kinds` (outs, metrics), each entry bare or with its options."""
    return [str(next(iter(entry)) if isinstance(entry, dict) else entry)
            for kind in kinds for entry in stage.get(kind, [])]


def stage_script(stage: dict) -> str:
    return stage["cmd"].removeprefix("python -m ").replace(".", "/") + ".py"


def code_deps(root: Path, stage: dict) -> list[str]:
    """The code a stage runs, as dvc.yaml names it: its script first, then seepp's files in order."""
    script = stage_script(stage)
    files = {p.relative_to(root).as_posix() for p in closure(root, root / script)} - {script, VERSION_ONLY}
    if script not in SCHEMA_LOGIC:
        files.discard(SCHEMA)
    return [script, *sorted(files)]


def mismatches(root: Path) -> dict[str, tuple[list[str], list[str]]]:
    """stage -> (code it imports that its pipeline file leaves out, code named there that it does not import)."""
    wrong = {}
    for pipeline in pipelines(root):
        for name, stage in pipeline_stages(root, pipeline).items():
            named = [d for d in stage.get("deps", []) if d.startswith(CODE_ROOTS)]
            wanted = code_deps(root, stage)
            if named != wanted:
                wrong[name] = ([d for d in wanted if d not in named], [d for d in named if d not in wanted])
    return wrong


def write_deps(root: Path) -> list[str]:
    """Rewrite each stage's code deps in every pipeline file from its imports (other deps and comments
    kept); returns the stages changed."""
    return [stage for pipeline in pipelines(root) for stage in _write_deps(root, pipeline)]


def _write_deps(root: Path, pipeline: str) -> list[str]:
    stages = pipeline_stages(root, pipeline)
    lines, out, stage, in_deps, changed = (root / pipeline).read_text().splitlines(), [], None, False, []
    for line in lines:
        if m := re.fullmatch(r"  (\w+):(?:\s+#.*)?", line):
            stage, in_deps = m.group(1), False
        elif stage and line == "    deps:":
            in_deps = True
            out.append(line)
            wanted = code_deps(root, stages[stage])
            out += [f"      - {d}" for d in wanted]
            if [d for d in stages[stage]["deps"] if d.startswith(CODE_ROOTS)] != wanted:
                changed.append(stage)
            continue
        elif in_deps and not line.startswith("      - "):
            in_deps = False
        if in_deps and line.removeprefix("      - ").startswith(CODE_ROOTS):
            continue
        out.append(line)
    (root / pipeline).write_text("\n".join(out) + "\n")
    return changed
