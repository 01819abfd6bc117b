"""A trained planner, loaded from its folder, and grammar-constrained decoding: at each step only
the tokens that keep the text a valid plan for the word (and the scene) may be written."""

from __future__ import annotations

from pathlib import Path

import torch

from seepp.core.errors import SeeppError
from seepp.core.grammar import (
    COLORS,
    CSEP,
    N_SLOTS,
    SEP,
    Action,
    GrammarError,
    Obj,
    apply_action,
    parse_planner_sequence,
    planner_prompt,
)
from seepp.nn import training
from seepp.planner.gpt2 import GPT2, WordTokenizer, generate
from seepp.planner.letters import canonical_alphabet, inverse, rename_action, rename_obj

PAD, UNK = "[PAD]", "[UNK]"
MAX_PLAN_TOKENS = 160  # a plan is about 50 word-level tokens; a BPE base model needs more


def valid_next_actions(word: str, board: list[Obj | None], scene: list[Obj] | None) -> list[Action]:
    """Every action that keeps a plan for `word` valid from `board`: the right letter into a
    free slot next to the placed run (any slot on an empty board), as an object of the
    scene (or, without a scene, in any color not already on the board)."""
    def objects(letter):
        pool = scene if scene is not None else [Obj(c, letter) for c in COLORS]
        return [o for o in pool if o.letter == letter and o not in board]

    if all(o is None for o in board):
        return [Action(o, slot=slot) for slot in range(N_SLOTS) for o in objects(word[slot])]
    filled = [i for i, o in enumerate(board) if o is not None]
    actions = []
    if filled[0] > 0:
        actions += [Action(o, side="left", reference=board[filled[0]]) for o in objects(word[filled[0] - 1])]
    if filled[-1] < N_SLOTS - 1:
        actions += [Action(o, side="right", reference=board[filled[-1]]) for o in objects(word[filled[-1] + 1])]
    return actions


class ValidPlansOnly:
    """A logits processor for decoding (seepp.planner.gpt2.generate): only tokens that can still end
    in a valid plan survive, so a constrained plan always spells the word; the model chooses among them."""

    def __init__(self, tokenizer, word: str, scene: list[Obj] | None, prompt_length: int):
        self.tokenizer, self.word, self.scene, self.prompt_length = tokenizer, word, scene, prompt_length
        self.csep, self.eos = tokenizer.token_id(CSEP), tokenizer.eos_token_id
        self._sep_length = len(tokenizer.encode(SEP, special_tokens=False))
        self._known: dict[Action, tuple[int, ...]] = {}  # each step asks again for the same few actions

    def _ids(self, action: Action) -> tuple[int, ...]:
        if action not in self._known:
            # tokenized as it follows a separator, so BPE tokenizers see the leading space
            ids = self.tokenizer.encode(f"{SEP} {action.planner_text}", special_tokens=False)
            self._known[action] = tuple(ids[self._sep_length:])
        return self._known[action]

    def allowed(self, generated: list[int]) -> set[int]:
        board: list[Obj | None] = [None] * N_SLOTS
        steps, start = 0, 0
        while True:
            candidates = {self._ids(a): a for a in valid_next_actions(self.word, board, self.scene)}
            try:
                end = generated.index(self.csep, start)
            except ValueError:
                break
            action = candidates.get(tuple(generated[start:end]))
            if action is None:  # cannot happen under this processor; be safe
                return {self.eos}
            board = apply_action(board, action)
            steps, start = steps + 1, end + 1
        partial = tuple(generated[start:])
        allowed = {ids[len(partial)] for ids in candidates if len(ids) > len(partial) and ids[:len(partial)] == partial}
        if partial in candidates:
            allowed.add(self.eos if steps == N_SLOTS - 1 else self.csep)
        return allowed or {self.eos}

    def __call__(self, input_ids: torch.Tensor, scores: torch.Tensor) -> torch.Tensor:
        mask = torch.full_like(scores, float("-inf"))
        for row in range(input_ids.shape[0]):
            mask[row, list(self.allowed(input_ids[row, self.prompt_length:].tolist()))] = 0.0
        return scores + mask


class Planner:
    """A trained planner, loaded from its folder (transformers' format, decoded by seepp.planner.gpt2)."""

    def __init__(self, model_dir: Path):
        model_dir = Path(model_dir)
        if not (model_dir / "config.json").is_file():
            raise SeeppError(f"no planner in {model_dir}: train it with `dvc repro planner_train`")
        try:
            self.tokenizer = WordTokenizer(model_dir)
            self.model = GPT2.load(model_dir).to(training.device())
        except Exception as error:  # json, safetensors, tokenizers and state-dict errors alike
            first = str(error).strip().splitlines()[0][:160] if str(error).strip() else ""
            raise SeeppError(f"the planner in {model_dir} cannot be loaded ({type(error).__name__}: {first}): "
                             "retrain it with `dvc repro planner_train`") from None
        self.model_dir = model_dir
        self.scene_aware = bool(self.model.config.get("seepp_scene_aware", False))
        self.canonical_letters = bool(self.model.config.get("seepp_canonical_letters", False))

    def generate_texts(self, word: str, scene: list[Obj] | None, n: int = 1, seed: int = 0,
                       constrained: bool = True) -> list[str]:
        """n continuations of the prompt: greedy for n == 1, sampled otherwise; with
        `constrained`, only valid plans can be written (see ValidPlansOnly). The texts are
        the model's own: a canonical-letters planner reads and writes canonical letters."""
        if self.scene_aware and scene is None:
            raise SeeppError("this planner is scene-aware: give it a scene (--scene VIDEO_ID)")
        visible = scene if self.scene_aware else None
        prompt = planner_prompt(word, visible)
        ids = self.tokenizer.encode(prompt)
        processor = ValidPlansOnly(self.tokenizer, word, visible, len(ids)) if constrained else None
        torch.manual_seed(seed)
        new = generate(self.model, ids, n, min(MAX_PLAN_TOKENS, self.model.config["n_positions"] - len(ids)),
                       self.tokenizer.eos_token_id, self.tokenizer.pad_token_id, sample=n > 1, processor=processor)
        return [f"{prompt} {self.tokenizer.decode(row.tolist())}" for row in new]

    def plan(self, word: str, scene: list[Obj] | None = None, n: int = 1, seed: int = 0,
             constrained: bool = True) -> list[list[Action] | None]:
        """n plans, in the real letters; None where the output does not parse."""
        alphabet = canonical_alphabet(word, scene if self.scene_aware else None) if self.canonical_letters else None
        if alphabet is not None:
            word = "".join(alphabet[letter] for letter in word)
            scene = None if scene is None else [rename_obj(o, alphabet) for o in scene]
        plans = []
        for text in self.generate_texts(word, scene, n, seed, constrained):
            try:
                actions = parse_planner_sequence(text.replace(" [PAD]", ""))[1]
            except GrammarError:
                actions = None
            plans.append(actions if alphabet is None or actions is None
                         else [rename_action(a, inverse(alphabet)) for a in actions])
        return plans
