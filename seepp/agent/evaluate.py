"""The `spell` stage's work: the see-plan-predict-act loop on every test scene of the split.

Each test video's initial frame is read by the OCR, the planner writes k free plans for its
task on what the OCR listed (the greedy one first), the video model imagines each distinct
plan once, and each way of choosing a plan is scored by executing its choice in pybullet on
the video's own scene (success: pybullet's board spells the word). The same k plans serve
every way, so the ways differ only in how they choose.
"""

from __future__ import annotations

from seepp.agent.spell import Candidate, best_accepted, distinct_plans, imagined_candidates, sampled_plans
from seepp.core.errors import SeeppError
from seepp.core.grammar import Action, board_word
from seepp.core.numbers import percent
from seepp.core.stats import mcnemar_exact
from seepp.core.plans import ground, is_valid
from seepp.core.workers import map_forked
from seepp.data.manifest import video_objects
from seepp.evaluation.failures import SHOWN_PLANS, board_text
from seepp.sim.execute import Execution, execute_in_simulator, scene_from_video

HOW = {
    "free_plan": "the greedy free plan executed as written (K = 1, no check)",
    "imagined": "of the first K plans (greedy, then sampled), the one whose imagined final board the OCR reads as the "
                "word and as the plan's own board (letter and color in every slot), the most confident if several; "
                "none accepted: nothing executed (a failure)",
    "symbolic": "of the first K plans, the first valid for the word that names only objects the OCR listed in the "
                "initial frame (no imagining): the reference an imagination check should approach",
    "any_valid": "the ceiling of any check: some plan of the first K is valid for the word on the scene's true "
                 "objects (decided symbolically, not executed)",
    "against_free_plan": "scenes the imagination check at K spells and the greedy free plan does not (rescued), and "
                         "the other way (lost), each lost scene with what to replay it by: seepp spell \"Spell the word "
                         "WORD\" --scene VIDEO_ID --sample-seed SAMPLE_SEED --k K",
    "seen": "test scenes whose initial frame's OCR inventory is the scene's objects exactly (letter and color, as sets)",
    "paired": "exact two-sided McNemar test on the same test scenes: first_only, second_only the scenes only the "
              "first (second) way spells; p above 0.05 is no significant difference",
    "fidelity": "over the plans executed (each choice above), how often the OCR's reading of the imagined final "
                "board equals pybullet's final board: letter and color in every slot (board), letters (word)",
}


def _first(plans: list[list[Action] | None], test) -> list[Action] | None:
    return next((plan for plan in plans if plan is not None and test(plan)), None)


def _lost_scene(world, scene, video: dict, frame, seen: list, among: list[Candidate], chosen: int | None,
                by_color: bool, sample_seed: int) -> dict:
    """A scene the imagination check did not spell, as the failure page shows it (seepp.evaluation.failures)."""
    weighed = ([among[chosen]] if chosen is not None else []) + [c for i, c in enumerate(among) if i != chosen]
    shown = weighed[:SHOWN_PLANS]
    execution = execute_in_simulator(world, scene, among[chosen].plan, by_color) if chosen is not None else None
    if not among:
        why = "the planner wrote no parsable plan"
    elif chosen is None:
        why = "no plan accepted: no imagined final board read as the word and the plan's own board"
    else:
        why = f"the chosen plan did not spell the word in pybullet (its board: {board_text(execution.board)})"
    return {"video_id": video["video_id"], "word": video["word"], "sample_seed": sample_seed, "why": why,
            "seen": [obj.concept for obj in seen], "objects": [obj.concept for obj in video_objects(video)],
            "plans": ["; ".join(action.text for action in c.plan) for c in shown], "accepted": chosen is not None,
            "imagined_read": [board_text(c.final.board) for c in shown],
            "initial": frame, "imagined": [c.keyframes[-1] for c in shown],
            "pybullet": execution.keyframes[-1] if execution is not None and execution.keyframes is not None else None}


def _spell_scene(planner, reader, imagine, world, video: dict, frame, k: int, checks: tuple[int, ...],
                 sample_seed: int, pictures: bool = False) -> dict:
    """One test scene through the loop -> what it adds to each count (`_add`), and with `pictures` the
    scene as the failure page shows it if the largest check lost it (under "failure")."""
    ways = ["free_plan"] + [f"{way}_k{n}" for n in checks for way in ("symbolic", "imagined", "any_valid")]
    successes = dict.fromkeys(ways, 0)
    acted = {way: 0 for way in ways if not way.startswith("any_valid")}  # any_valid is decided, never executed
    fidelity = {"plans": 0, "board": 0, "word": 0}
    rescued, lost = {n: 0 for n in checks}, {n: [] for n in checks}
    by_color = planner.scene_aware
    word, scene = video["word"], scene_from_video(video)
    seen = list(reader.read(frame[None])[0].inventory)
    objects = video_objects(video)
    seen_right = set(seen) == set(objects)
    plans = sampled_plans(planner, word, seen, k, sample_seed)
    distinct, unparsed, duplicates = distinct_plans(plans)
    candidates = imagined_candidates(word, frame, distinct, seen, reader, imagine, sample_seed)
    of_plan = {tuple(c.plan): c for c in candidates}
    executions: dict[tuple, Execution] = {}

    def execute(plan: list[Action] | None, way: str) -> bool:
        if plan is None:
            return False
        key = tuple(plan)
        if key not in executions:
            executions[key] = execute_in_simulator(world, scene, plan, by_color, keyframes=False)
        acted[way] += executions[key].executed
        successes[way] += executions[key].spells(word)
        return executions[key].spells(word)

    free_spelled = execute(plans[0], "free_plan")
    for n in checks:
        first_n = plans[:n]
        execute(_first(first_n, lambda p: of_plan[tuple(p)].symbolic), f"symbolic_k{n}")
        among: list[Candidate] = [of_plan[tuple(p)] for p in distinct_plans(first_n)[0]]
        chosen = best_accepted(among)
        imagined_spelled = execute(among[chosen].plan if chosen is not None else None, f"imagined_k{n}")
        if n == max(checks):
            weighed = among, chosen, imagined_spelled
        rescued[n] += imagined_spelled and not free_spelled
        if free_spelled and not imagined_spelled:
            lost[n].append({"video_id": video["video_id"], "word": word, "sample_seed": sample_seed,
                            "seen_right": seen_right, "why": "no plan accepted" if chosen is None
                            else "the chosen plan did not spell the word in pybullet"})
        successes[f"any_valid_k{n}"] += _first(first_n, lambda p: is_valid(word, p) and ground(
            p, objects, by_color) is not None) is not None
    for key, execution in executions.items():
        if execution.board is not None:
            imagined = of_plan[key].final.board
            fidelity["plans"] += 1
            fidelity["board"] += tuple(imagined) == execution.board
            fidelity["word"] += board_word(list(imagined)) == board_word(list(execution.board))
    failure = None
    if pictures and not weighed[2]:
        failure = _lost_scene(world, scene, video, frame, seen, *weighed[:2], by_color, sample_seed)
    return {"successes": successes, "acted": acted, "fidelity": fidelity, "unparsed": unparsed,
            "duplicates": duplicates, "distinct": len(distinct), "seen_exact": int(seen_right),
            "rescued": rescued, "lost": lost, "failure": failure}


