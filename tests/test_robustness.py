"""The robustness suite: its shifted worlds render what they say (and the empty shift renders the training
world to the bit), its scenes are fresh, its words are what their axis names, its drops are computed as
documented, and the whole suite runs on tiny trained models, every scene counted."""

import json
import os
import subprocess
import sys
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from seepp.core.files import read_metrics
from seepp.core.params import check_params
from seepp.data.render import VideoJob, render_video
from seepp.experiments.robustness import AXES, CONTROL, FONTS, STREAM, condition_words, conditions, render_condition
from seepp.experiments.robustness_suite import (Models, RobustnessOptions, options_text, read_options,
                                                relative_drop, run_suite)
from seepp.sim.shifted import Look, ShiftedWorld, shifted_scene

REPO = Path(__file__).resolve().parents[1]


def _episode(world, params, look=Look(), index=3):
    data, render = check_params(params).data, replace(check_params(params).render, image_size=64)
    return render_video(world, VideoJob(index, "QUIZ", stream=(STREAM,), prefix="t"), data, render, dense=False,
                        sample=shifted_scene(look))[0]


def test_the_empty_look_renders_the_training_world_to_the_bit(default_params, world):
    shifted = ShiftedWorld(64, Look())
    try:
        one, other = _episode(world, default_params), _episode(shifted, default_params)
    finally:
        shifted.close()
    for a, b in zip(one.frames, other.frames):
        assert (a.image == b.image).all() and a.board == b.board


@pytest.mark.parametrize("axis", [a for a, s in AXES.items() if s["mild"].words == "test"])
def test_each_look_axis_changes_the_pixels_but_not_what_pybullet_does(default_params, world, axis):
    """The same job in the training world and in each of the axis's looks: other frames, the same word spelled
    (the board check passes: every episode of the suite spells its word in pybullet)."""
    plain = _episode(world, default_params)
    for strength in ("mild", "strong"):
        for look in AXES[axis][strength].looks:
            shifted = ShiftedWorld(64, look)
            try:
                episode = _episode(shifted, default_params, look)
            finally:
                shifted.close()
            assert not (episode.frames[0].image == plain.frames[0].image).all(), (axis, look)
            assert [o.letter if o else None for o in episode.frames[-1].board] == list("QUIZ")
            if not look.board_turn and not look.extra_objects:  # the board and letters keep their poses: only the pixels moved
                assert episode.scene == plain.scene


def test_the_board_turns_past_the_training_range_and_the_letters_make_room(default_params, world):
    from seepp.sim.scene import BOARD_JITTER, board_footprint, footprint

    for turn in (10, -25):
        scene = _episode(world, default_params, Look(board_turn=turn)).scene
        past = abs(scene.board.yaw - np.pi / 2) - BOARD_JITTER[2]
        assert past == pytest.approx(np.radians(abs(turn))) and np.sign(scene.board.yaw - np.pi / 2) == np.sign(turn)
        assert not any(footprint(p.obj, p.pose).intersects(board_footprint(scene.board)) for p in scene.placements)


def test_clutter_lays_more_letters_around_the_training_layout_in_view_and_apart(default_params, world):
    """8 and 12 objects: the training scene's own letters where the training sampler put them, the extra ones
    new objects, CLEARANCE apart from every other letter and the board, inside the region the camera shows;
    the unseen split's letters only beside a word holding one; and pybullet still spells the word."""
    from seepp.core.grammar import COLORS
    from seepp.sim.scene import CLEARANCE, board_footprint, footprint, sample_scene
    from seepp.sim.shifted import CLUTTER_REGION

    (x0, x1), (y0, y1) = CLUTTER_REGION
    for extra in (2, 6):
        for seed in range(3):
            plain = sample_scene("QUIZ", COLORS, frozenset("FJQX"), np.random.default_rng(seed))
            scene = shifted_scene(Look(extra_objects=extra))("QUIZ", COLORS, frozenset("FJQX"),
                                                             np.random.default_rng(seed))
            assert scene.placements[:6] == plain.placements and len(scene.placements) == 6 + extra
            assert len({p.obj for p in scene.placements}) == 6 + extra
            shapes = [footprint(p.obj, p.pose) for p in scene.placements]
            for i, p in enumerate(scene.placements[6:], 6):
                assert x0 <= p.pose.x <= x1 and y0 <= p.pose.y <= y1
                assert all(shapes[i].distance(other) >= 2 * CLEARANCE - 1e-4  # buffers are polygons: 0.1 mm
                           for j, other in enumerate(shapes) if j != i)
                assert shapes[i].distance(board_footprint(scene.board)) >= 2 * CLEARANCE - 1e-4
        held_out = shifted_scene(Look(extra_objects=extra))("BOLT", COLORS, frozenset("FJQX"), np.random.default_rng(0))
        assert not {p.obj.letter for p in held_out.placements} & set("FJQX")
    episode = _episode(world, default_params, AXES["clutter"]["strong"].looks[0])
    assert len(episode.scene.placements) == 12
    assert [o.letter if o else None for o in episode.frames[-1].board] == list("QUIZ")


