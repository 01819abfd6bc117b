"""The robustness suite's figure, table and page (metrics/robustness.json, seepp.experiments.robustness_suite)."""

from __future__ import annotations

import html
from pathlib import Path

from seepp.core.files import atomic_path
from seepp.report.failure_figures import STYLE, lost_figures, read_index

FIGURE, PAGE = "robustness.png", "index.html"  # beside the lost scenes' folders

PANELS = (("loop", "the loop spells the word (pybullet)"),
          ("board_where_readable", "imagined final board, by the judge,\non the slots it reads on the truth"),
          ("ocr_ceiling", "the OCR on the true final board"))


def draw_figure(metrics: dict, path: Path) -> None:
    """Score against strength (control, mild, strong), a line per axis, a panel per measure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PANELS), figsize=(5 * len(PANELS), 4.2), sharey=True)
    control = metrics["control"]
    for panel, (measure, title) in zip(axes, PANELS):
        for axis, strengths in metrics["axes"].items():
            xs = ["control", *strengths]
            ys = [control[measure]["percent"], *(strengths[s][measure]["percent"] for s in strengths)]
            panel.plot(xs, ys, marker="o", label=axis)
        panel.set_title(title, fontsize=10)
        panel.set_ylim(0, 102)
        panel.grid(alpha=0.3)
    axes[0].set_ylabel("percent")
    axes[-1].legend(fontsize=8, loc="lower left")
    fig.suptitle(f"{metrics['model']}, {metrics['split']} split: {control['scenes']} fresh scenes per condition",
                 fontsize=11)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def _drop(row: dict, measure: str) -> str:
    drop = row["drop"][measure]
    if drop["percent"] is None:
        return "n/a"
    return f"{drop['percent']:+.1f} {'ok' if drop['meets'] else 'over'}"  # its interval: in the JSON


def summary_lines(metrics: dict) -> list[str]:
    """A plain table in 80 columns: each condition's loop success, free plan, board and OCR ceiling (percent),
    and the relative drops the targets bound, against each strength's target."""
    lines = [f"{'condition':<21}{'loop':>6}{'free':>6}{'board':>7}{'ocr':>6}   {'loop drop':<14}board drop"]
    c = metrics["control"]
    lines.append(f"{'control':<21}{c['loop']['percent']:>6}{c['free_plan']['percent']:>6}"
                 f"{c['board_where_readable']['percent']:>7}{c['ocr_ceiling']['percent']:>6}")
    for axis, strengths in metrics["axes"].items():
        for strength, row in strengths.items():
            lines.append(f"{axis + ' ' + strength:<21}{row['loop']['percent']:>6}{row['free_plan']['percent']:>6}"
                         f"{row['board_where_readable']['percent']:>7}{row['ocr_ceiling']['percent']:>6}   "
                         f"{_drop(row, 'loop'):<14}{_drop(row, 'board_where_readable')}")
    return lines


def _markdown_drop(drop: dict) -> str:
    if drop["percent"] is None:
        return "n/a"
    low, high = drop["interval"]
    return f"{drop['percent']:+.1f} [{low:+.0f}, {high:+.0f}]" + ("" if drop["meets"] else " **over**")


def markdown_lines(metrics: dict) -> list[str]:
    """docs/robustness.md's results table, from metrics/robustness.json (a test compares)."""
    lines = ["| condition | loop | free plan | loop vs free: p (only loop / only free) | symbolic | inventory exact | "
             "board, readable slots | judge / OCR ceiling | loop drop | board drop |", "|---" * 10 + "|"]
    for name, row in _rows(metrics):
        paired = row["paired"]["loop_vs_free_plan"]
        drops = [_markdown_drop(row["drop"][m]) if "drop" in row else "" for m in ("loop", "board_where_readable")]
        lines.append(f"| {name.replace('-', ' ')} | {row['loop']['percent']} | {row['free_plan']['percent']} | "
                     f"{paired['p']} ({paired['first_only']} / {paired['second_only']}) | {row['symbolic']['percent']} | "
                     f"{row['inventory']['percent']} | {row['board_where_readable']['percent']} (of "
                     f"{row['board_where_readable']['of']}) | {row['judge_ceiling']['percent']} / "
                     f"{row['ocr_ceiling']['percent']} | {drops[0]} | {drops[1]} |")
    return lines


