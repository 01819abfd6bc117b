"""The readers' readings of imagined keyframes, summed over test videos (the evaluate stage's counts)."""

from __future__ import annotations

from seepp.core.grammar import N_SLOTS
from seepp.core.numbers import percent
from seepp.evaluation.plan_scores import (final_board_counts, final_letters, final_percentages, keyframe_counts,
                                          percentages, slots_agreeing)


class ReadingTally:
    """The readers' readings of one feed's imagined keyframes, summed over test videos: the OCR's of every
    keyframe, the judge's of the final one (where a judge is given: `judged`)."""

    def __init__(self, judged: bool = False):
        self.judged_by_judge = judged  # a feed whose every plan failed has no reading, yet the judge's slots count
        self.counts, self.finals, self.unplanned, self.unexecutable = [], [], 0, 0
        self.judged, self.judge_counts, self.read_final, self.failed_slots, self.agreeing = [], [], [], 0, 0

    def add(self, readings: list[list], plan, word: str, judged: list[list] | None = None) -> None:
        """readings, judged: per sample, the OCR's and the judge's readings of its keyframes (`read_samples`)."""
        for s, sample in enumerate(readings):
            if plan is not None:
                self.counts.append(keyframe_counts([r.board for r in sample[1:]], plan))
            self.finals.append(final_letters(sample[-1].board, word))
            self.read_final.append(final_board_counts(sample[-1].board, plan, word))
            if judged is not None:
                if plan is not None:
                    self.judge_counts.append(keyframe_counts([r.board for r in judged[s][1:]], plan))
                self.judged.append(final_board_counts(judged[s][-1].board, plan, word))
                self.agreeing += slots_agreeing(judged[s][-1].board, sample[-1].board)

    def fail(self, samples: int, unparsed: bool) -> None:
        """A plan that did not parse (or could not execute): no board to score, its slots counted wrong."""
        self.unplanned += unparsed
        self.unexecutable += not unparsed
        self.failed_slots += N_SLOTS * samples

    def merge(self, other: ReadingTally) -> None:
        for name in ("counts", "finals", "unplanned", "unexecutable", "judged", "judge_counts", "read_final",
                     "failed_slots", "agreeing"):
            setattr(self, name, getattr(self, name) + getattr(other, name))

    def curve(self, counts: list | None = None) -> list[dict]:
        """Per keyframe, the OCR's readings (or `counts`, the judge's) against the plan."""
        counts = self.counts if counts is None else counts
        return [{"keyframe": k + 1, **{key: row[key] for key in ("slots", "letter", "color", "both")}}
                for k in range(N_SLOTS) for row in [percentages([c[k] for c in counts])]]

    def final_board(self) -> dict:
        """The final board by each reader, every test item counted; the judge's is the headline."""
        scored = self.read_final or self.failed_slots
        board = {"by_ocr": final_percentages(self.read_final, self.failed_slots) if scored else "n/a"}
        if self.judged_by_judge:
            board["by_judge"] = final_percentages(self.judged, self.failed_slots)
            board["by_judge_per_keyframe"] = self.curve(self.judge_counts) if self.judge_counts else "n/a"
            board["readers_agree"] = {"slots": N_SLOTS * len(self.judged),
                                      "percent": percent(self.agreeing, N_SLOTS * len(self.judged))}
        return board

    def per_video(self) -> dict:
        """One video's final-board hits and slots by each reader (letter & color; told no plan, letter), every
        sample and failed plan counted: the unit a paired bootstrap between models resamples."""
        out = {}
        readers = (("judge", self.judged),) * self.judged_by_judge + (("ocr", self.read_final),)
        for name, counts in readers:
            if counts or self.failed_slots:
                key = "both" if not counts or counts[0]["both"] is not None else "letter"
                out[name] = {"hits": sum(c[key] for c in counts), "slots": sum(c["slots"] for c in counts)
                             + self.failed_slots}
        return out

    def scores(self, how: str) -> dict:
        return {"how": how, "per_keyframe": self.curve() if self.counts else "n/a",
                "all_keyframes": percentages([c for video in self.counts for c in video]) if self.counts else "n/a",
                "final_board": self.final_board(),
                "plans_not_parsed": self.unplanned,
                "plans_not_executable": self.unexecutable,  # free decoding: a step that cannot be done
                "final_frame_letter": {"slots": N_SLOTS * len(self.finals),
                                       "accuracy": percent(sum(self.finals), N_SLOTS * len(self.finals))}}