def test_the_suite_fonts_are_seen_by_no_model_and_no_reader():
    from seepp.text.glyph_clip import HELD_OUT_FONTS, TRAIN_FONTS
    from seepp.video.glyph_prior import SCENE_FONT

    seen = {*TRAIN_FONTS, *HELD_OUT_FONTS, SCENE_FONT}
    assert not set(FONTS.values()) & seen
    fonts_named = [p for p in (REPO / "seepp").rglob("*.py") if any(f in p.read_text() for f in FONTS.values())]
    assert [p.name for p in fonts_named] == ["robustness.py"]  # no augmentation, now or later, draws them


def test_the_word_axes_spell_what_they_say_and_every_condition_draws_its_own_scenes(default_params):
    data, split = check_params(default_params).data, check_params(default_params).split
    for strength, count in (("mild", 3), ("strong", 4)):
        words = condition_words(AXES["repeats"][strength], data, split, 30)
        assert all(max(Counter(w).values()) == count for w in words)
    from seepp.experiments.robustness import split_words

    train, test = split_words(data, split)
    seen = Counter(ch for w in train for ch in w)
    rare = sorted(seen, key=lambda ch: (seen[ch], ch))[:6]
    for strength, count in (("mild", 3), ("strong", 4)):
        words = condition_words(AXES["rare_letters"][strength], data, split, 30)
        assert all(sum(ch in rare for ch in w) >= count for w in words)
    assert set(condition_words(CONTROL, data, split, 50)) <= set(test)
    everything = conditions(tuple(AXES))
    assert len({c.name for c in everything}) == len(everything) == 1 + 2 * len(AXES)


def test_a_drop_is_relative_to_the_control_with_an_interval():
    control, shifted = np.ones(100), np.array([1.0] * 80 + [0.0] * 20)
    drop = relative_drop(control, shifted, "mild")
    assert drop["percent"] == 20.0 and drop["meets"] is False and drop["target"] == 10.0
    assert drop["interval"][0] < 20 < drop["interval"][1]
    slots = relative_drop(np.array([[4, 4], [4, 4]], float), np.array([[3, 4], [4, 4]], float), "strong")
    assert slots["percent"] == 12.5 and slots["meets"] is True  # a ratio of the slots summed over scenes


def test_the_options_file_is_the_defaults_and_is_checked(tmp_path):
    assert (REPO / "robustness" / "params.yaml").read_text() == options_text()
    assert read_options(REPO / "robustness" / "params.yaml") == RobustnessOptions()
    bad = tmp_path / "o.yaml"
    bad.write_text("scenes: 0\n")
    from seepp.core.errors import SeeppError

    with pytest.raises(SeeppError, match="scenes"):
        read_options(bad)
    with pytest.raises(SeeppError, match="check must be at most k"):
        read_options(REPO / "robustness" / "params.yaml", k=2, check=4)
    pipeline = yaml.safe_load((REPO / "robustness" / "dvc.yaml").read_text())["stages"]["robustness"]
    assert pipeline["wdir"] == ".." and "robustness" not in yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]


