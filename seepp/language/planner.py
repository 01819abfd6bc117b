"""The GPT-2 planner: "Spell the word MATE" (and, scene-aware, the scene's objects) ->
the 4 pick-and-place instructions, in the grammar's planner serialization.

Offline default: a transformers GPT-2 trained from scratch with a word-level tokenizer
trained on the corpus, in which every capital letter standing alone or in an all-caps
word is its own token. "MATE" reaches the model as M A T E, so the model can spell a
word it never saw; the grammar's 26 letters and 6 colors are always in the vocabulary.
`planner.base_model` names a model to fine-tune instead (a hub name such as gpt2-medium,
or a local folder), loaded with `from_pretrained`.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from seepp import training
from seepp.config import require, section
from seepp.data.manifest import video_objects
from seepp.errors import SeeppError
from seepp.language.grammar import (
    COLORS, CSEP, EOS, LETTERS, N_SLOTS, SEP, SPECIAL_TOKENS, Action, GrammarError, Obj, apply_action,
    execute_plan, parse_action, parse_planner_sequence, planner_prompt, planner_sequence,
)
from seepp.sim.policy import plan_actions, valid_orders

PLANNER_DIR = Path("models/planner")
PLANNER_METRICS = Path("metrics/planner.json")
PAD, UNK = "[PAD]", "[UNK]"
MAX_PLAN_TOKENS = 160  # a plan is about 50 word-level tokens; a BPE base model needs more
# A capital letter not touching a lower-case one: the letters of "MATE", the "F" of
# "purple F", but not the "P" of "Pick".
_CAPITAL_ALONE = r"(?<![a-z])[A-Z](?![a-z])"


@dataclass(frozen=True)
class PlannerParams:
    base_model: str | None
    scene_aware: bool
    augment_orders: bool
    recolorings: int
    n_layer: int
    n_embd: int
    n_head: int
    epochs: int
    batch_size: int
    learning_rate: float
    seed: int

    @classmethod
    def from_params(cls, params: dict) -> PlannerParams:
        planner = section(params, "planner")
        base = planner.get("base_model")
        if base is not None and not isinstance(base, str):
            raise SeeppError(f"params: planner.base_model must be a model name, a folder or null, got {base!r}")
        values = {name: require(planner, name, bool, "planner") for name in ("scene_aware", "augment_orders")}
        values |= {name: require(planner, name, int, "planner")
                   for name in ("recolorings", "n_layer", "n_embd", "n_head", "epochs", "batch_size")}
        if min(values[k] for k in ("n_layer", "n_embd", "n_head", "epochs", "batch_size")) < 1 or values["recolorings"] < 0:
            raise SeeppError("params: planner sizes, epochs and batch_size must be positive, recolorings >= 0")
        if values["n_embd"] % values["n_head"]:
            raise SeeppError("params: planner.n_embd must be a multiple of planner.n_head")
        return cls(base, learning_rate=require(planner, "learning_rate", float, "planner"),
                   seed=require(params, "seed", int, "params"), **values)


def _recolor(obj: Obj, mapping: dict[str, str]) -> Obj:
    return Obj(mapping[obj.color], obj.letter)


def training_texts(videos: list[dict], scene_aware: bool, augment_orders: bool, recolorings: int = 0,
                   seed: int = 0) -> list[str]:
    """The planner's corpus from training videos: each video's own plan; with
    augment_orders, the same objects placed in every other order the policy allows; with
    `recolorings`, that many copies of each scene and plan with the 6 color names
    consistently permuted (colors are only names to the planner: the lookup it must
    learn is "which color is this letter in the scene")."""
    rng = random.Random(seed)
    texts = []
    for video in videos:
        actions = [parse_action(text) for text in video["plan"]]
        word_objects = tuple(execute_plan(actions))
        orders = valid_orders() if augment_orders else [None]
        for copy in range(1 + recolorings):
            shuffled = list(COLORS)
            if copy:
                rng.shuffle(shuffled)
            mapping = dict(zip(COLORS, shuffled))
            objects = tuple(_recolor(o, mapping) for o in word_objects)
            scene = [_recolor(o, mapping) for o in video_objects(video)] if scene_aware else None
            for order in orders:
                plan = [Action(_recolor(a.obj, mapping), a.slot, a.side, a.reference and _recolor(a.reference, mapping))
                        for a in actions] if order is None else plan_actions(objects, order)
                texts.append(planner_sequence(video["word"], plan, scene))
    return texts


def _quiet_transformers():
    from transformers.utils import logging

    logging.set_verbosity_error()
    logging.disable_progress_bar()


def train_tokenizer(texts: list[str]):
    from tokenizers import Regex, Tokenizer, models, pre_tokenizers, trainers
    from transformers import PreTrainedTokenizerFast

    tokenizer = Tokenizer(models.WordLevel(unk_token=UNK))
    tokenizer.pre_tokenizer = pre_tokenizers.Sequence([
        pre_tokenizers.WhitespaceSplit(),
        pre_tokenizers.Split(Regex(_CAPITAL_ALONE), behavior="isolated"),
    ])
    trainer = trainers.WordLevelTrainer(special_tokens=[PAD, UNK, *SPECIAL_TOKENS])
    # special tokens are matched whole when encoding; learning the vocabulary, they would be
    # split into pieces like "2]"
    words = [" ".join(t for t in text.split() if t not in SPECIAL_TOKENS) for text in texts]
    # the alphabet and colors too: a letter absent from training must still be writable
    tokenizer.train_from_iterator(words + [" ".join(LETTERS), " ".join(COLORS)], trainer)
    return PreTrainedTokenizerFast(tokenizer_object=tokenizer, pad_token=PAD, unk_token=UNK, eos_token=EOS,
                                   additional_special_tokens=[t for t in SPECIAL_TOKENS if t != EOS])


def _base_model(name: str):
    from transformers import AutoTokenizer, GPT2LMHeadModel

    try:
        tokenizer = AutoTokenizer.from_pretrained(name)
        model = GPT2LMHeadModel.from_pretrained(name)
    except (OSError, ValueError) as error:
        raise SeeppError(f"planner.base_model {name!r} cannot be loaded here ({str(error).splitlines()[0]}); "
                         "set planner.base_model: null to train from scratch offline") from None
    tokenizer.add_special_tokens({"pad_token": PAD, "eos_token": EOS,
                                  "additional_special_tokens": [t for t in SPECIAL_TOKENS if t != EOS]})
    model.resize_token_embeddings(len(tokenizer))
    return tokenizer, model


def _new_model(tokenizer, params: PlannerParams, max_length: int):
    from transformers import GPT2Config, GPT2LMHeadModel

    config = GPT2Config(vocab_size=len(tokenizer), n_positions=max_length, n_embd=params.n_embd,
                        n_layer=params.n_layer, n_head=params.n_head, bos_token_id=tokenizer.eos_token_id,
                        eos_token_id=tokenizer.eos_token_id, pad_token_id=tokenizer.pad_token_id)
    return GPT2LMHeadModel(config)


def _batches(encoded: list[tuple[list[int], int]], batch_size: int, pad_id: int, rng: random.Random):
    """(input_ids, attention_mask, labels) with the loss on the plan only, not the prompt."""
    order = list(range(len(encoded)))
    rng.shuffle(order)
    for start in range(0, len(order), batch_size):
        chunk = [encoded[i] for i in order[start:start + batch_size]]
        width = max(len(ids) for ids, _ in chunk)
        ids = torch.full((len(chunk), width), pad_id)
        labels = torch.full((len(chunk), width), -100)
        mask = torch.zeros((len(chunk), width), dtype=torch.long)
        for row, (tokens, prompt_length) in enumerate(chunk):
            ids[row, :len(tokens)] = torch.tensor(tokens)
            labels[row, prompt_length:len(tokens)] = torch.tensor(tokens[prompt_length:])
            mask[row, :len(tokens)] = 1
        yield ids, mask, labels


def train_planner(videos: list[dict], params: PlannerParams, out_dir: Path, run=None, show_progress=True):
    """Train on `videos` (the chosen split's training side) and save to out_dir."""
    from seepp.progress import progress_bar

    _quiet_transformers()
    torch.manual_seed(params.seed)
    rng = random.Random(params.seed)
    texts = training_texts(videos, params.scene_aware, params.augment_orders, params.recolorings, params.seed)
    if params.base_model:
        tokenizer, model = _base_model(params.base_model)
    else:
        tokenizer = train_tokenizer(texts)
    encoded = []
    for text in texts:
        prompt = text[:text.index(SEP) + len(SEP)]
        encoded.append((tokenizer(text)["input_ids"], len(tokenizer(prompt)["input_ids"])))
    max_length = max(len(ids) for ids, _ in encoded) + 16
    if not params.base_model:
        model = _new_model(tokenizer, params, max_length)
    device = training.device()
    model.to(device)
    optimizer = torch.optim.AdamW(model.parameters(), lr=params.learning_rate, weight_decay=0.01)
    steps_per_epoch = math.ceil(len(encoded) / params.batch_size)
    total = params.epochs * steps_per_epoch
    schedule = training.warmup_cosine(optimizer, total)
    model.train()
    step, losses = 0, []
    with progress_bar("planner", total=total, enabled=show_progress) as advance:
        for epoch in range(params.epochs):
            for ids, mask, labels in _batches(encoded, params.batch_size, tokenizer.pad_token_id, rng):
                loss = model(input_ids=ids.to(device), attention_mask=mask.to(device), labels=labels.to(device)).loss
                optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
                optimizer.step()
                schedule.step()
                losses.append(loss.item())
                if run is not None:
                    run.log_step(step, loss=losses[-1], lr=schedule.get_last_lr()[0], epoch=epoch)
                step += 1
                advance()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model.config.seepp_scene_aware = params.scene_aware  # saved in config.json, read back by Planner
    model.save_pretrained(out_dir)
    tokenizer.save_pretrained(out_dir)
    return {"examples": len(texts), "steps": step, "final_loss": float(np.mean(losses[-steps_per_epoch:])),
            "parameters": sum(p.numel() for p in model.parameters())}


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
    """A logits processor for `generate`: only tokens that can still end in a valid plan
    survive, so a constrained plan always spells the word; the model chooses among them."""

    def __init__(self, tokenizer, word: str, scene: list[Obj] | None, prompt_length: int):
        self.tokenizer, self.word, self.scene, self.prompt_length = tokenizer, word, scene, prompt_length
        self.csep, self.eos = tokenizer.convert_tokens_to_ids(CSEP), tokenizer.eos_token_id
        self._sep_length = len(tokenizer(SEP, add_special_tokens=False)["input_ids"])

    def _ids(self, action: Action) -> tuple[int, ...]:
        # tokenized as it follows a separator, so BPE tokenizers see the leading space
        ids = self.tokenizer(f"{SEP} {action.planner_text}", add_special_tokens=False)["input_ids"]
        return tuple(ids[self._sep_length:])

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
    """A trained planner, loaded from its folder."""

    def __init__(self, model_dir: Path):
        from transformers import AutoTokenizer, GPT2LMHeadModel

        _quiet_transformers()
        model_dir = Path(model_dir)
        if not (model_dir / "config.json").is_file():
            raise SeeppError(f"no planner in {model_dir}: train it with `dvc repro planner`")
        self.tokenizer = AutoTokenizer.from_pretrained(model_dir)
        self.model = GPT2LMHeadModel.from_pretrained(model_dir).to(training.device()).eval()
        self.scene_aware = bool(getattr(self.model.config, "seepp_scene_aware", False))

    def generate_texts(self, word: str, scene: list[Obj] | None, n: int = 1, seed: int = 0,
                       constrained: bool = True) -> list[str]:
        """n continuations of the prompt: greedy for n == 1, sampled otherwise; with
        `constrained`, only valid plans can be written (see ValidPlansOnly)."""
        from transformers import LogitsProcessorList

        if self.scene_aware and scene is None:
            raise SeeppError("this planner is scene-aware: give it a scene (--scene VIDEO_ID)")
        visible = scene if self.scene_aware else None
        prompt = planner_prompt(word, visible)
        inputs = self.tokenizer(prompt, return_tensors="pt").to(self.model.device)
        length = inputs["input_ids"].shape[1]
        processors = LogitsProcessorList([ValidPlansOnly(self.tokenizer, word, visible, length)] if constrained else [])
        torch.manual_seed(seed)
        with torch.no_grad():
            output = self.model.generate(
                **inputs, max_new_tokens=min(MAX_PLAN_TOKENS, self.model.config.n_positions - length),
                logits_processor=processors,
                do_sample=n > 1, num_return_sequences=n, top_k=0 if n > 1 else None,
                eos_token_id=self.tokenizer.eos_token_id, pad_token_id=self.tokenizer.pad_token_id,
            )
        new = output[:, inputs["input_ids"].shape[1]:]
        return [f"{prompt} {self.tokenizer.decode(ids, skip_special_tokens=False)}" for ids in new]

    def plan(self, word: str, scene: list[Obj] | None = None, n: int = 1, seed: int = 0,
             constrained: bool = True) -> list[list[Action] | None]:
        """n plans; None where the output does not parse."""
        plans = []
        for text in self.generate_texts(word, scene, n, seed, constrained):
            try:
                plans.append(parse_planner_sequence(text.replace(" [PAD]", ""))[1])
            except GrammarError:
                plans.append(None)
        return plans
