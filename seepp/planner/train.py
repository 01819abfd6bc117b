"""Training the GPT-2 planner: "Spell the word MATE" (and, scene-aware, the scene's objects) ->
the 4 pick-and-place instructions, in the grammar's planner serialization.

Offline default: a transformers GPT-2 trained from scratch with a word-level tokenizer
trained on the corpus, in which every capital letter standing alone or in an all-caps
word is its own token; the grammar's 26 letters and 6 colors are always in the vocabulary.
The corpus is in each task's canonical letters (letters.py): "MATE" reaches the model as
A B C D, so it spells words of letters no training word holds.
`planner.base_model` names a model to fine-tune instead (a hub name such as gpt2-medium,
or a local folder), loaded with `from_pretrained`.
"""


from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import torch

from seepp.core.errors import SeeppError
from seepp.core.grammar import COLORS, EOS, LETTERS, SEP, SPECIAL_TOKENS
from seepp.core.params import PlannerParams
from seepp.core.tracking import REGISTERED
from seepp.nn import training
from seepp.planner.corpus import lacking_texts, training_texts
from seepp.planner.decoding import PAD, UNK

# A capital letter not touching a lower-case one: the letters of "MATE", the "F" of
# "F purple", but not the "P" of "Pick".
_CAPITAL_ALONE = r"(?<![a-z])[A-Z](?![a-z])"


def quiet_transformers():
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


def _encode(tokenizer, texts: list[str]) -> list[tuple[list[int], int]]:
    """Each text's tokens, and how many of them are the prompt (no loss there)."""
    return [(tokenizer(text)["input_ids"], len(tokenizer(text[:text.index(SEP) + len(SEP)])["input_ids"]))
            for text in texts]


@torch.no_grad()
def _mean_loss(model, encoded, batch_size: int, pad_id: int, device) -> float:
    """The plan tokens' mean loss over `encoded`, weighted by batch (dropout off)."""
    model.eval()
    losses, sizes = [], []
    for ids, mask, labels in _batches(encoded, batch_size, pad_id, random.Random(0)):
        losses.append(model(input_ids=ids.to(device), attention_mask=mask.to(device), labels=labels.to(device)).loss.item())
        sizes.append(len(ids))
    model.train()
    return float(np.average(losses, weights=sizes))


def _corpus(videos: list[dict], params: PlannerParams, draw: int) -> list[str]:
    """The training texts: each scene's plans (and recolorings), then, scene-aware, the texts the dataset lacks."""
    texts = training_texts(videos, params.scene_aware, params.augment_orders, params.recolorings, draw)
    return texts + (lacking_texts(videos, len(texts), draw) if params.scene_aware else [])


def train_planner(videos: list[dict], params: PlannerParams, out_dir: Path, run=None, show_progress=True,
                  held_out: list[dict] = ()):
    """Train on `videos` (the chosen split's training side) and save to out_dir. After each
    epoch the loss on `held_out` videos' own plans (the test side: reported, never used to
    choose anything) is logged beside the training loss."""
    from seepp.core.progress import progress_bar

    quiet_transformers()
    draw = params.seed if params.train_seed is None else params.train_seed  # init, batch order, the corpus's extras
    torch.manual_seed(draw)
    rng = random.Random(draw)
    texts = _corpus(videos, params, draw)
    if params.base_model:
        tokenizer, model = _base_model(params.base_model)
    else:
        tokenizer = train_tokenizer(texts)
    encoded = _encode(tokenizer, texts)
    held_out_encoded = _encode(tokenizer, training_texts(list(held_out), params.scene_aware, False))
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
    step, losses, held_out_losses = 0, [], []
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
            if held_out_encoded:
                held_out_losses.append(_mean_loss(model, held_out_encoded, params.batch_size, tokenizer.pad_token_id,
                                                  device))
                if run is not None:
                    run.log_step(step - 1, held_out_loss=held_out_losses[-1])
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    # saved in config.json, read back by Planner
    model.config.seepp_scene_aware = params.scene_aware
    model.config.seepp_canonical_letters = True  # models saved before it read real letters
    model.save_pretrained(out_dir)
    tokenizer.save_pretrained(out_dir)
    return {"examples": len(texts), "steps": step, "final_loss": float(np.mean(losses[-steps_per_epoch:])),
            "held_out_loss": held_out_losses[-1] if held_out_losses else None,
            "held_out_loss_by_epoch": [round(loss, 4) for loss in held_out_losses],
            "parameters": sum(p.numel() for p in model.parameters())}


def log_mlflow_model(run, folder: Path) -> str:
    """The saved planner as an MLflow transformers model in `run` (a `text-generation` pipeline:
    `mlflow.transformers.load_model(uri)` gives it back, raw generation without the grammar's
    constraints), registered as `seepp-planner`; -> its model URI."""
    import mlflow
    import transformers

    quiet_transformers()
    components = {"model": transformers.GPT2LMHeadModel.from_pretrained(folder),
                  "tokenizer": transformers.AutoTokenizer.from_pretrained(folder)}
    # requirements given, so MLflow does not infer them by importing the model in a subprocess
    requirements = [f"transformers=={transformers.__version__}", f"torch=={torch.__version__.split('+')[0]}"]
    mlflow.set_tracking_uri(run.client.tracking_uri)
    with mlflow.start_run(run_id=run.run_id):  # our run, resumed in MLflow's fluent API; tracked_run ends it
        info = mlflow.transformers.log_model(transformers_model=components, name="planner", task="text-generation",
                                             pip_requirements=requirements, registered_model_name=REGISTERED["planner"])
    return info.model_uri
