"""What each model is told at each step: the constituents of its instruction, as vectors.

A step's instruction splits into CSM's four constituents (verb, object, relation,
reference), the split the grammar module's CSMLabel defines. CSM looks each constituent's
concept up in its one-hot dictionary ("purple F"); ECSM embeds each as a phrase ("the
purple F") with the frozen text encoder; ECSM without planning embeds the task text
("Spell the word MATE") in every role; SVG-LP is told nothing.
"""

from __future__ import annotations

import torch

from seepp.core.errors import SeeppError
from seepp.core.grammar import BOARD, COLORS, LETTERS, SLOTS, VERB, CSMLabel, Obj
from seepp.core.registry import MODELS
from seepp.text.encoders import FrozenEncoder, OneHotEncoder, TextEncoder, load_encoder, training_concepts
from seepp.video.concepts import ROLES

_RELATION_TEXT = {**{s.replace(" ", "_"): f"on the {s} of" for s in SLOTS},
                  "left_of": "on the left of", "right_of": "on the right of"}


def constituent_phrases(label: CSMLabel) -> tuple[str, ...]:
    """CSM's concepts as the words an instruction uses for them."""
    reference = "the board" if label.reference == BOARD else f"the {label.reference}"
    verb = "pick and place" if label.verb == VERB else label.verb
    return verb, f"the {label.object}", _RELATION_TEXT[label.relation], reference


def all_phrases() -> list[str]:
    """Every phrase `constituent_phrases` writes for the grammar's labels (164): all ECSM is told."""
    objects = [Obj(color, letter).concept for letter in LETTERS for color in COLORS]
    labels = [CSMLabel(VERB, obj, relation, reference)
              for obj in objects for relation in _RELATION_TEXT for reference in (BOARD, obj)]
    return sorted({phrase for label in labels for phrase in constituent_phrases(label)})


class Conditioner:
    """Turns (task, the plan's CSM labels) into constituent vectors [steps, roles, dim]."""

    def __init__(self, kind: str, encoder: TextEncoder | None, encoder_spec: dict | None = None):
        if kind not in MODELS:
            raise SeeppError(f"unknown model {kind!r}; known: {', '.join(MODELS)}")
        self.kind, self.encoder, self.encoder_spec = kind, encoder, encoder_spec
        self.source, self.told = MODELS[kind]
        self.dim = encoder.dim if encoder is not None else 0

    @classmethod
    def build(cls, kind: str, train_videos: list[dict], encoder_spec: dict | None = None) -> Conditioner:
        """CSM's dictionary comes from the training videos; ECSM's encoder from the text_encoder
        stage's spec (a one-hot spec, too, takes its dictionary from the training videos)."""
        if kind not in MODELS:
            raise SeeppError(f"unknown model {kind!r}; known: {', '.join(MODELS)}")
        source = MODELS[kind][0]
        if source == "onehot":
            return cls(kind, OneHotEncoder(training_concepts(train_videos)))
        if source == "text_encoder":
            if encoder_spec is None:
                raise SeeppError(f"{kind} needs a text encoder: run `dvc repro text_encoder`")
            encoder = load_encoder(encoder_spec, training_concepts(train_videos))
            return cls(kind, encoder, {**encoder_spec, "identity": encoder.identity})
        return cls(kind, None)

    def spec(self) -> dict:
        """What decides this conditioner's vectors (a resumable run's key holds it)."""
        spec = {"kind": self.kind}
        if isinstance(self.encoder, OneHotEncoder):
            spec["concepts"] = self.encoder.vocabulary
        if self.encoder_spec is not None:
            spec["encoder"] = self.encoder_spec
        return spec

    def saved_spec(self) -> dict:
        """What a checkpoint keeps to rebuild this conditioner. A model told the instructions
        in phrases keeps every phrase's vector: it then loads without the text encoder."""
        spec = self.spec()
        if self.source == "text_encoder" and self.told == "instruction":
            texts = all_phrases()
            spec["phrases"] = {"texts": texts, "vectors": self.encoder.encode(texts)}
        return spec

    @classmethod
    def from_spec(cls, spec: dict) -> Conditioner:
        encoder_spec, concepts, phrases = spec.get("encoder"), spec.get("concepts"), spec.get("phrases")
        if phrases is not None:  # the encoder's own vectors, so no identity to check against it
            identity = encoder_spec["identity"] if encoder_spec is not None else "phrases"
            return cls(spec["kind"], FrozenEncoder(identity, phrases["texts"], phrases["vectors"]), encoder_spec)
        if encoder_spec is None:
            return cls(spec["kind"], OneHotEncoder(concepts) if concepts is not None else None)
        encoder = load_encoder(encoder_spec, concepts)
        if encoder.identity != encoder_spec["identity"]:
            raise SeeppError(f"the text encoder changed since this model was trained ({encoder_spec['identity']} "
                             f"then, {encoder.identity} now): retrain it with `dvc repro train`")
        return cls(spec["kind"], encoder, encoder_spec)

    def texts(self, task: str, labels: list[CSMLabel]) -> list[tuple[str, ...]]:
        """Per step, the text of each role."""
        if self.told == "task":
            return [(task,) * len(ROLES) for _ in labels]
        if isinstance(self.encoder, OneHotEncoder):  # a dictionary of concepts, not of phrases
            return [(label.verb, label.object, label.relation, label.reference) for label in labels]
        return [constituent_phrases(label) for label in labels]

    def object_vectors(self) -> torch.Tensor:
        """[26 * 6, dim]: each object's vector as the object role carries it, letter-major
        (ecsm_copy's finder is taught where every letter of a frame is, not only the moved one)."""
        labels = [CSMLabel(VERB, Obj(color, letter).concept, "left_of", BOARD) for letter in LETTERS for color in COLORS]
        return self.vectors(self.texts("", labels))[:, 1]

    def vectors(self, rows: list[tuple[str, ...]]) -> torch.Tensor | None:
        """[steps, roles, dim] for the rows `texts` made; None for a model without language."""
        if self.encoder is None:
            return None
        flat = [text for row in rows for text in row]
        return self.encoder.encode(flat).view(len(rows), len(ROLES), self.dim)
