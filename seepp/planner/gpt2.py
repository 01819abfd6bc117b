"""GPT-2 for decoding, read from the folder transformers saved: the planner's inference without transformers.

transformers trains the planner (seepp.planner.train) and writes it with `save_pretrained`. Decoding
runs here instead, for two costs that were most of a plan's: importing transformers (5 s of the
10 s `seepp spell` took) and `generate`'s overhead per token, many times what the 3-layer model
itself costs. The math is GPT2LMHeadModel's in eval mode (tests/test_planner.py compares the
logits): pre-norm blocks, tanh GELU, learned positions, the head tied to the token embedding.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

KVCache = list[tuple[torch.Tensor, torch.Tensor]]  # per block: keys, values [B, heads, T, head_dim]


class Block(nn.Module):
    def __init__(self, n_embd: int, n_head: int, n_inner: int, eps: float, scale: float):
        super().__init__()
        self.n_head, self.scale = n_head, scale
        self.ln_1, self.ln_2 = nn.LayerNorm(n_embd, eps=eps), nn.LayerNorm(n_embd, eps=eps)
        # transformers' GPT-2 stores its projections as Conv1D, weight [in, out]: kept so, applied as x @ w + b
        self.c_attn_w, self.c_attn_b = nn.Parameter(torch.empty(n_embd, 3 * n_embd)), nn.Parameter(torch.empty(3 * n_embd))
        self.c_proj_w, self.c_proj_b = nn.Parameter(torch.empty(n_embd, n_embd)), nn.Parameter(torch.empty(n_embd))
        self.c_fc_w, self.c_fc_b = nn.Parameter(torch.empty(n_embd, n_inner)), nn.Parameter(torch.empty(n_inner))
        self.mlp_proj_w, self.mlp_proj_b = nn.Parameter(torch.empty(n_inner, n_embd)), nn.Parameter(torch.empty(n_embd))

    def forward(self, x: torch.Tensor, past: tuple[torch.Tensor, torch.Tensor] | None):
        batch, new, width = x.shape
        q, k, v = (torch.addmm(self.c_attn_b, self.ln_1(x).view(-1, width), self.c_attn_w)
                   .view(batch, new, 3, self.n_head, width // self.n_head).permute(2, 0, 3, 1, 4))
        if past is not None:
            k, v = torch.cat([past[0], k], 2), torch.cat([past[1], v], 2)
        weights = (q @ k.transpose(-1, -2)) * self.scale
        if new > 1:  # the prompt: each position sees itself and those before it (one new token sees all)
            causal = torch.ones(new, k.shape[2], dtype=torch.bool, device=x.device).tril(k.shape[2] - new)
            weights = weights.masked_fill(~causal, float("-inf"))
        attended = (weights.softmax(-1) @ v).transpose(1, 2).reshape(-1, width)
        x = x + torch.addmm(self.c_proj_b, attended, self.c_proj_w).view(batch, new, width)
        hidden = F.gelu(torch.addmm(self.c_fc_b, self.ln_2(x).view(-1, width), self.c_fc_w), approximate="tanh")
        return x + torch.addmm(self.mlp_proj_b, hidden, self.mlp_proj_w).view(batch, new, width), (k, v)


class GPT2(nn.Module):
    def __init__(self, config: dict):
        super().__init__()
        self.config = config
        n_embd, n_head = config["n_embd"], config["n_head"]
        scale = 1 / math.sqrt(n_embd // n_head) if config.get("scale_attn_weights", True) else 1.0
        self.wte, self.wpe = nn.Embedding(config["vocab_size"], n_embd), nn.Embedding(config["n_positions"], n_embd)
        self.h = nn.ModuleList(
            Block(n_embd, n_head, config.get("n_inner") or 4 * n_embd, config["layer_norm_epsilon"],
                  scale / (i + 1) if config.get("scale_attn_by_inverse_layer_idx") else scale)
            for i in range(config["n_layer"]))
        self.ln_f = nn.LayerNorm(n_embd, eps=config["layer_norm_epsilon"])

    @classmethod
    def load(cls, model_dir: Path) -> GPT2:
        from safetensors.torch import load_file

        config = json.loads((Path(model_dir) / "config.json").read_text())
        if config.get("model_type") != "gpt2" or config.get("activation_function", "gelu_new") != "gelu_new":
            raise ValueError(f"not a GPT-2 with tanh GELU: {config.get('model_type')}, "
                             f"{config.get('activation_function')}")
        model = cls(config)
        saved = load_file(Path(model_dir) / "model.safetensors")
        names = {"attn.c_attn": "c_attn", "attn.c_proj": "c_proj", "mlp.c_fc": "c_fc", "mlp.c_proj": "mlp_proj"}
        state = {}
        for key, value in saved.items():
            key = key.removeprefix("transformer.")
            for theirs, ours in names.items():
                for part, suffix in (("weight", "w"), ("bias", "b")):
                    key = key.replace(f"{theirs}.{part}", f"{ours}_{suffix}")
            state[key] = value
        state.pop("lm_head.weight", None)  # tied to wte
        model.load_state_dict(state)
        return model.eval()

    def forward(self, ids: torch.Tensor, cache: KVCache | None = None) -> tuple[torch.Tensor, KVCache]:
        """ids [B, T] following `cache` (the positions before them) -> the last position's logits [B, V], cache."""
        start = 0 if cache is None else cache[0][0].shape[2]
        x = self.wte(ids) + self.wpe(torch.arange(start, start + ids.shape[1], device=ids.device))
        new_cache = []
        for i, block in enumerate(self.h):
            x, kv = block(x, None if cache is None else cache[i])
            new_cache.append(kv)
        return self.ln_f(x[:, -1]) @ self.wte.weight.T, new_cache