def _rows(metrics: dict) -> list[tuple[str, dict]]:
    return [("control", metrics["control"])] + [(f"{axis}-{strength}", row) for axis, strengths in
                                               metrics["axes"].items() for strength, row in strengths.items()]


def _shift(row: dict) -> str:
    looks = "; ".join(", ".join(f"{k} {v}" for k, v in look.items()) for look in row["looks"] if look)
    words = "" if row["words"] == "test" else f"words {row['words']}"
    return "; ".join(part for part in (looks, words) if part) or "none"


def _cell(row: dict, measure: str) -> str:
    if measure not in row.get("drop", {}):
        return f"{row[measure]['percent']}"
    drop = row["drop"][measure]
    if drop["percent"] is None:
        return f"{row[measure]['percent']} (drop n/a)"
    low, high = drop["interval"] or (None, None)
    return (f"{row[measure]['percent']} (drop {drop['percent']:+.1f} [{low}, {high}], "
            f"{'meets' if drop['meets'] else 'over'} {drop['target']:g})")


def _run_again(condition: str):
    """A suite's scene i is the last of a run of i + 1 scenes (the control runs beside any axis)."""
    axis, _, strength = condition.partition("-")
    flags = "--axis font" if axis == "control" else f"--axis {axis} --strength {strength}"
    def replay(entry: dict, index: dict) -> str:
        i = int(entry["video_id"][-5:])  # seepp.data.render.VideoJob's id: a prefix, then the index
        return f"scene {i} of its condition: the last of seepp robust {flags} --scenes {i + 1}"
    return replay


def page_html(metrics: dict, folder: Path) -> str:
    """folder/index.html: the figure, every condition's scores and drops, and each condition's lost scenes
    (the pictures run_suite wrote into folder/CONDITION/), each with what the OCR read and why it failed."""
    page = Path(folder) / PAGE
    measures = ("loop", "free_plan", "symbolic", "board_where_readable", "ocr_ceiling", "judge_ceiling", "inventory")
    head = "".join(f"<th>{m}</th>" for m in ("condition", "shift", *measures))
    rows = "".join(f'<tr><td><a href="#{name}">{name}</a></td><td>{html.escape(_shift(row))}</td>'
                   + "".join(f"<td>{_cell(row, m)}</td>" for m in measures) + "</tr>" for name, row in _rows(metrics))
    sections = []
    for name, row in _rows(metrics):
        index = read_index(Path(folder) / name)
        figures = [] if index is None else lost_figures(page, Path(folder) / name, index, _run_again(name))
        lost = row["scenes"] - row["loop"]["hits"]
        sections.append(f'<h2 id="{name}">{name}: {lost} of {row["scenes"]} scenes lost, {len(figures)} shown</h2>'
                        f"<p>shift: {html.escape(_shift(row))}</p>" + "".join(figures))
    how = "".join(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in metrics["how"].items())
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>See-PP robustness</title><style>{STYLE}"
            "table{border-collapse:collapse;font-size:.85em}td,th{border:1px solid #ccc;padding:.2em .4em}</style>"
            f"</head><body><h1>Where it breaks: {html.escape(metrics['model'])}, {html.escape(metrics['split'])} "
            f"split, {metrics['control']['scenes']} fresh scenes per condition</h1>"
            f'<img src="{FIGURE}" alt="score against strength" style="height:auto;max-width:100%">'
            f"<table><tr>{head}</tr>{rows}</table><dl>{how}</dl>{''.join(sections)}</body></html>")


def write_page(metrics: dict, folder: Path) -> Path:
    path = Path(folder) / PAGE
    with atomic_path(path) as tmp:
        tmp.write_text(page_html(metrics, folder))
    return path
