import numpy as np

from seepp.core.grammar import Obj, execute_plan
from seepp.core.policy import plan_actions, sample_order, valid_orders


def test_valid_orders_are_exactly_the_contiguous_ones():
    orders = valid_orders()
    assert len(orders) == 8  # sum over first slots s of C(3, s)
    for order in orders:
        filled = {order[0]}
        for slot in order[1:]:
            assert slot - 1 in filled or slot + 1 in filled
            filled.add(slot)
    assert (0, 2, 1, 3) not in orders


def test_every_order_spells_the_word_in_its_slots():
    word_objects = (Obj("red", "B"), Obj("blue", "O"), Obj("green", "O"), Obj("red", "K"))
    for order in valid_orders():
        actions = plan_actions(word_objects, order)
        assert actions[0].slot == order[0]
        assert all(a.reference is not None for a in actions[1:])
        assert execute_plan(actions) == list(word_objects)


def test_orders_are_drawn_from_all_eight():
    rng = np.random.default_rng(0)
    seen = {sample_order(rng) for _ in range(400)}
    assert seen == set(valid_orders())