@torch.no_grad()
def generate(model: GPT2, prompt: list[int], n: int, max_new_tokens: int, eos: int, pad: int, sample: bool,
             processor=None) -> torch.Tensor:
    """n continuations of the prompt [n, <= max_new_tokens]: greedy, or sampled from the softmax (torch's
    global generator: seed it first). A row that wrote `eos` is padded with `pad` from then on, as
    transformers' generate does; `processor(ids [n, T], scores [n, V]) -> scores` edits each step's logits."""
    device = model.wte.weight.device
    ids = torch.tensor([prompt] * n, device=device)
    logits, cache = model(ids)
    unfinished = torch.ones(n, dtype=torch.bool, device=device)
    for _ in range(max_new_tokens):
        scores = logits if processor is None else processor(ids, logits)
        next_ids = torch.multinomial(scores.softmax(-1), 1).squeeze(1) if sample else scores.argmax(-1)
        next_ids = torch.where(unfinished, next_ids, pad)
        ids = torch.cat([ids, next_ids[:, None]], 1)
        unfinished &= next_ids != eos
        if not unfinished.any():
            break
        logits, cache = model(next_ids[:, None], cache)
    return ids[:, len(prompt):]


class WordTokenizer:
    """The planner's saved tokenizer (tokenizer.json, read by the tokenizers library), with what
    decoding needs: encode, decode, the ids of its special tokens."""

    def __init__(self, model_dir: Path):
        from tokenizers import Tokenizer

        self.backend = Tokenizer.from_file(str(Path(model_dir) / "tokenizer.json"))
        config = json.loads((Path(model_dir) / "tokenizer_config.json").read_text())

        def special(name: str) -> int | None:
            token = config.get(name)
            token = token.get("content") if isinstance(token, dict) else token
            return None if token is None else self.backend.token_to_id(token)

        self.eos_token_id, self.pad_token_id = special("eos_token"), special("pad_token")
        if self.pad_token_id is None:
            self.pad_token_id = self.eos_token_id

    def encode(self, text: str, special_tokens: bool = True) -> list[int]:
        return self.backend.encode(text, add_special_tokens=special_tokens).ids

    def decode(self, ids: list[int]) -> str:
        return self.backend.decode(ids, skip_special_tokens=False)

    def token_id(self, token: str) -> int:
        return self.backend.token_to_id(token)
