"""The package's layout is its architecture: each folder a layer that imports only the layers
below it, the base free of torch and pybullet, and every DVC stage's deps covering the code
its script imports (so what a change re-runs can be read off dvc.yaml, and never drifts)."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
# Bottom to top; a folder may import its own modules and those of lower layers. Folders that
# share a layer (the model families) may not import each other.
LAYERS = (("core",), ("sim",), ("data",), ("nn",), ("planner", "ocr", "text"), ("video",), ("evaluation",),
          ("agent",), ("report",), ("experiments",), ("cli",))
RANK = {folder: rank for rank, layer in enumerate(LAYERS) for folder in layer}


def module_file(name: str) -> Path | None:
    path = ROOT.joinpath(*name.split("."))
    if (path / "__init__.py").is_file():
        return path / "__init__.py"
    return path.with_suffix(".py") if path.with_suffix(".py").is_file() else None


def imported_names(path: Path) -> set[str]:
    """Every module `path` imports, at the top or inside a function (a lazy import still runs)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names |= {node.module} | {f"{node.module}.{alias.name}" for alias in node.names}
    return names


def seepp_files(path: Path) -> set[Path]:
    """The files of seepp that `path` imports directly (with the packages' __init__ on the way)."""
    files = set()
    for name in imported_names(path):
        parts = name.split(".")
        if parts[0] == "seepp":
            files |= {f for i in range(1, len(parts) + 1) if (f := module_file(".".join(parts[:i])))}
    return files


def closure(script: Path) -> set[Path]:
    seen, todo = set(), [script]
    while todo:
        path = todo.pop()
        if path not in seen:
            seen.add(path)
            todo += seepp_files(path)
    return seen


def layer_of(path: Path) -> str | None:
    parts = path.relative_to(ROOT / "seepp").parts
    return parts[0] if len(parts) > 1 else None


def test_every_folder_is_a_layer():
    folders = {p.name for p in (ROOT / "seepp").iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders == set(RANK), "a new folder of seepp needs its place in LAYERS (and in README's Layout)"
    assert {p.name for p in (ROOT / "seepp").glob("*.py")} == {"__init__.py"}, "modules live in a layer's folder"


def test_no_layer_imports_one_above_it_or_beside_it():
    wrong = []
    for path in sorted((ROOT / "seepp").rglob("*.py")):
        own = layer_of(path)
        for target in seepp_files(path):
            other = layer_of(target)
            if own and other and other != own and RANK[other] >= RANK[own]:
                wrong.append(f"{path.relative_to(ROOT)} imports {target.relative_to(ROOT)}")
    assert not wrong, "\n".join(wrong)


def test_only_sim_imports_pybullet_and_the_base_has_no_torch():
    for path in sorted((ROOT / "seepp").rglob("*.py")):
        names = {n.split(".")[0] for n in imported_names(path)}
        if layer_of(path) != "sim":
            assert "pybullet" not in names and "pybullet_utils" not in names, path
        if layer_of(path) == "core":
            assert not names & {"torch", "pybullet", "transformers", "open_clip"}, path
    # and at run time: importing every module of the base loads neither
    modules = [f"seepp.core.{p.stem}" for p in (ROOT / "seepp" / "core").glob("*.py") if p.stem != "__init__"]
    probe = (f"import sys; import {', '.join(modules)}; "
             "print(sorted(m for m in ('torch', 'pybullet') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


def test_each_stage_depends_on_every_file_its_script_imports():
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    for name, stage in stages.items():
        module = stage["cmd"].removeprefix("python -m ").replace(".", "/") + ".py"
        deps = [ROOT / d for d in stage["deps"]]
        assert ROOT / module in deps, f"{name}: its script {module} is not a dep"
        for path in closure(ROOT / module):
            if path == ROOT / "seepp" / "__init__.py":  # the version string only
                continue
            assert any(path == d or d in path.parents for d in deps), \
                f"stage {name} imports {path.relative_to(ROOT)} but dvc.yaml's deps leave it out"
        for dep in deps:  # a layer named as a dep is one the script really uses
            if dep.parent == ROOT / "seepp":
                assert any(dep in p.parents for p in closure(ROOT / module)), f"{name}: needless dep {dep.name}"


def test_the_planner_trains_without_the_simulator():
    """Moving the camera or the arm re-runs the planner's evaluation, not its 18-minute training."""
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    assert not any(d.startswith("seepp/sim") for d in stages["planner_train"]["deps"])
    assert "data/manifests/videos.parquet" in stages["planner_train"]["deps"]  # not the frames
    assert "seepp/sim" in stages["planner_eval"]["deps"]


def test_the_readme_layout_table_says_what_each_layer_re_runs():
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    rows = [line.split(" | ") for line in (ROOT / "README.md").read_text().splitlines()
            if line.startswith("| `") and line.split(" | ")[0].endswith("/`")]
    assert [row[0].strip("|` /") for row in rows] == [folder for layer in LAYERS for folder in layer]
    for row in rows:
        layer = row[0].strip("|` /")
        named = {part.strip("` |") for part in row[-1].split(",")} - {"nothing (no stage imports it)"}
        assert named == {name for name, stage in stages.items() if f"seepp/{layer}" in stage["deps"]}, layer


@pytest.mark.slow
def test_a_stage_runs_the_code_of_the_clone_it_runs_in(tmp_path):
    """The shared venv's editable install points at one clone; a stage run in another must import
    that other clone's package, as `dvc repro` runs it (`python -m stages.NAME` from the clone's root)."""
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    (clone / "params.yaml").write_text((clone / "params.yaml").read_text() + "\nno_such_key: 1\n")
    report = ("import atexit, runpy, sys\n"
              "atexit.register(lambda: print('\\n'.join(sorted(m.__file__ for m in list(sys.modules.values())"
              " if m.__name__.split('.')[0] == 'seepp' and getattr(m, '__file__', None)))))\n"
              "sys.argv = ['train']\n"
              "runpy.run_module('stages.train', run_name='__main__')\n")
    result = subprocess.run([sys.executable, "-c", report], cwd=clone, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "unknown key no_such_key" in result.stderr  # it ran, and stopped at the params
    imported = result.stdout.split()
    assert any(path.endswith("seepp/video/train.py") for path in imported)  # what the stage imports
    assert all(Path(path).is_relative_to(clone) for path in imported), imported
