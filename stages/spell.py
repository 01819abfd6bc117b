"""DVC stage `spell`: see, plan, predict, act on the split's test scenes -> metrics/spell.json.

Each test video's initial frame goes through the loop (seepp.agent): the OCR lists its objects,
the planner writes `spell.k` free plans, the video model imagines each, and each way of choosing
(the greedy plan alone, the imagination check, the symbolic check) is executed in pybullet on
the video's own scene. The report's Table III. The loop runs twice: with the OCR as its reader (the
inventory and the acceptance), and with the independent judge in its place (`judge_as_reader`), so
a gain that leans on the copy-trained reader shows as such.
"""

from seepp.agent.evaluate import evaluate_spelling
from seepp.agent.spell import predictor_imagine
from seepp.core.errors import run_stage
from seepp.core.files import write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import JUDGE_DIR, LOST_SCENES_DIR, MANIFEST_DIR, OCR_DIR, PLANNER_DIR, SPELL_METRICS, VIDEO_DIR
from seepp.core.progress import progress_bar
from seepp.core.tracking import tracked_run
from seepp.core.workers import default_workers
from seepp.data.manifest import read_frames, read_videos
from seepp.data.splits import train_test
from seepp.evaluation.failures import write_lost_scenes
from seepp.ocr.model import OcrReader
from seepp.planner.decoding import Planner
from seepp.sim.world import World
from seepp.video.data import read_sequences
from seepp.video.imagine import VideoPredictor


def main():
    params = load_params()
    split, spell = params.split, params.spell
    predictor = VideoPredictor(VIDEO_DIR, expected=params.model)
    _, test = train_test(read_videos(MANIFEST_DIR).to_pylist(), split)
    initial = [video[0].permute(1, 2, 0).numpy() for video in read_sequences(read_frames(MANIFEST_DIR), test,
                                                                             "keyframe").frames]
    world, planner, imagine = World(64), Planner(PLANNER_DIR), predictor_imagine(predictor)
    readers = {"ocr": OcrReader(OCR_DIR), "judge": OcrReader(JUDGE_DIR, stage="judge")}
    with tracked_run("spell", {"seed": params.seed, "split": split, "model": predictor.kind,
                               "spell": as_mapping(spell)}) as run:
        by_reader, lost = {}, []
        try:
            for name, reader in readers.items():
                with progress_bar(f"spell {predictor.kind}, {name} as reader", total=len(test)) as advance:
                    by_reader[name] = evaluate_spelling(planner, reader, imagine, world, test, initial, spell.k,
                                                        spell.checks, params.seed, advance, workers=default_workers(),
                                                        lost=lost if name == "ocr" else None)
        finally:
            world.close()
        judged = by_reader["judge"]
        metrics = {"model": predictor.kind, "split": split, **by_reader["ocr"],
                   "judge_as_reader": {key: judged[key] for key in ("success", "seen", "against_free_plan", "paired",
                                                                     "fidelity")}}
        run.log_metrics(metrics)
    write_metrics(SPELL_METRICS, metrics, first=("success", "fidelity"))
    write_lost_scenes(lost, LOST_SCENES_DIR, predictor.kind, split, max(spell.checks))
    best = max(spell.checks)
    ways = metrics["success"]
    print(f"spell: {predictor.kind} on {len(test)} {split} test scenes: free plan {ways['free_plan']['success']}%, "
          f"imagination-checked (K = {best}) {ways[f'imagined_k{best}']['success']}%, symbolic check "
          f"{ways[f'symbolic_k{best}']['success']}%")


if __name__ == "__main__":
    run_stage(main)
