"""The robustness suite's conditions and scenes: each axis at a mild and a strong strength, and the matched
in-distribution control, rendered fresh (seeds of their own: never a training, validation or test scene).

An axis either changes what a frame shows (a Look: seepp.sim.shifted) on scenes of the split's test-side
words, or changes the words (a letter repeated, the split's rarest letters) on the training world. A
condition's scene i is rendered in its looks[i % len(looks)], so a shift that has a sign (the camera's
field of view, the letters' size) is tried both ways. The strengths are the issue's, fixed before any
score was seen: "mild" is not chosen to pass.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np
import pyarrow as pa

from seepp.core.errors import SeeppError
from seepp.core.grammar import LETTERS, WORD_LENGTH
from seepp.core.workers import map_forked
from seepp.data import schemas
from seepp.data.render import VideoJob, episode_rows, plan_videos, render_video
from seepp.data.manifest import assign_splits
from seepp.data.side_render import STREAM_BASE
from seepp.sim.shifted import Look, ShiftedWorld, shifted_scene

# Fonts no model, reader or glyph prior sees (tested against seepp.text.glyph_clip's and the scene's).
FONTS = {"mild": "DejaVuSans-BoldOblique.ttf", "strong": "STIXGeneralBolIta.ttf"}
TEST_WORDS = "test"  # a condition on the split's test-side words


@dataclass(frozen=True)
class Condition:
    axis: str
    strength: str  # control | mild | strong
    looks: tuple[Look, ...] = (Look(),)
    words: str = TEST_WORDS  # TEST_WORDS, or "repeats:N" (a letter N times), or "rare:N" (N rarest letters)

    @property
    def name(self) -> str:
        return "control" if self.axis == "control" else f"{self.axis}-{self.strength}"


def _both_ways(strength: float, make) -> tuple[Look, ...]:
    return make(strength), make(-strength)


def _camera(tilt: float, shift: float, fov: float) -> tuple[Look, ...]:
    """Turned, moved (diagonally) and widened one way, then the other."""
    d = shift / math.sqrt(2)
    return tuple(Look(camera_tilt=s * tilt, camera_shift=(s * d, s * d), camera_fov=s * fov) for s in (1, -1))


AXES: dict[str, dict[str, Condition]] = {
    "font": {s: Condition("font", s, (Look(font=FONTS[s]),)) for s in ("mild", "strong")},
    "camera": {s: Condition("camera", s, _camera(tilt, shift, fov))
               for s, tilt, shift, fov in (("mild", 3, 0.02, 5), ("strong", 8, 0.05, 10))},
    "light": {s: Condition("light", s, _both_ways(turn, lambda t, f=f: Look(light_turn=t, light_scale=f, shadows=True)))
              for s, turn, f in (("mild", 30, 0.75), ("strong", 90, 0.5))},
    "colors": {s: Condition("colors", s, _both_ways(hue, lambda h: Look(hue_turn=h)))
               for s, hue in (("mild", 30), ("strong", 90))},
    "board_pose": {s: Condition("board_pose", s, _both_ways(turn, lambda t: Look(board_turn=t)))
                   for s, turn in (("mild", 10), ("strong", 25))},
    "letter_size": {s: Condition("letter_size", s, (Look(letter_scale=1 + d), Look(letter_scale=1 - d)))
                    for s, d in (("mild", 0.10), ("strong", 0.20))},
    "repeats": {s: Condition("repeats", s, words=f"repeats:{n}") for s, n in (("mild", 3), ("strong", 4))},
    "rare_letters": {s: Condition("rare_letters", s, words=f"rare:{n}") for s, n in (("mild", 3), ("strong", 4))},
    # last, so the axes before it keep their seed streams: 8 / 12 objects on the table in place of 6
    "clutter": {s: Condition("clutter", s, (Look(extra_objects=n),)) for s, n in (("mild", 2), ("strong", 6))},
}
CONTROL = Condition("control", "control")
STRENGTHS = ("mild", "strong")
STREAM = STREAM_BASE + 100  # past the sides' streams (STREAM_BASE + 1..4)
# The suite's scenes, and another range of the same conditions where a fix is tuned (never on the suite's own)
SEED_RANGES = {"suite": STREAM, "tuning": STREAM_BASE + 200}


def conditions(axes: tuple[str, ...], strengths: tuple[str, ...] = STRENGTHS) -> list[Condition]:
    """The control, then each named axis at each of `strengths`."""
    unknown = [a for a in axes if a not in AXES]
    if unknown:
        raise SeeppError(f"robustness: no axis {unknown[0]!r}; the axes: {', '.join(AXES)}")
    return [CONTROL, *(AXES[a][s] for a in axes for s in strengths)]


def _stream(condition: Condition, seeds: str) -> int:
    order = ["control", *(f"{a}-{s}" for a in AXES for s in STRENGTHS)]
    return SEED_RANGES[seeds] + order.index(condition.name)


def split_words(data, split: str) -> tuple[list[str], list[str]]:
    """The split's (training-side, test-side) words, a word per dataset video."""
    words = [job.word for job in plan_videos(data)]
    sides = dict(zip(("random", "unseen"), assign_splits(words, data)))[split]
    return [w for w, s in zip(words, sides) if s == "train"], [w for w, s in zip(words, sides) if s == "test"]


