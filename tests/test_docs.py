"""The README and docs/: short, linked, and their tables generated from metrics/tables.md."""

import re
import shutil
from pathlib import Path

from seepp.report.docs import headline, refresh

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def documents() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_readme_stays_a_ten_minute_read():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def test_every_relative_link_of_the_docs_resolves():
    broken = [f"{path.relative_to(ROOT)}: {target}" for path in documents()
              for target in LINK.findall(path.read_text())
              if "://" not in target and not (path.parent / target).exists()]
    assert not broken, broken


def test_every_generated_table_matches_metrics_tables_md():
    assert refresh(ROOT, write=False) == [], "run `seepp docs` after the report stage"


def test_a_changed_table_makes_the_docs_stale_until_rewritten(tmp_path):
    (tmp_path / "metrics").mkdir()
    (tmp_path / "docs").mkdir()
    tables = (ROOT / "metrics" / "tables.md").read_text()
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    shutil.copy(ROOT / "docs" / "results.md", tmp_path / "docs" / "results.md")
    # the headline's letter & color cell of See-PP copy, whatever the committed run scored
    cell = next(row for row in headline(tables) if row.startswith("| See-PP copy")).split(" | ")[4]
    (tmp_path / "metrics" / "tables.md").write_text(tables.replace(cell, "12.34 [1, 2] of 3728"))
    assert refresh(tmp_path, write=False) == [tmp_path / "README.md", tmp_path / "docs" / "results.md"]
    assert refresh(tmp_path, write=True) and refresh(tmp_path, write=False) == []
    assert "12.34 [1, 2] of 3728" in (tmp_path / "README.md").read_text()


def test_the_headline_keeps_each_models_constrained_row_and_the_papers():
    rows = headline((ROOT / "metrics" / "tables.md").read_text())[2:]
    fed = {row.split(" | ")[2] for row in rows}
    assert fed <= {"constrained, true objects", "none: told no plan", "n/a", "blind GPT-2-medium"}
    assert any(row.startswith("| See-PP copy") for row in rows) and any("the paper" in row for row in rows)
