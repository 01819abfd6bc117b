"""The planner on a split's test videos (metrics/planner.json): its plans judged against the word,
and executed in the simulator on each video's own scene."""

from __future__ import annotations

from seepp.core.grammar import N_SLOTS
from seepp.core.numbers import percent
from seepp.core.plans import correct_actions, is_valid
from seepp.sim.execute import scene_from_video, spells_in_simulator
from seepp.sim.world import World

PAPER = {"action_success": 93.72, "task_success": 86.99}  # GPT-2-medium, 442 test words


def _evaluate_decoding(planner, world: World, train_words: set[str], test_videos: list[dict],
                       constrained: bool, advance) -> dict:
    from seepp.data.manifest import video_objects

    by_color = planner.scene_aware
    per_word: dict[str, tuple[int, bool]] = {}
    unparsed = simulated = color_steps = color_matches = 0
    valid_by_letters = {"repeated": [0, 0], "distinct": [0, 0]}  # [valid plans, videos]
    for video in test_videos:
        word, objects = video["word"], video_objects(video)
        actions = planner.plan(word, objects, constrained=constrained)[0]
        if actions is None:
            unparsed += 1
            actions = []
        if word not in per_word:  # the paper's unit: each unique test word once
            per_word[word] = (correct_actions(word, actions), is_valid(word, actions))
        tally = valid_by_letters["repeated" if len(set(word)) < len(word) else "distinct"]
        tally[0] += is_valid(word, actions)
        tally[1] += 1
        color_steps += len(actions)
        color_matches += sum(a.obj in objects for a in actions)
        simulated += bool(actions) and spells_in_simulator(world, scene_from_video(video), actions, by_color)
        advance()

    def summary(words):
        return {"words": len(words),
                "action_success": percent(sum(per_word[w][0] for w in words), N_SLOTS * len(words)),
                "task_success": percent(sum(per_word[w][1] for w in words), len(words))}

    metrics = {
        "test_words": summary(list(per_word)),
        "novel_test_words": summary([w for w in per_word if w not in train_words]),
        "unparsed_plans": unparsed,
        "simulator_spelled": percent(simulated, len(test_videos)),
        # per video, since a scene-aware planner must choose between a scene's same-letter objects
        "videos_by_letters": {kind: {"videos": n, "valid_plans": percent(valid, n)}
                              for kind, (valid, n) in valid_by_letters.items()},
    }
    if by_color:
        metrics["scene_color_match"] = percent(color_matches, color_steps)
    return metrics


def evaluate(planner, train_videos: list[dict], test_videos: list[dict], image_size: int,
             show_progress: bool = True) -> dict:
    """metrics/planner.json: the paper's measures on the test side's unique words, the
    same on words never seen in training, and every test video's plan executed by the
    scripted policy in pybullet on the video's own scene; for free (greedy) decoding,
    the language model alone, and for grammar-constrained decoding."""
    from seepp.core.progress import progress_bar

    train_words = {v["word"] for v in train_videos}
    world = World(image_size)
    try:
        with progress_bar("planner eval", total=2 * len(test_videos), enabled=show_progress) as advance:
            metrics = {mode: _evaluate_decoding(planner, world, train_words, test_videos, mode == "constrained", advance)
                       for mode in ("free", "constrained")}
    finally:
        world.close()
    return metrics | {"test_videos": len(test_videos),
                      "simulator_matched_by": "letter and color" if planner.scene_aware else "letter",
                      "paper": PAPER}
