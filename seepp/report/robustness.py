"""The robustness suite's figure and table (metrics/robustness.json, seepp.experiments.robustness_suite)."""

from __future__ import annotations

from pathlib import Path

from seepp.core.files import atomic_path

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