@pytest.mark.slow
def test_the_suite_runs_on_tiny_trained_models_every_scene_counted(ci_dataset, ci_params, tiny_ocr, tmp_path):
    from seepp.agent.spell import predictor_imagine
    from seepp.data.manifest import read_frames, read_videos
    from seepp.data.splits import train_test
    from seepp.ocr.model import OcrReader
    from seepp.planner.decoding import Planner
    from seepp.planner.train import train_planner
    from seepp.report.robustness import FIGURE, draw_figure, summary_lines, write_page
    from seepp.video.conditioning import Conditioner
    from seepp.video.data import read_sequences
    from seepp.video.imagine import VideoPredictor
    from seepp.video.train import train_video

    params = check_params(ci_params)
    train, _ = train_test(read_videos(ci_dataset).to_pylist(), "random")
    train_planner(train, replace(params.planner, epochs=1), tmp_path / "planner", show_progress=False)
    video = replace(check_params({**ci_params, "model": "csm"}).video, epochs=1)
    train_video(video, read_sequences(read_frames(ci_dataset), train, "keyframe"), Conditioner.build("csm", train),
                tmp_path / "video", show_progress=False, resume_dir=tmp_path / "resume")
    predictor = VideoPredictor(tmp_path / "video")
    reader = OcrReader(tiny_ocr["dir"])
    models = Models(predictor, Planner(tmp_path / "planner"), reader, reader, predictor_imagine(predictor))
    options = RobustnessOptions(scenes=2, axes=("font", "repeats"), k=2, check=2, lost_pictures=1)
    from contextlib import contextmanager

    @contextmanager
    def quiet(label, total):
        yield lambda n=1: None

    metrics = run_suite(models, params.data, params.render, "random", options, 0, 2, quiet, tmp_path / "lost")
    assert set(metrics["axes"]) == {"font", "repeats"} and metrics["control"]["scenes"] == 2
    for row in [metrics["control"], *(r for s in metrics["axes"].values() for r in s.values())]:
        assert row["loop"]["of"] == row["free_plan"]["of"] == row["inventory"]["of"] == 2
        assert row["ocr_ceiling"]["of"] == row["board_by_judge"]["of"] == 8  # 4 slots of each scene, none dropped
        assert row["board_where_readable"]["of"] <= 8
    assert metrics["axes"]["repeats"]["strong"]["drop"]["loop"]["target"] == 25.0
    for condition in ("control", "font-mild", "repeats-strong"):
        lost = json.loads((tmp_path / "lost" / condition / "failures.json").read_text())["entries"]
        assert len(lost) <= 1
    draw_figure(metrics, tmp_path / "lost" / FIGURE)
    assert (tmp_path / "lost" / FIGURE).stat().st_size > 10_000
    lines = summary_lines(metrics)
    assert len(lines) == 2 + 4 and max(map(len, lines)) <= 80
    _check_page_in_chromium(write_page(metrics, tmp_path / "lost"), metrics, lost_pictures=1)
    assert json.loads(json.dumps(metrics, allow_nan=False))  # no NaN reaches the metrics file
    _check_per_scene_outcomes_pair_two_runs(metrics)


def _check_per_scene_outcomes_pair_two_runs(metrics: dict) -> None:
    from seepp.experiments.robustness_compare import before_after, condition_rows, summary_lines

    for row in condition_rows(metrics).values():
        bits = row["per_scene"]
        assert len(bits["videos"]) == len(bits["loop"]) == row["scenes"]
        assert [bits[m].count("1") for m in ("loop", "free_plan", "symbolic")] == [
            row[m]["hits"] for m in ("loop", "free_plan", "symbolic")]
    same = before_after(metrics, metrics)
    assert same["font-mild"]["loop"]["paired"]["p"] == 1.0 and same["font-mild"]["loop"]["scenes"] == 2
    earlier = json.loads(json.dumps(metrics))  # a "before" that lost the control's first scene, spelled the
    control = earlier["control"]["per_scene"]  # second, and never ran the first's font-mild scene
    control["loop"] = "0" + "1"
    font = earlier["axes"]["font"]["mild"]["per_scene"]
    font["videos"], font["loop"] = font["videos"][1:], font["loop"][1:]
    compared = before_after(earlier, metrics)
    was = metrics["control"]["per_scene"]["loop"]
    assert compared["control"]["loop"]["paired"]["first_only"] == (was[0] == "1")
    assert compared["control"]["loop"]["paired"]["second_only"] == (was[1] == "0")
    assert compared["font-mild"]["loop"]["scenes"] == 1  # paired by video id: only the scenes both ran
    assert max(map(len, summary_lines(compared))) <= 80


