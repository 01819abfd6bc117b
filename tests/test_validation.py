"""`seepp validate`'s pieces: the constants it may set, set in every module holding them (and in the workers it
forks) for one run only. The whole command runs on the ci workspace in test_refusals.py."""

import pytest

from seepp.core.errors import SeeppError
from seepp.core.workers import map_forked
from seepp.experiments.validation import constants_set, parse_sets
from seepp.video import copy_model, copy_parts


def test_a_set_constant_holds_in_each_module_and_forked_worker_then_is_restored():
    views, ink = copy_parts.ANGLE_VIEWS, copy_parts.FOREIGN_INK
    with constants_set({"ANGLE_VIEWS": 6, "FOREIGN_INK": 0.3}):
        assert copy_parts.ANGLE_VIEWS == copy_model.ANGLE_VIEWS == 6 and copy_parts.FOREIGN_INK == 0.3
        assert map_forked(lambda i: (copy_model.ANGLE_VIEWS, copy_parts.FOREIGN_INK), 2, workers=2) == [(6, 0.3)] * 2
    assert (copy_parts.ANGLE_VIEWS, copy_model.ANGLE_VIEWS, copy_parts.FOREIGN_INK) == (views, views, ink)
    with pytest.raises(RuntimeError), constants_set({"TURN_MARGIN": 0.5}):
        raise RuntimeError  # restored on the way out of a failure too
    assert copy_model.TURN_MARGIN == copy_parts.TURN_MARGIN != 0.5


@pytest.mark.parametrize("text, fragment", [
    ("VIEWS=6", "the constants that can be set are ANGLE_VIEWS"),
    ("ANGLE_VIEWS=5", "ANGLE_VIEWS must be a divisor of the reader's 36 angle bins"),
    ("ANGLE_VIEWS=six", "ANGLE_VIEWS takes a whole number"),
    ("FOREIGN_INK=-1", "FOREIGN_INK must be above 0"),
    ("TURN_MARGIN", "TURN_MARGIN takes a number"),
])
def test_a_constant_outside_its_range_is_one_line(text, fragment):
    with pytest.raises(SeeppError, match=fragment):
        parse_sets([text])


def test_constants_are_parsed_to_their_types():
    assert parse_sets(["ANGLE_VIEWS=18", "FOREIGN_INK=0.25"]) == {"ANGLE_VIEWS": 18, "FOREIGN_INK": 0.25}


def test_every_settable_constant_is_one_seepp_video_holds_with_a_value_its_check_accepts():
    """A name copy_parts no longer holds would be set nowhere: the run would silently try the committed value."""
    from seepp.experiments.validation import TUNABLE

    for name, (kind, ok, _) in TUNABLE.items():
        assert isinstance(getattr(copy_parts, name), kind) and ok(getattr(copy_parts, name)), name
