"""`dvc plots show` offline, in a real browser: Debian's Chromium driven by Playwright, every request
off the page refused, so a library loaded from a CDN would leave it blank."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from .conftest import REPO

CHROMIUM = Path("/usr/bin/chromium")


def _metrics(root: Path) -> None:
    """Plot files of the shapes the stages write, and the report's three figures."""
    rows = {"metrics/ocr_blur.json": [{"sigma": s, "letter": 99 - s, "color": 100.0, "both": 98 - s,
                                       "occupied_both": 97 - s, "inventory_f1": 90 - s} for s in (0.0, 0.5, 1.0)],
            "metrics/train_loss.json": [{"epoch": e, "step": 34 * e, "loss": 0.5 / e, "mse": 0.001 / e, "kl": 0.01,
                                         "held_out_mse": 0.002 / e, "held_out_rollout_mse": 0.004,
                                         "held_out_copy_initial_mse": 0.006} for e in (1, 2, 3)],
            "metrics/video_keyframes.json": [{"keyframe": k, "letter": 90.0, "color": 95.0, "both": 88.0}
                                             for k in (1, 2, 3, 4)],
            # per step, a held-out number only at an epoch's last step (None at the others), as Run.curve writes
            "metrics/curves/train.json": [{"step": t, "loss": 1.0 / t, "mse": 0.5 / t, "kl": 0.2,
                                           **{k: (0.8 / t if t % 3 == 0 else None) for k in ("held_out_mse",
                                                                                          "held_out_rollout_mse")}}
                                          for t in range(1, 10)],
            "metrics/curves/planner_train.json": [{"step": t, "loss": 3.0 / (t + 1), "lr": 0.001,
                                                   "held_out_loss": 3.5 / (t + 1) if t % 2 else None} for t in range(6)],
            "metrics/curves/text_encoder.json": [{"step": t, "loss": 4.0 - t, "lr": 0.001} for t in range(3)]}
    for stage in ("ocr", "judge"):
        rows[f"metrics/curves/{stage}.json"] = [{"step": t, **{f"loss_{k}": 1.0 / (t + 1) for k in
                                                              ("where", "heat", "letter", "color", "total")}}
                                                for t in range(4)]
    for name, value in rows.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(json.dumps(value))
    (root / "reports").mkdir()
    for name in ("fig3_qualitative.png", "fig4_seen_unseen.png", "fig5_keyframe_accuracy.png"):
        Image.fromarray(np.full((40, 60, 3), 200, dtype=np.uint8)).save(root / "reports" / name)


@pytest.mark.slow
def test_dvc_plots_show_renders_offline_with_titled_axes_and_a_color_per_series(tmp_path):
    from playwright.sync_api import sync_playwright

    root = tmp_path / "repo"
    root.mkdir()
    shutil.copy(REPO / "dvc.yaml", root)
    shutil.copytree(REPO / ".dvc", root / ".dvc", ignore=shutil.ignore_patterns("cache", "tmp", "config.local"))
    _metrics(root)
    subprocess.run(["git", "init", "-q"], cwd=root, check=True)
    shown = subprocess.run(["dvc", "plots", "show", "-o", "out"], cwd=root, capture_output=True, text=True,
                           timeout=120)
    assert shown.returncode == 0, shown.stderr
    page_file = root / "out" / "index.html"
    html = page_file.read_text()
    assert "cdn.jsdelivr" not in html and "<script src=" not in html  # nothing fetched when it is opened
    for label in ("Gaussian blur sigma (px)", "accuracy (%)", "epoch", "MSE per pixel (frames in [0, 1])",
                  "keyframe (after action k)", "step", "cross-entropy per token"):
        assert f'"title": "{label}"' in html

    requests, errors = [], []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        page = browser.new_page()
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.route("**/*", lambda route: (requests.append(route.request.url), route.abort())
                   if not route.request.url.startswith("file://") else route.continue_())
        page.goto(page_file.as_uri())
        page.wait_for_function("document.querySelectorAll('.vega-embed canvas, .vega-embed svg').length >= 3",
                               timeout=30_000)
        # each series drawn in a color of its own: pixels of vega's first category colors, per chart
        colors = page.evaluate("""() => {
            const palette = [[76, 120, 168], [245, 133, 24], [228, 87, 86], [114, 183, 178], [84, 162, 75]];
            const found = {};
            for (const id of ['ocr_blur', 'train_loss', 'video_keyframes', 'video_curve']) {
                const canvas = document.querySelector('#' + id + ' canvas');
                const data = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
                found[id] = palette.map(([r, g, b]) => {
                    let n = 0;
                    for (let i = 0; i < data.length; i += 4)
                        if (data[i] === r && data[i + 1] === g && data[i + 2] === b) n++;
                    return n;
                });
            }
            return found;
        }""")
        images = page.evaluate("() => Array.from(document.images).map(i => i.naturalWidth)")
        browser.close()
    assert not errors and not requests, (errors, requests)
    drawn = {chart: sum(n > 20 for n in counts) for chart, counts in colors.items()}
    assert drawn == {"ocr_blur": 5, "train_loss": 4, "video_keyframes": 3, "video_curve": 5}, colors
    assert images == [60, 60, 60]  # the three figures, as images, loaded from beside the page


