"""The tables in README.md and docs/*.md, generated from metrics/tables.md, never retyped.

A generated block sits between `<!-- generated from metrics/tables.md: NAME -->` and
`<!-- end generated -->`, where NAME is `headline` (the README's summary) or one of
tables.md's headings up to its colon (`Table II` is "Table II: the final imagined keyframe ..."). `seepp docs` rewrites the
blocks after the report stage has run; a test fails while a block differs from what it would write.
"""

from __future__ import annotations

import re
from pathlib import Path

from seepp.core.errors import SeeppError

BLOCK = re.compile(r"(<!-- generated from metrics/tables\.md: (?P<name>[^>]+?) -->\n)(?P<body>.*?)(<!-- end generated -->)",
                   re.DOTALL)
DOCUMENTS = ("README.md", "docs/*.md")
# The headline: the judge on each model's final imagined board, along the constrained plan (or none, for the
# models that take no plan), on both splits; chance and the paper's rows beside them.
HEADLINE_FED = ("constrained, true objects", "none: told no plan", "n/a", "blind GPT-2-medium")


def sections(tables: str) -> dict[str, list[str]]:
    """tables.md's '## ' headings -> the lines of the markdown table under each."""
    found, heading = {}, None
    for line in tables.splitlines():
        if line.startswith("## "):
            heading = line[3:].strip()
            found[heading] = []
        elif heading and line.startswith("|"):
            found[heading].append(line)
    return found


def table(tables: str, name: str) -> list[str]:
    matches = [lines for heading, lines in sections(tables).items() if (heading == name or heading.startswith(name + ":")) and lines]
    if len(matches) != 1:
        raise SeeppError(f"metrics/tables.md: {len(matches)} tables whose heading starts with {name!r}")
    return matches[0]


def cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


HEADLINE_COLUMNS = ("model", "split", "planner fed", "letter %", "letter & color %",
                    "judge's ceiling: the true final keyframe %", "OCR (the loop's reader), letter & color %")


def headline(tables: str) -> list[str]:
    """Table II cut to its headline: model, split, the judge's letter % and letter & color % of the final imagined
    board, its ceiling, and the OCR's letter & color % beside it."""
    header, _, *rows = (cells(line) for line in table(tables, "Table II"))
    at = {name: header.index(name) for name in HEADLINE_COLUMNS}
    out = ["| " + " | ".join(HEADLINE_COLUMNS) + " |", "|" + "---|" * len(HEADLINE_COLUMNS)]
    for row in rows:
        if row[at["planner fed"]] in HEADLINE_FED:
            out.append("| " + " | ".join(row[at[name]] for name in at) + " |")
    return out


def block(tables: str, name: str) -> str:
    lines = headline(tables) if name == "headline" else table(tables, name)
    return "\n".join(lines) + "\n"


def refresh(root: Path, write: bool) -> list[Path]:
    """The documents whose generated blocks differ from metrics/tables.md (rewritten when `write`)."""
    tables = (root / "metrics" / "tables.md").read_text()
    stale = []
    for path in sorted({p for pattern in DOCUMENTS for p in root.glob(pattern)}):
        text = path.read_text()
        new = BLOCK.sub(lambda m: m.group(1) + block(tables, m.group("name")) + m.group(4), text)
        if new != text:
            stale.append(path)
            if write:
                path.write_text(new)
    return stale
