"""The Concept Slot Module (CSM, Yu et al. 2021) and the paper's extension of it (ECSM).

From the encoder's features f of the previous frame, K slots w^i = Psi^i(f). An
instruction arrives as the vectors of its constituents j (verb, object, relation,
reference); constituent j's vector gates the slots and Phi^j composes the gated slots:

    c^j = Phi^j(Concat{ gate^i(j) * w^i  for every slot i })

CSM: the vector is the constituent's one-hot code over the training split's concept
dictionary and is itself the gate (one slot per concept; an unseen concept is all zeros
and opens no slot). ECSM: the vector is a frozen text embedding; a learned linear
projection and a sigmoid turn it into soft gates over K slots. The c^j, concatenated,
join the predictor's input.
"""

from __future__ import annotations

import torch
from torch import nn

ROLES = ("verb", "object", "relation", "reference")


class ConceptSlots(nn.Module):
    def __init__(self, g_dim: int, vector_dim: int, n_slots: int, slot_dim: int, concept_dim: int, soft_gates: bool):
        """soft_gates=False (CSM): vectors are one-hot codes, n_slots must equal vector_dim."""
        super().__init__()
        if not soft_gates and n_slots != vector_dim:
            raise ValueError("CSM has one slot per concept: n_slots must be the dictionary's size")
        self.n_slots, self.slot_dim = n_slots, slot_dim
        self.psi = nn.Linear(g_dim, n_slots * slot_dim)  # all Psi^i at once
        self.gate = nn.Linear(vector_dim, n_slots) if soft_gates else None
        self.phi = nn.ModuleList([nn.Linear(n_slots * slot_dim, concept_dim) for _ in ROLES])
        self.out_dim = concept_dim * len(ROLES)

    def gates(self, vectors: torch.Tensor) -> torch.Tensor:
        """[B, roles, vector_dim] -> [B, roles, n_slots]."""
        return vectors if self.gate is None else torch.sigmoid(self.gate(vectors))

    def forward(self, features: torch.Tensor, vectors: torch.Tensor) -> torch.Tensor:
        """features [B, g_dim], vectors [B, roles, vector_dim] -> [B, roles * concept_dim]."""
        slots = self.psi(features).view(-1, 1, self.n_slots, self.slot_dim)
        gated = (self.gates(vectors)[..., None] * slots).flatten(2)  # [B, roles, n_slots * slot_dim]
        return torch.cat([phi(gated[:, j]) for j, phi in enumerate(self.phi)], 1)