@pytest.mark.slow
def test_dvc_plots_diff_tells_the_revisions_apart_in_the_lines_and_the_legend(tmp_path):
    """Two revisions of the metrics: `dvc plots diff` draws each with a dash of its own, and the legend shows
    that dash beside each revision's name (before, both revisions' legend entries were the same black dot)."""
    from playwright.sync_api import sync_playwright

    root = tmp_path / "repo"
    root.mkdir()
    shutil.copy(REPO / "dvc.yaml", root)
    shutil.copytree(REPO / ".dvc", root / ".dvc", ignore=shutil.ignore_patterns("cache", "tmp", "config.local"))
    _metrics(root)

    def git(*args):
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=root, check=True,
                       capture_output=True)

    git("init", "-q")
    git("add", "-A")
    git("commit", "-qm", "one")
    for name in ("metrics/ocr_blur.json", "metrics/train_loss.json", "metrics/video_keyframes.json"):
        rows = json.loads((root / name).read_text())
        (root / name).write_text(json.dumps([{key: value * 0.9 for key, value in row.items()} for row in rows]))
    git("commit", "-qam", "two")
    written, diff = (subprocess.run(["dvc", "plots", "diff", "HEAD~1", "HEAD", *args], cwd=root, capture_output=True,
                                    text=True, timeout=120) for args in (["-o", "out"], ["--json"]))
    assert written.returncode == 0 and diff.returncode == 0, written.stderr + diff.stderr
    specs = {name: plots[0]["content"] for name, plots in json.loads(diff.stdout)["data"].items()
             if plots[0]["type"] == "vega"}
    assert set(specs) == {"ocr_blur", "train_loss", "video_keyframes", "planner_curve", "ocr_curve", "judge_curve",
                          "text_encoder_curve", "video_curve"}
    specs = {name: specs[name] for name in ("ocr_blur", "train_loss", "video_keyframes")}  # the three changed

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        page = browser.new_page()
        page.goto((root / "out" / "index.html").as_uri())  # the page's own vega and vega-lite, bundled
        legends = page.evaluate("""async (specs) => {
            const found = {};
            for (const [name, spec] of Object.entries(specs)) {
                const view = new vega.View(vega.parse(vegaLite.compile(spec).spec), {renderer: 'none'});
                const svg = new DOMParser().parseFromString(await view.toSVG(), 'image/svg+xml');
                const legend = Array.from(svg.querySelectorAll('g.role-legend')).find(
                    g => g.querySelector('.role-legend-title text').textContent === 'revision');
                found[name] = Array.from(legend.querySelectorAll('.role-legend-symbol path')).map(p => [
                    p.getAttribute('stroke'), p.getAttribute('stroke-dasharray') || 'solid']);
                found[name + ' labels'] = Array.from(legend.querySelectorAll('.role-legend-label text')).map(
                    t => t.textContent);
            }
            return found;
        }""", specs)
        browser.close()
    for name in specs:
        assert sorted(legends[name + " labels"]) == ["HEAD", "HEAD~1"]
        (stroke_a, dash_a), (stroke_b, dash_b) = legends[name]
        assert stroke_a == stroke_b not in (None, "transparent", "none") and dash_a != dash_b, legends[name]


