"""The pictured failures' HTML, shared by the report's failure page (seepp.report.failures) and the
robustness suite's (seepp.report.robustness): a figure per picture seepp.evaluation.failures wrote, captioned
with what was read and why it failed. Nothing is loaded but the PNGs beside the page."""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

from seepp.evaluation.failures import FAILURES_INDEX

STYLE = ("body{font-family:sans-serif;margin:2em;max-width:90em}figure{margin:1em 0}img{height:8em;"
         "image-rendering:pixelated}figcaption{font-size:.85em;max-width:60em}dt{font-weight:bold}"
         "dd{margin:0 0 .2em 1em}")


def read_index(folder: Path) -> dict | None:
    """A folder's failures.json, or None where its stage has not written one."""
    try:
        return json.loads((folder / FAILURES_INDEX).read_text())
    except (OSError, ValueError):
        return None


def figure(page: Path, folder: Path, entry: dict, caption: list[tuple[str, str]]) -> str:
    image = Path(os.path.relpath(folder / f"{entry['video_id']}.png", page.parent)).as_posix()
    rows = "".join(f"<dt>{html.escape(name)}</dt><dd>{html.escape(value)}</dd>" for name, value in caption)
    return (f'<figure id="{html.escape(entry["video_id"])}"><img src="{html.escape(image)}" alt="{html.escape(entry["word"])}">'
            f"<figcaption><dl>{rows}</dl></figcaption></figure>")


def _spell_again(entry: dict, index: dict) -> str:
    return (f"replay: seepp spell \"Spell the word {entry['word']}\" --scene {entry['video_id']} "
            f"--sample-seed {entry['sample_seed']} --k {index['k']}")


def lost_figures(page: Path, folder: Path, index: dict, replay=_spell_again) -> list[str]:
    """A figure per scene of a lost-scenes index (seepp.evaluation.failures.write_lost_scenes) in `folder`;
    `replay(entry, index)`: how to run the scene again."""
    return [figure(page, folder, e, [
        ("scene", f"{e['video_id']}: spell {e['word']} ({replay(e, index)})"),
        ("why", e["why"]),
        ("the OCR listed", ", ".join(e["seen"])), ("the scene holds", ", ".join(e["objects"])),
        *[(f"plan {i + 1}{' (chosen)' if e['accepted'] and i == 0 else ''}", f"{plan}; imagined board read: {read}")
          for i, (plan, read) in enumerate(zip(e["plans"], e["imagined_read"]))]]) for e in index["entries"]]
