"""The `seepp` command as a user runs it: real subprocesses, real exit codes."""

import copy
import json
import shutil
import subprocess
import sys

import pytest
import yaml
from PIL import Image

import seepp as seepp_package
from seepp.cli.app import app as seepp_app
from tests.conftest import REPO

pytestmark = pytest.mark.slow  # every test here runs the command in a subprocess


def seepp(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "seepp.cli", *args], capture_output=True, text=True,
                          cwd=cwd or REPO, timeout=120)


def assert_one_clean_line(result, *fragments):
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    for fragment in fragments:
        assert fragment in lines[0]


def write_params(tmp_path, params):
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(params))
    return path


@pytest.mark.parametrize("change, fragment", [
    (lambda p: p["data"].update(colors=["red", "magenta"]), "data.colors must be one of red, green, blue, yellow, purple, orange, got 'magenta'"),
    (lambda p: p["data"].update(n_videos=0), "n_videos must be positive"),
    (lambda p: p["data"].update(unseen_letters=["F", "J", "Q"]), "4 distinct capital letters"),
    (lambda p: p["data"].update(unseen_letters=["F", "J", "Q", "Q"]), "4 distinct capital letters"),
    (lambda p: p["data"].update(unseen_letters=["F", "J", "Q", "7"]), "4 distinct capital letters"),
    (lambda p: p["data"].update(n_words=4400, n_videos=5000), "needs"),
    (lambda p: p["render"].update(image_size=0), "image_size"),
])
def test_bad_params_fail_cleanly_and_write_nothing(tmp_path, tiny_params, change, fragment):
    params = copy.deepcopy(tiny_params)
    change(params)
    out = tmp_path / "raw"
    result = seepp("render", "--params", str(write_params(tmp_path, params)), "--out", str(out), "--quiet")
    assert_one_clean_line(result, fragment)
    assert not out.exists() and not list(tmp_path.glob("*.partial"))


def test_word_list_with_a_bad_entry_is_named(tmp_path, tiny_params):
    words = tmp_path / "words.txt"
    words.write_text("mate\nbook\nhouses\nlamp\n")
    tiny_params["data"]["word_list"] = str(words)
    result = seepp("render", "--params", str(write_params(tmp_path, tiny_params)), "--out", str(tmp_path / "raw"))
    assert_one_clean_line(result, "words.txt:3", "houses")


def test_more_words_than_the_list_holds(tmp_path, tiny_params):
    words = tmp_path / "words.txt"
    words.write_text("MATE\nBOOK\nFROG\nLAMP\n")
    tiny_params["data"].update(word_list=str(words), n_words=5, n_videos=6)
    result = seepp("render", "--params", str(write_params(tmp_path, tiny_params)), "--out", str(tmp_path / "raw"))
    assert_one_clean_line(result, "n_words=5")
    assert not (tmp_path / "raw").exists()


def test_render_manifest_show_end_to_end(tmp_path, tiny_params):
    params = str(write_params(tmp_path, tiny_params))
    raw, manifests, metrics = tmp_path / "raw", tmp_path / "manifests", tmp_path / "data.json"
    result = seepp("render", "--params", params, "--out", str(raw), "--workers", "2", "--quiet")
    assert result.returncode == 0, result.stderr
    assert "6 videos" in result.stdout
    result = seepp("manifest", "--params", params, "--raw", str(raw), "--out", str(manifests),
                   "--metrics", str(metrics))
    assert result.returncode == 0, result.stderr
    assert json.loads(metrics.read_text())["videos"] == 6

    strip = tmp_path / "strip.png"
    result = seepp("show", "v00002", "--manifests", str(manifests), "--out", str(strip), "--tile", "96")
    assert result.returncode == 0, result.stderr
    image = Image.open(strip)
    assert image.width == 5 * 96 and image.height > 96
    gif = Image.open(strip.with_suffix(".gif"))
    assert gif.n_frames == 5  # tiny_params renders keyframes only, as the default profile does

    assert_one_clean_line(seepp("show", "v99999", "--manifests", str(manifests)), "no video 'v99999'")
    # one keyframe exported as stored, the frame `seepp read` and `plan --image` take
    initial = tmp_path / "initial.png"
    result = seepp("show", "v00002", "--manifests", str(manifests), "--keyframe", "0", "--out", str(initial))
    assert result.returncode == 0, result.stderr
    from seepp.data.manifest import read_frames

    [stored] = [r["image_png"] for r in read_frames(manifests, "v00002").to_pylist() if r["keyframe_index"] == 0]
    assert initial.read_bytes() == stored
    assert_one_clean_line(seepp("show", "v00002", "--manifests", str(manifests), "--keyframe", "5"), "--keyframe")