def _check_page_in_chromium(page_file: Path, metrics: dict, lost_pictures: int) -> None:
    """The suite's page in Debian's Chromium, every request off the page refused: the figure and each lost
    scene's picture load from beside it, a table row and a section per condition, each section's pictures
    as many as its lost scenes allow."""
    from playwright.sync_api import sync_playwright

    requests, errors = [], []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
        page = browser.new_page()
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.route("**/*", lambda route: (requests.append(route.request.url), route.abort())
                   if not route.request.url.startswith("file://") else route.continue_())
        page.goto(page_file.as_uri())
        shown = page.evaluate("""() => ({images: Array.from(document.images).map(i => i.naturalWidth),
            rows: document.querySelectorAll('table tr').length - 1,
            sections: Array.from(document.querySelectorAll('h2')).map(h => h.id)})""")
        browser.close()
    assert not errors and not requests, (errors, requests)
    rows = [metrics["control"], *(r for s in metrics["axes"].values() for r in s.values())]
    assert shown["rows"] == len(rows) and shown["sections"] == ["control", *(f"{a}-{s}" for a in metrics["axes"]
                                                                       for s in metrics["axes"][a])]
    lost = [min(lost_pictures, r["scenes"] - r["loop"]["hits"]) for r in rows]
    assert len(shown["images"]) == 1 + sum(lost) and all(width > 0 for width in shown["images"])


def test_the_docs_table_is_the_committed_runs():
    """docs/robustness.md's results table is written from metrics/robustness.json, never retyped."""
    from seepp.report.robustness import markdown_lines

    table = "\n".join(markdown_lines(json.loads((REPO / "metrics" / "robustness.json").read_text())))
    assert table in (REPO / "docs" / "robustness.md").read_text()


@pytest.mark.parametrize("fix, suite_after", [("planner", "ocr_suite_before.json"), ("ocr", "ocr_suite_after.json")])
def test_the_docs_before_after_tables_are_the_committed_runs(fix, suite_after):
    """docs/robustness.md's before/after tables pair the committed runs scene by scene, never retyped: on the
    tuning seeds, where a fix was chosen, and on the suite's, where it is reported (against the run that
    followed it: the next fix's run before, or the committed run of its day)."""
    from seepp.experiments.robustness_compare import before_after, markdown_lines

    fixes, docs = REPO / "reports" / "robustness_fixes", (REPO / "docs" / "robustness.md").read_text()
    tuning = json.loads((fixes / f"{fix}_tuning_after.json").read_text())
    compared = before_after(json.loads((fixes / f"{fix}_tuning_before.json").read_text()), tuning)
    assert compared == tuning["before_after"] and tuning["options"]["seeds"] == "tuning"
    assert "\n".join(markdown_lines(compared)) in docs
    before = json.loads((fixes / f"{fix}_suite_before.json").read_text())
    compared = before_after(before, json.loads((fixes / suite_after).read_text()))
    assert set(compared) == {"control", *(f"{a}-{s}" for a in AXES for s in ("mild", "strong"))}
    assert "\n".join(markdown_lines(compared)) in docs


def test_the_docs_table_of_another_draw_pairs_the_last_fixs_run_with_the_committed_one():
    """docs/robustness.md's "Another draw of ecsm_copy": the OCR fix's run against the committed
    metrics/robustness.json (its per_scene outcomes in the sidecar), scene by scene, never retyped."""
    from seepp.experiments.robustness_compare import before_after, markdown_lines

    before = json.loads((REPO / "reports" / "robustness_fixes" / "ocr_suite_after.json").read_text())
    compared = before_after(before, read_metrics(REPO / "metrics" / "robustness.json"))
    assert "\n".join(markdown_lines(compared)) in (REPO / "docs" / "robustness.md").read_text()


def test_render_condition_writes_manifest_shaped_rows(default_params):
    params = {**default_params, "render": {**default_params["render"], "image_size": 64}}
    videos, frames = render_condition(AXES["light"]["strong"], check_params(params).data,
                                      check_params(params).render, "random", 2)
    assert [v["video_id"] for v in videos] == ["rlis00000", "rlis00001"] and frames.num_rows == 10
    assert {v["split_random"] for v in videos} == {"light-strong"}
    tuning, tuning_frames = render_condition(AXES["light"]["strong"], check_params(params).data,
                                             check_params(params).render, "random", 2, seeds="tuning")
    assert [v["video_id"] for v in tuning] == ["rlist00000", "rlist00001"]  # its own scenes, named so
    assert [v["word"] for v in tuning] != [v["word"] for v in videos]


