"""Model against model on the same test videos: the paired bootstrap of the judge's final-board reading,
the video the unit (its samples and slots are not independent)."""

from __future__ import annotations

from itertools import combinations

from seepp.core.paths import VIDEO_PER_VIDEO
from seepp.core.registry import SPLITS
from seepp.core.stats import p_value, paired_bootstrap
from seepp.report.runs import Run, distinct_runs


def judged_videos(run: Run) -> dict[str, float]:
    """Video id -> percent of its final-board slots the judge read right (the run's per-video records;
    {} for a run evaluated before them)."""
    records = run.json(str(VIDEO_PER_VIDEO)) or {}
    return {v["video_id"]: 100 * v["judge"]["hits"] / v["judge"]["slots"] for v in records.get("videos", [])
            if v.get("judge", {}).get("slots")}


def paired_table(runs: list[Run]) -> str | None:
    """A row per pair of judged runs on one split, on the test videos both scored; None where no split has two."""
    rows = []
    judged = [(run, scores) for run in distinct_runs(runs) if (scores := judged_videos(run))]
    for split in SPLITS:
        for (a, first), (b, second) in combinations([(r, s) for r, s in judged if r.key[1] == split], 2):
            common = sorted(set(first) & set(second))
            if not common:
                continue
            test = paired_bootstrap([first[v] for v in common], [second[v] for v in common])
            low, high = test["interval"]
            rows.append(f"| {split} | {a.label} ({a.name}) | {b.label} "
                        f"({b.name}) | {test['videos']} | {test['difference']:+.2f} [{low:+.2f}, {high:+.2f}] | "
                        f"{p_value(test['p'])} | {test['verdict']} |")
    if not rows:
        return None
    return "\n".join(["| split | first | second | test videos | difference, points [95 % interval] | p | verdict |",
                      "|---|---|---|---|---|---|---|", *rows])