def test_the_page_holds_the_libraries_the_lock_file_pins(tmp_path):
    """offline.html is written from node_modules by seepp.report.plots_page: its versions are package-lock.json's."""
    import re

    from seepp.report.plots_page import LIBRARIES, PAGE, page

    lock = json.loads((REPO / ".dvc" / "plots" / "package-lock.json").read_text())["packages"]
    written = dict(re.findall(r"<!-- ([a-z-]+) ([0-9.]+), build/", (REPO / PAGE).read_text()))
    assert written == {name: lock[f"node_modules/{name}"]["version"] for name, _ in LIBRARIES}
    for name, path in LIBRARIES:  # a stand-in node_modules: each library inlined, in order
        (tmp_path / name / path).parent.mkdir(parents=True)
        (tmp_path / name / "package.json").write_text(json.dumps({"version": "1.0.0"}))
        (tmp_path / name / path).write_text(f"window.{name.replace('-', '_')} = 1;")
    text = page(tmp_path)
    assert text.index("window.vega =") < text.index("window.vega_lite") < text.index("window.vega_embed")
    assert "{plot_divs}" in text and "{scripts}" not in text
    (tmp_path / "vega-embed" / LIBRARIES[2][1]).write_text("x = '</script>';")
    with pytest.raises(ValueError, match="inline"):
        page(tmp_path)


@pytest.mark.slow
def test_the_committed_gallery_loads_every_image_without_an_error():
    """reports/gallery.html as the report stage wrote it, opened from disk in Chromium with every
    request off the disk refused: each image loads, no script or console error, the rows are
    labelled and the OCR's reading of each imagined final board is shown."""
    from playwright.sync_api import sync_playwright

    page_file = REPO / "reports" / "gallery.html"
    errors, requests = [], []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        page = browser.new_page()
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
        page.route("**/*", lambda route: (requests.append(route.request.url), route.abort())
                   if not route.request.url.startswith("file://") else route.continue_())
        page.goto(page_file.as_uri(), wait_until="load")
        images = page.evaluate("() => Array.from(document.images).map(i => [i.getAttribute('src'), i.naturalWidth])")
        text = page.inner_text("body")
        browser.close()
    assert not errors and not requests, (errors, requests)
    assert images and all(width > 0 for _, width in images), [src for src, width in images if not width]
    assert text.count("along the true plan") >= len(images) and "the OCR reads the final board" in text


@pytest.mark.slow
def test_the_gallerys_filters_hide_a_model_or_a_split_and_its_contents_reach_every_task():
    """Ticked off, a model's (or a split's) cards disappear from view and every other card stays; each entry
    of the table of contents leads to its task's section, which shows its ground truth once."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        page = browser.new_page()
        page.goto((REPO / "reports" / "gallery.html").as_uri(), wait_until="load")
        count = "(selector) => Array.from(document.querySelectorAll(selector)).filter(e => e.offsetParent).length"
        every = page.evaluate(count, "figure.run")
        csm = page.evaluate(count, 'figure.run[data-model="csm"]')
        page.uncheck('nav.filters input[name="model"][value="csm"]')
        without_csm = (page.evaluate(count, "figure.run"), page.evaluate(count, 'figure.run[data-model="csm"]'))
        page.uncheck('nav.filters input[name="split"][value="unseen"]')
        random_only = (page.evaluate(count, "figure.run"), page.evaluate(count, 'figure.run[data-split="unseen"]'))
        page.check('nav.filters input[name="model"][value="csm"]')
        page.check('nav.filters input[name="split"][value="unseen"]')
        again = page.evaluate(count, "figure.run")
        targets = page.evaluate("""() => Array.from(document.querySelectorAll('nav.toc a')).map(a => {
            const section = document.querySelector(a.getAttribute('href'));
            return section ? section.querySelectorAll('img.truth').length : -1; })""")
        browser.close()
    assert csm > 0 and every > csm
    assert without_csm == (every - csm, 0)
    assert random_only[1] == 0 and 0 < random_only[0] < without_csm[0]
    assert again == every
    assert targets and targets == [1] * len(targets)
