"""The package's layout is its architecture: each folder a layer that imports only the layers
below it, the base free of torch and pybullet, and every DVC stage's deps covering the code
its script imports (so what a change re-runs can be read off dvc.yaml, and never drifts)."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from seepp.experiments.deps import closure, imported_names, mismatches, package_files

ROOT = Path(__file__).resolve().parents[1]
# Bottom to top; a folder may import its own modules and those of lower layers. Folders that
# share a layer (the model families) may not import each other.
LAYERS = (("core",), ("sim",), ("data",), ("nn",), ("planner", "ocr", "text"), ("video",), ("evaluation",),
          ("agent",), ("report",), ("experiments",), ("cli",))
RANK = {folder: rank for rank, layer in enumerate(LAYERS) for folder in layer}


def imports_of(path: Path) -> set[Path]:
    return package_files(ROOT, path)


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
        for target in imports_of(path):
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


def test_each_stage_depends_on_exactly_the_files_its_script_imports():
    """File by file, so a docstring fix re-runs only the stages that import the file (`seepp deps --write`)."""
    wrong = mismatches(ROOT)
    assert not wrong, "\n".join(f"{stage}: missing {missing}, needless {extra}" for stage, (missing, extra)
                                 in wrong.items()) + "\n(`seepp deps --write` rewrites dvc.yaml's code deps)"


def test_the_deps_check_sees_a_lazy_import_and_a_needless_dep(tmp_path):
    """The check itself can fail: an import inside a function is a dependency, a dep nobody imports is not."""
    (tmp_path / "stages").mkdir()
    for layer in ("core", "sim"):
        (tmp_path / "seepp" / layer).mkdir(parents=True)
        (tmp_path / "seepp" / layer / "__init__.py").write_text("")
    (tmp_path / "seepp" / "__init__.py").write_text("")
    (tmp_path / "seepp" / "core" / "a.py").write_text("def f():\n    from seepp.sim import b\n")
    (tmp_path / "seepp" / "sim" / "b.py").write_text("X = 1\n")
    (tmp_path / "seepp" / "sim" / "c.py").write_text("Y = 2\n")
    (tmp_path / "stages" / "s.py").write_text("from seepp.core.a import f\n")
    (tmp_path / "dvc.yaml").write_text("stages:\n  s:\n    cmd: python -m stages.s\n    deps:\n"
                                       "      - stages/s.py\n      - seepp/core/a.py\n      - seepp/sim/c.py\n"
                                       "      - data/x\n    outs:\n      - out\n")
    missing, extra = mismatches(tmp_path)["s"]
    assert set(missing) == {"seepp/core/__init__.py", "seepp/sim/__init__.py", "seepp/sim/b.py"}
    assert extra == ["seepp/sim/c.py"]
    from seepp.experiments.deps import write_deps
    assert write_deps(tmp_path) == ["s"] and not mismatches(tmp_path)
    assert "      - data/x" in (tmp_path / "dvc.yaml").read_text()  # the data deps stay


def test_report_loads_no_torch_and_training_targets_no_pybullet():
    """The report stage reads metrics and PNGs; the OCR's and video models' targets only project points."""
    probe = ("import sys; import seepp.report.report, seepp.data.keyframes, seepp.sim.camera; "
             "print(sorted(m for m in ('torch', 'pybullet') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    for name in ("ocr", "text_encoder", "train", "evaluate"):
        assert "seepp/sim/world.py" not in stages[name]["deps"], name


MAX_FILE_LINES, MAX_FUNCTION_LINES = 300, 60
LONG_FILES = {  # file -> why it may be longer
    "seepp/video/copy_model.py": "one nn.Module whose steps (see, pick, place, copy, fill, imagine) share its heads and "
                                 "are read top to bottom; its parts already live in copy_parts.py",
}
LONG_FUNCTIONS: dict[str, str] = {}  # "file:function" -> why it may be longer


def test_no_file_or_function_is_longer_than_a_sitting():
    """Library and stage code in files of at most ~300 lines and functions of at most ~60, bar the allowlist."""
    long = []
    for path in sorted([*(ROOT / "seepp").rglob("*.py"), *(ROOT / "stages").glob("*.py")]):
        name, source = path.relative_to(ROOT).as_posix(), path.read_text()
        if len(source.splitlines()) > MAX_FILE_LINES and name not in LONG_FILES:
            long.append(f"{name}: {len(source.splitlines())} lines")
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES and f"{name}:{node.name}" not in LONG_FUNCTIONS:
                    long.append(f"{name}: {node.name}() {lines} lines")
    assert not long, long
    for name in LONG_FILES:  # an entry that no longer needs its place leaves the list
        assert len((ROOT / name).read_text().splitlines()) > MAX_FILE_LINES, f"{name} fits now: drop it from LONG_FILES"


def test_the_planner_trains_without_the_simulator():
    """Moving the camera or the arm re-runs the planner's evaluation, not its 18-minute training."""
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    assert not any(d.startswith("seepp/sim") for d in stages["planner_train"]["deps"])
    assert "data/manifests/videos.parquet" in stages["planner_train"]["deps"]  # not the frames
    assert "seepp/sim/world.py" in stages["planner_eval"]["deps"]


def test_the_readme_layout_table_says_what_each_layer_re_runs():
    from seepp.experiments.deps import pipeline_stages, pipelines

    stages = {name: stage for pipeline in pipelines(ROOT) for name, stage in pipeline_stages(ROOT, pipeline).items()}
    rows = [line.split(" | ") for line in (ROOT / "README.md").read_text().splitlines()
            if line.startswith("| `") and line.split(" | ")[0].endswith("/`")]
    assert [row[0].strip("|` /") for row in rows] == [folder for layer in LAYERS for folder in layer]
    for row in rows:
        layer = row[0].strip("|` /")
        named = {part.strip("` |") for part in row[-1].split(",")} - {"nothing (no stage imports it)"}
        assert named == {name for name, stage in stages.items()
                         if any(d.startswith(f"seepp/{layer}/") for d in stage["deps"])}, layer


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


def test_the_judge_imports_no_drawing_code_of_a_model():
    """The judge never learns from what it judges: its stage's code holds neither the copies the OCR trains on
    (seepp.ocr.paste, seepp.nn.letter_pixels) nor any video model."""
    judge = closure(ROOT, ROOT / "stages" / "judge.py")
    drawing = {ROOT / "seepp" / "ocr" / "paste.py", ROOT / "seepp" / "nn" / "letter_pixels.py"}
    assert not judge & drawing
    assert not [path for path in judge if path.is_relative_to(ROOT / "seepp") and layer_of(path) == "video"]
