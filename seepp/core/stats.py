"""Intervals and paired tests: the one place the project's claims are decided. Comparisons are drawn
on the same test scenes and paired; a difference whose p-value is above ALPHA is written "no
significant difference"."""

from __future__ import annotations

from math import comb

import numpy as np

ALPHA = 0.05


def wilson(hits: int, total: int, z: float = 1.96) -> tuple[float, float] | None:
    """The 95 % Wilson score interval of hits/total, in percent to 2 places (None where nothing was counted):
    unlike the normal approximation it stays inside 0..100 and is honest at 0 or all hits of few slots."""
    if not total:
        return None
    p = hits / total
    centre = (p + z * z / (2 * total)) / (1 + z * z / total)
    half = z / (1 + z * z / total) * (p * (1 - p) / total + z * z / (4 * total * total)) ** 0.5
    return round(100 * max(0.0, centre - half), 2), round(100 * min(1.0, centre + half), 2)


def mcnemar_exact(first: list[bool], second: list[bool]) -> dict:
    """Two ways scored on the same scenes (success per scene): the exact two-sided McNemar test,
    a binomial test on the discordant scenes (only the first right, only the second right)."""
    if len(first) != len(second):
        raise ValueError("paired outcomes must be on the same scenes")
    b = sum(bool(x) and not y for x, y in zip(first, second))
    c = sum(bool(y) and not x for x, y in zip(first, second))
    n = b + c
    p = 1.0 if n == 0 else min(1.0, 2 * sum(comb(n, i) for i in range(min(b, c) + 1)) / 2 ** n)
    # 3 significant digits, not 4 places: a p below 1e-4 must not print as 0
    return {"scenes": len(first), "first_only": b, "second_only": c, "p": float(p_value(p)), "verdict": verdict(p, b - c)}


def p_value(p: float) -> str:
    """A p-value as the tables print it: 3 significant digits, so one below 1e-3 does not show as 0."""
    return f"{p:.3g}"


def verdict(p: float, difference: float) -> str:
    if p > ALPHA:
        return "no significant difference"
    return "first better" if difference > 0 else "second better"


def paired_bootstrap(first: np.ndarray, second: np.ndarray, seed: int = 0, draws: int = 10000) -> dict:
    """Per test video, a score of each of two models on the same videos (e.g. the share of its final-board
    slots read right): the difference of the means with a 95 % interval from resampling videos (a video's
    samples and slots are not independent, so the video is the unit), and the two-sided p-value of no
    difference (twice the share of resampled differences on the far side of 0)."""
    first, second = np.asarray(first, float), np.asarray(second, float)
    if first.shape != second.shape or first.ndim != 1 or not len(first):
        raise ValueError("paired scores must be one per video, on the same videos")
    diff = first - second
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(len(diff), size=(draws, len(diff)))].mean(1)
    # (k + 1) / (draws + 1): a resampled p-value is never 0, only below what the draws resolve
    far = min((means <= 0).sum(), (means >= 0).sum())
    p = min(1.0, 2 * (far + 1) / (draws + 1)) if diff.any() else 1.0
    low, high = np.percentile(means, [2.5, 97.5])
    return {"videos": len(diff), "difference": round(float(diff.mean()), 4),
            "interval": [round(float(low), 4), round(float(high), 4)], "p": float(p_value(p)),
            "verdict": verdict(p, float(diff.mean()))}