@pytest.mark.parametrize("args, fragment", [(["--axis", "fog"], "--axis 'fog': no such axis; the axes: font,"),
                                            (["--strength", "hard"], "--strength must be one of mild, strong"),
                                            (["--scenes", "0"], "--scenes must be at least 1"),
                                            (["--seeds", "test"], "seeds"),
                                            (["--before", "nowhere.json"], "--before nowhere.json: cannot read it")])
def test_seepp_robust_refuses_bad_arguments_in_one_line(args, fragment):
    result = subprocess.run([sys.executable, "-m", "seepp.cli", "robust", *args], capture_output=True, text=True,
                            cwd=REPO, timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert fragment in line


def test_seepp_robust_refuses_a_before_run_it_cannot_pair_before_rendering(tmp_path):
    committed = json.loads((REPO / "metrics" / "robustness.json").read_text())
    committed["control"].pop("per_scene", None)
    cases = {"not-json.json": ("{", "--before {}: not JSON"), "other.json": ('{"a": 1}', "not a robustness run"),
             "old.json": (json.dumps(committed), "the before run's control has no per-scene outcomes"),
             "tuning.json": (json.dumps(committed | {"options": committed["options"] | {"seeds": "tuning"}}),
                             "the before run is on the tuning seeds, this one on the suite seeds")}
    # a committed metrics file is read with its sidecar, where the seeds (text) are kept
    (tmp_path / "sidecar.about.json").write_text(json.dumps({"options": {"seeds": "tuning"}}))
    cases["sidecar.json"] = (json.dumps(committed), "the before run is on the tuning seeds")
    for name, (text, fragment) in cases.items():
        (tmp_path / name).write_text(text)
        result = subprocess.run([sys.executable, "-m", "seepp.cli", "robust", "--before", str(tmp_path / name)],
                                capture_output=True, text=True, cwd=REPO, timeout=120)
        assert result.returncode == 2 and "Traceback" not in result.stderr, name
        (line,) = result.stderr.strip().splitlines()
        assert fragment.format(tmp_path / name) in line, line


def test_seepp_robust_help_names_every_axis():
    result = subprocess.run([sys.executable, "-m", "seepp.cli", "robust", "--help"], capture_output=True, text=True,
                            cwd=REPO, timeout=120, env={**os.environ, "COLUMNS": "80"})
    assert result.returncode == 0
    named = " ".join(result.stdout.split())
    assert all(axis in named for axis in AXES), [axis for axis in AXES if axis not in named]


def test_the_gate_checks_the_robustness_pipelines_lock_as_dvc_yamls(git, tmp_path):
    """CI's gate: a committed robustness result that another options file or code made is named."""
    import hashlib

    from seepp.experiments.gate import lock_mismatches

    script = "print('r')\n"
    files = {
        "dvc.yaml": "stages:\n  s:\n    cmd: python -m stages.s\n    params:\n      - seed\n",
        "dvc.lock": "schema: '2.0'\nstages:\n  s:\n    cmd: python -m stages.s\n    params:\n      params.yaml:\n"
                    "        seed: 1\n",
        "params.yaml": "seed: 1\n",
        "stages/r.py": script,
        "robustness/params.yaml": "scenes: 60\n",
        "robustness/dvc.yaml": "stages:\n  robustness:\n    wdir: ..\n    cmd: python -m stages.r\n    deps:\n"
                               "      - stages/r.py\n    params:\n      - robustness/params.yaml:\n      - params.yaml:\n"
                               "          - seed\n",
        "robustness/dvc.lock": "schema: '2.0'\nstages:\n  robustness:\n    cmd: python -m stages.r\n    deps:\n"
                               f"    - path: stages/r.py\n      md5: {hashlib.md5(script.encode()).hexdigest()}\n"
                               "    params:\n      params.yaml:\n        seed: 1\n      robustness/params.yaml:\n"
                               "        scenes: 60\n",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    git("add", ".")
    git("commit", "-qm", "a run")
    assert lock_mismatches(tmp_path) == []
    (tmp_path / "robustness" / "params.yaml").write_text("scenes: 20\n")
    (tmp_path / "stages" / "r.py").write_text("print('changed')\n")
    git("commit", "-qam", "other options and code, the old results")
    assert lock_mismatches(tmp_path) == [
        "committed robustness/dvc.lock: robustness ran with another stages/r.py than the committed one",
        "committed robustness/dvc.lock: robustness ran with another robustness/params.yaml than the committed one"]