def test_unknown_profile(tmp_path):
    assert_one_clean_line(seepp("repro", "--profile", "nope"), "no profile 'nope'", "ci")


def test_bench_render_reports_both_modes_beside_the_renderers_limit_and_the_stage(tmp_path, tiny_params):
    result = seepp("bench", "render", "--params", str(write_params(tmp_path, tiny_params)), "--videos", "2",
                   "--workers", "2", "--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert [r["mode"] for r in rows] == ["keyframe", "dense", "stage, 2 workers"]
    assert [r["frames"] for r in rows] == [2 * 5, 2 * (1 + 4 * 2), 2 * 5]
    assert all(r["frames_per_s"] > 0 and r["peak_rss_mib"] > 0 for r in rows)
    # Each mode names the renderer's own limit and its share of it. Which is faster is a timing, measured
    # by the benchmark and not asserted here: on a loaded machine the two timings can swap.
    for row in rows[:2]:
        assert row["limit_videos_per_s"] > 0
        assert row["of_limit_percent"] == pytest.approx(100 * row["videos_per_s"] / row["limit_videos_per_s"], abs=0.2)
    assert rows[2]["limit_videos_per_s"] is None


@pytest.mark.parametrize("args, fragment", [
    (["plan", "Spell the word MAT3"], "not a 4-letter word"),
    (["plan", "Spell the word MATE", "--num-plans", "0"], "--num-plans"),
    (["plan", "Spell the word MATE", "--image", "nowhere.png"], "no such file"),
    (["imagine", "Spell the word MAT3", "--seed", "1"], "not a 4-letter word"),
    (["imagine", "Spell the word MATE"], "--scene VIDEO_ID or --seed N"),
    (["read", "nowhere.png"], "no such file"),
    (["plan", "Spell the word MATE", "--num-plans", "100000"], "--num-plans must be from 1 to 256"),
    (["plan", "Spell the word MATE", "--seed", "-1"], "--seed must be at least 0"),
    (["imagine", "Spell the word MATE", "--seed", "-1"], "--seed must be at least 0"),
    (["imagine", "Spell the word MATE", "--seed", "1", "--tile", "0"], "--tile must be from 16 to 1024"),
    (["imagine", "Spell the word MATE", "--seed", "1", "--samples", "600"], "--samples must be from 1 to 64"),
    (["imagine", "Spell the word MATE", "--seed", "1", "--out", "/proc/seepp/x.gif"], "cannot write into /proc/seepp"),
    (["imagine", "Spell the word MATE", "--seed", "1", "--frames", "/proc/seepp"], "--frames: cannot write"),
    (["show", "v00001", "--out", "/proc/seepp/x.png"], "--out: cannot write into"),
    (["show", "v00001", "--tile", "0"], "--tile"),
    (["render", "--workers", "-1"], "--workers must be at least 0"),
    (["spell", "Spell the word QUIZ", "--seed", "1", "--k", "99"], "--k must be from 1 to 64"),
    (["spell", "Spell the word QUIZ"], "give one of --seed N"),
])
def test_bad_arguments_are_answered_before_torch_or_pybullet_load(tmp_path, args, fragment):
    """-X importtime lists every module the command imported: a wrong task or path must not wait for torch."""
    result = subprocess.run([sys.executable, "-X", "importtime", "-m", "seepp.cli", *args], capture_output=True,
                            text=True, cwd=tmp_path, timeout=120)
    imported = {line.split("|")[-1].strip() for line in result.stderr.splitlines() if line.startswith("import time:")}
    said = [line for line in result.stderr.splitlines() if not line.startswith("import time:")]
    assert result.returncode == 2 and len(said) == 1 and fragment in said[0], result.stderr[-500:]
    assert not imported & {"torch", "pybullet", "transformers"}


def test_a_file_that_is_no_image_is_answered_before_torch_loads(tmp_path):
    (tmp_path / "notes.png").write_text("not a picture")
    (tmp_path / "dvc.yaml").write_text("stages: {}\n")  # a workspace, so the default model path is looked for
    result = subprocess.run([sys.executable, "-X", "importtime", "-m", "seepp.cli", "read", "notes.png"],
                            capture_output=True, text=True, cwd=tmp_path, timeout=120)
    imported = {line.split("|")[-1].strip() for line in result.stderr.splitlines() if line.startswith("import time:")}
    said = [line for line in result.stderr.splitlines() if not line.startswith("import time:")]
    assert result.returncode == 2 and len(said) == 1 and "notes.png" in said[0], result.stderr[-500:]
    assert "torch" not in imported


def test_help_and_version_like_any_command_line_tool():
    short, long = seepp("-h"), seepp("--help")
    assert short.returncode == 0 and short.stdout == long.stdout and "imagine" in short.stdout
    assert seepp("bench", "-h").returncode == 0
    version = seepp("--version")
    assert version.returncode == 0 and version.stdout.strip() == f"seepp {seepp_package.__version__}"


def test_commands_say_when_the_workspace_models_are_ci_sized(tmp_path, default_params):
    """params.yaml holding the ci profile (as the ci profile's workspace has it) gets a note; the defaults don't."""
    import yaml

    from seepp.experiments.profiles import applied, overrides, profile_of

    ci = applied(default_params, overrides("ci"))
    assert profile_of(ci) == "ci" and profile_of(default_params) is None
    assert profile_of(applied(default_params, overrides("paper"))) == "paper"
    (tmp_path / "dvc.yaml").write_text("stages: {}\n")
    shutil.copytree(REPO / "profiles", tmp_path / "profiles")  # a workspace has them beside params.yaml
    for params, noted in ((ci, True), (default_params, False)):
        (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
        result = seepp("plan", "mate", "--seed", "1", "--model", str(tmp_path / "none"), cwd=tmp_path)
        assert result.returncode == 2 and "dvc repro planner_train" in result.stderr  # no model there
        assert ("note: params.yaml is the ci profile's" in result.stderr) == noted
    default = seepp("plan", "mate", "--seed", "1", cwd=tmp_path)  # the workspace's own models/ missing
    assert default.returncode == 2 and "no trained model in models/planner: `seepp pull` fetches" in default.stderr


def test_every_commands_help_fits_80_columns_reads_flags_as_flags_and_has_an_example():
    """Plain text (no boxes, so a pipe or a CI log reads it as a terminal does), within 80 columns, flags
    without a `<bool>` beside them, and at least one example."""
    import typer.main

    group = typer.main.get_command(seepp_app)
    commands = [[name] for name in group.commands if name != "bench"]
    commands += [["bench", name] for name in group.commands["bench"].commands]
    assert len(commands) >= 20
    for group_help in (seepp("-h").stdout, seepp("bench", "-h").stdout):  # each command's line whole
        assert "..." not in group_help.split("Commands:")[1] and max(map(len, group_help.splitlines())) <= 80
    for command in commands:
        result = seepp(*command, "-h")
        assert result.returncode == 0, result.stderr
        lines = result.stdout.splitlines()
        assert max(map(len, lines)) <= 80 and not set(result.stdout) & set("│╭╰─"), command
        assert "<bool>" not in result.stdout and "\n  Example" in result.stdout, command
        assert any(line.strip().startswith(f"seepp {' '.join(command)}") for line in lines), command


def test_tables_fit_the_width_as_columns_or_as_a_block_per_row(capsys):
    from seepp.cli.app import print_table

    rows = [["workspace", "0.813 (0.862)", "70.0"], ["csm-unseen", "0.7 (0.862)", "-"]]
    print_table("runs", ["run", "SSIM", "spelled %"], rows, right=("SSIM", "spelled %"), width=40)
    assert capsys.readouterr().out.splitlines() == [
        "runs", "run                  SSIM  spelled %", "----------  -------------  ---------",
        "workspace   0.813 (0.862)       70.0", "csm-unseen    0.7 (0.862)          -"]
    print_table("runs", ["run", "SSIM", "spelled %"], rows, note="in brackets: copying the initial frame", width=30)
    assert capsys.readouterr().out.splitlines() == [
        "runs", "", "run: workspace", "  SSIM       0.813 (0.862)", "  spelled %  70.0", "", "run: csm-unseen",
        "  SSIM       0.7 (0.862)", "  spelled %  -", "", "in brackets: copying the", "initial frame"]
