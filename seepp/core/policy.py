"""The scripted policy's plan: which letter goes where, in which order.

The first letter goes to its own slot; every later letter goes left or right of a
letter already on the board. The order is drawn uniformly from all orders where each
placement touches a placed letter (the placed slots always form one run).
"""

from __future__ import annotations

from functools import lru_cache
from itertools import permutations

import numpy as np

from seepp.core.grammar import N_SLOTS, Action, Obj


@lru_cache(maxsize=None)
def valid_orders(n_slots: int = N_SLOTS) -> tuple[tuple[int, ...], ...]:
    """All slot orders where each slot after the first is next to a filled one (8 for 4)."""
    orders = []
    for order in permutations(range(n_slots)):
        filled = {order[0]}
        if all((s - 1 in filled or s + 1 in filled) and not filled.add(s) for s in order[1:]):
            orders.append(order)
    return tuple(orders)


def plan_actions(word_objects: tuple[Obj, ...], order: tuple[int, ...]) -> list[Action]:
    """The actions that place word_objects[s] in slot s, in `order`."""
    actions = [Action(word_objects[order[0]], slot=order[0])]
    filled = {order[0]}
    for slot in order[1:]:
        if slot + 1 in filled:
            actions.append(Action(word_objects[slot], side="left", reference=word_objects[slot + 1]))
        else:
            actions.append(Action(word_objects[slot], side="right", reference=word_objects[slot - 1]))
        filled.add(slot)
    return actions


def sample_order(rng: np.random.Generator) -> tuple[int, ...]:
    orders = valid_orders()
    return orders[int(rng.integers(len(orders)))]
