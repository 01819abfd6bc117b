"""Table III (beyond the paper): the see-plan-predict-act loop, per run and per reader it ran with, with
the exact McNemar test of each comparison it draws on the same scenes."""

from __future__ import annotations

from seepp.core.paths import SPELL_METRICS
from seepp.report.runs import Run, distinct_runs
from seepp.core.stats import p_value, wilson


def _count_cell(hits: int, total: int) -> str:
    """hits of total as a percentage with its 95 % Wilson interval."""
    if not total:
        return "n/a"
    low, high = wilson(hits, total)
    return f"{100 * hits / total:.2f} [{low:.2f}, {high:.2f}]"


def _paired_cell(spell: dict, name: str) -> str:
    """A paired comparison's discordant scenes, exact McNemar p and verdict (runs saved before it: n/a)."""
    test = spell.get("paired", {}).get(name)
    if not test:
        return "n/a"
    return f"{test['first_only']} / {test['second_only']}, p = {p_value(test['p'])}: {test['verdict']}"


def _loop_rows(spell: dict) -> list[tuple[str, dict]]:
    """The loop with each reader it was run with: the OCR, and the judge where the run has it."""
    rows = [("OCR", spell)]
    if "judge_as_reader" in spell:
        rows.append(("judge", {**spell["judge_as_reader"], "test_videos": spell["test_videos"]}))
    return rows


def table_three(runs: list[Run]) -> str | None:
    """Table III (beyond the paper): the see-plan-predict-act loop on each run's test scenes
    (metrics/spell.json), once per reader it was run with; None where no run has one."""
    spelled = [(run, spell) for run in distinct_runs(runs) if (spell := run.json(str(SPELL_METRICS)))]
    if not spelled:
        return None
    checks = spelled[0][1]["checks"]
    top = max(checks)
    ways = [("free_plan", "free plan alone, K = 1")] + [
        (f"{way}_k{k}", f"{label}, K = {k}") for k in checks
        for way, label in (("symbolic", "symbolic check"), ("imagined", "imagination check"),
                           ("any_valid", "ceiling: a valid plan among K"))]
    lines = ["| model | split | run | loop's reader | scenes | " + " | ".join(f"{label} %" for _, label in ways)
             + f" | imagined = executed board % | objects seen exactly % | imagination vs free plan, K = {top}: "
               f"only one / only the other, exact McNemar | imagination vs symbolic check, K = {top} |",
             "|---|---|---|---|---|" + "---|" * (len(ways) + 4)]
    for run, whole in spelled:
        split = run.key[1]
        for reader, spell in _loop_rows(whole):
            scores = spell["success"]
            cells = [_count_cell(scores[way]["successes"], scores[way]["videos"]) if way in scores else "n/a"
                     for way, _ in ways]
            fidelity, seen = spell["fidelity"], spell.get("seen")  # runs saved before seen
            against = spell.get("against_free_plan", {}).get(f"imagined_k{top}")
            versus_free = _paired_cell(spell, f"imagined_k{top}_vs_free_plan")
            if versus_free == "n/a" and against:  # saved before the paired tests: the discordant counts alone
                versus_free = f"{against['rescued']} / {against['lost']}, p not computed"
            lines.append(f"| {run.label} | {split} | {run.name} | {reader} | {whole['test_videos']} | "
                         + " | ".join(cells) + f" | {_count_cell(fidelity['board_matches'], fidelity['plans'])} of "
                         f"{fidelity['plans']} | "
                         f"{_count_cell(seen['scenes'], whole['test_videos']) if seen else 'n/a'} | {versus_free} | "
                         f"{_paired_cell(spell, f'imagined_k{top}_vs_symbolic_k{top}')} |")
    return "\n".join(lines)
