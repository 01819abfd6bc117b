"""Two robustness suite runs on the same scenes, a fix's before and after, compared scene by scene.

A suite run keeps each scene's outcome (`per_scene` in metrics/robustness.json), and a condition's scenes are
the same in every run of the same seed range (scene i of a condition is drawn from its stream and i alone, so
an 80-scene run's scenes are a 200-scene run's first 80): the comparison pairs them by video id and tests the
change with the exact McNemar test, as the loop is tested against the free plan.
"""

from __future__ import annotations

from seepp.core.errors import SeeppError
from seepp.core.numbers import percent
from seepp.core.stats import mcnemar_exact

COMPARED = ("loop", "free_plan", "symbolic")  # the per-scene measures a run keeps


def condition_rows(metrics: dict) -> dict[str, dict]:
    """Condition name -> its scores: the control, then each axis at each strength ("font-mild", ...)."""
    return {"control": metrics["control"]} | {f"{axis}-{strength}": row for axis, rows in metrics["axes"].items()
                                              for strength, row in rows.items()}


def _outcomes(row: dict, measure: str) -> dict[str, bool]:
    return {video: bit == "1" for video, bit in zip(row["per_scene"]["videos"], row["per_scene"][measure])}


def check_comparable(before, seeds: str) -> None:
    """Refuse, before any scene is rendered, a before run that cannot be paired with a run on `seeds`."""
    if not isinstance(before, dict) or not {"options", "control", "axes"} <= before.keys():
        raise SeeppError("the before file is not a robustness run (seepp robust --json)")
    if before["options"].get("seeds", "suite") != seeds:
        raise SeeppError(f"the before run is on the {before['options'].get('seeds', 'suite')} seeds, this one on "
                         f"the {seeds} seeds: their scenes differ")
    for name, row in condition_rows(before).items():
        if "per_scene" not in row:
            raise SeeppError(f"the before run's {name} has no per-scene outcomes (a run before they were kept): "
                             "run it again")


def before_after(before: dict, after: dict) -> dict:
    """Each condition both runs hold -> per measure its rate before and after on the scenes both ran, and the
    exact McNemar test (first: after, second: before)."""
    check_comparable(before, after["options"]["seeds"])
    old_rows = condition_rows(before)
    compared = {}
    for name, new in condition_rows(after).items():
        if name not in old_rows:
            continue
        row = {}
        for measure in COMPARED:
            old, now = _outcomes(old_rows[name], measure), _outcomes(new, measure)
            videos = [video for video in now if video in old]
            first, second = [now[v] for v in videos], [old[v] for v in videos]
            row[measure] = {"scenes": len(videos), "before": percent(sum(second), len(videos)),
                            "after": percent(sum(first), len(videos)), "paired": mcnemar_exact(first, second)}
        compared[name] = row
    return compared


def markdown_lines(compared: dict) -> list[str]:
    """The comparison as docs/robustness.md's before/after table."""
    lines = ["| condition | scenes | loop before | loop after | p (only after / only before) | free plan before | "
             "free plan after | p (only after / only before) |", "|---|---|---|---|---|---|---|---|"]
    for name, row in compared.items():
        cells = [name.replace("-", " "), str(row["loop"]["scenes"])]
        for measure in ("loop", "free_plan"):
            m, paired = row[measure], row[measure]["paired"]
            cells += [str(m["before"]), str(m["after"]), f"{paired['p']:.3g} ({paired['first_only']} / "
                                                         f"{paired['second_only']})"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def summary_lines(compared: dict) -> list[str]:
    """The comparison in 80 columns: each condition's loop and free plan before -> after, and p."""
    lines = [f"{'condition':<21}{'loop':>15}{'p':>9}{'free plan':>15}{'p':>9}"]
    for name, row in compared.items():
        cells = "".join(f"{row[m]['before']:>7}->{row[m]['after']:<6}{row[m]['paired']['p']:>9.3g}"
                        for m in ("loop", "free_plan"))
        lines.append(f"{name:<21}{cells}")
    return lines