def _add(total: dict, scene: dict) -> dict:
    """Counts summed, lists joined, key by key."""
    for key, value in scene.items():
        if isinstance(value, dict):
            _add(total.setdefault(key, {}), value)
        else:
            total[key] = total.get(key, [] if isinstance(value, list) else 0) + value
    return total


def paired_tests(outcomes: dict[str, list[int]], checks: tuple[int, ...]) -> dict:
    """The exact McNemar test of each comparison the report draws, on the same test scenes."""
    pairs = [(f"imagined_k{n}", "free_plan") for n in checks] + [(f"imagined_k{n}", f"symbolic_k{n}") for n in checks]
    pairs += [(f"symbolic_k{n}", "free_plan") for n in checks]
    return {f"{a}_vs_{b}": mcnemar_exact(outcomes[a], outcomes[b]) for a, b in pairs} | {"how": HOW["paired"]}


def evaluate_spelling(planner, reader, imagine, world, test_videos: list[dict], initial_frames, k: int,
                      checks: tuple[int, ...], seed: int, advance=lambda n=1: None, workers: int = 1,
                      lost: list | None = None, per_scene: dict | None = None) -> dict:
    """initial_frames[i]: test video i's first frame [64, 64, 3] uint8 -> metrics/spell.json; into `lost`, when
    given, each scene the largest check did not spell, pictured (seepp.evaluation.failures); into `per_scene`,
    when given, each way's success per scene, in test_videos' order (to pair two runs' scenes). Test scene i
    samples its plans (and imagines) from seed + i, so `workers` (seepp.core.workers) changes no count."""
    if not test_videos:
        raise SeeppError("spell: the split has no test scenes to spell")
    ways = ["free_plan"] + [f"{way}_k{n}" for n in checks for way in ("symbolic", "imagined", "any_valid")]
    scenes = map_forked(lambda i: _spell_scene(planner, reader, imagine, world, test_videos[i], initial_frames[i],
                                               k, checks, seed + i, lost is not None), len(test_videos), workers,
                        advance)
    failures = [scene.pop("failure") for scene in scenes]
    if lost is not None:
        lost.extend(failure for failure in failures if failure is not None)
    total = {}
    for scene in scenes:
        _add(total, scene)
    outcomes = {way: [scene["successes"][way] for scene in scenes] for way in ways}
    if per_scene is not None:
        per_scene.update(outcomes)
    successes, acted, fidelity = total["successes"], total["acted"], total["fidelity"]
    rescued, lost = total["rescued"], total["lost"]
    n_videos = len(test_videos)
    results = {way: {"videos": n_videos, "successes": successes[way], "success": percent(successes[way], n_videos),
                     **({"executed": acted[way]} if way in acted else {}),
                     "how": HOW[way.split("_k")[0]]} for way in ways}
    return {
        "test_videos": n_videos, "k": k, "checks": list(checks),
        "success": results,
        "seen": {"exact": percent(total["seen_exact"], n_videos), "scenes": total["seen_exact"], "how": HOW["seen"]},
        "against_free_plan": {f"imagined_k{n}": {"rescued": rescued[n], "lost": len(lost[n]), "lost_scenes": lost[n]}
                              for n in checks} | {"how": HOW["against_free_plan"]},
        "paired": paired_tests(outcomes, checks),
        "fidelity": {"plans": fidelity["plans"], "board": percent(fidelity["board"], fidelity["plans"]),
                     "board_matches": fidelity["board"], "word": percent(fidelity["word"], fidelity["plans"]),
                     "word_matches": fidelity["word"], "how": HOW["fidelity"]},
        "plans": {"distinct_per_video": round(total["distinct"] / max(n_videos, 1), 3), "unparsed": total["unparsed"],
                  "duplicates": total["duplicates"],
                  "how": "of the k plans per test scene: distinct parsed ones (each imagined once), ones that did not "
                         "parse (or are not one action per letter), repeats of an earlier one"},
    }