def condition_words(condition: Condition, data, split: str, n: int, seeds: str = "suite") -> list[str]:
    """n words for the condition, drawn from its own seed stream in the `seeds` range (SEED_RANGES)."""
    rng = np.random.default_rng([data.seed, _stream(condition, seeds), 0])
    train, test = split_words(data, split)
    if condition.words == TEST_WORDS:
        return [test[i] for i in rng.integers(len(test), size=n)]
    kind, count = condition.words.split(":")
    count = int(count)
    seen = Counter(ch for w in train for ch in w)
    letters = [ch for ch in LETTERS if seen[ch]]
    rare = sorted(letters, key=lambda ch: (seen[ch], ch))[:6]  # the split's six rarest letters in training
    words = []
    for _ in range(n):
        if kind == "repeats":
            repeated, other = rng.choice(letters, size=2, replace=False)
            word = [repeated] * count + [other] * (WORD_LENGTH - count)
        else:
            common = [ch for ch in letters if ch not in rare]
            word = list(rng.choice(rare, size=count)) + list(rng.choice(common, size=WORD_LENGTH - count))
        words.append("".join(word[i] for i in rng.permutation(WORD_LENGTH)))
    return words


def render_condition(condition: Condition, data, render, split: str, n: int, workers: int = 1,
                     advance=lambda n=1: None, seeds: str = "suite") -> tuple[list[dict], pa.Table]:
    """The condition's n scenes, keyframes only -> (video rows, as the manifest's; their frames table)."""
    words = condition_words(condition, data, split, n, seeds)
    code = ("c" if condition.axis == "control" else condition.axis[:2] + condition.strength[0]) + seeds[0] * (
        seeds != "suite")  # a tuning scene's id says so: rclm00000 is the suite's, rclmt00000 the tuning range's
    render = replace(render, dense=False)
    worlds = [ShiftedWorld(render.image_size, look) for look in condition.looks]
    try:
        def one(i: int):
            look = condition.looks[i % len(condition.looks)]
            job = VideoJob(i, words[i], stream=(_stream(condition, seeds),), prefix=f"r{code}")
            episode, rejected = render_video(worlds[i % len(worlds)], job, data, render, sample=shifted_scene(look))
            return episode_rows(job, episode, rejected)
        rows = map_forked(one, n, workers, advance)
    finally:
        for world in worlds:
            world.close()
    videos = [video | {"split_random": condition.name, "split_unseen": condition.name} for video, _ in rows]
    frames = pa.Table.from_pylist([frame for _, rows_ in rows for frame in rows_], schema=schemas.FRAMES)
    return videos, frames
