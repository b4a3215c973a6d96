"""Collision tests are named by concept: the paper preset's test is the centre-distance test."""
import pytest

from commonupproad.errors import InputError
from commonupproad.game.options import COLLISION, preset


def test_the_paper_preset_uses_the_centre_distance_test():
    assert COLLISION == ("exact", "circles", "centre-distance")
    assert preset("paper").collision == "centre-distance"
    for name in ("paper", "banana"):  # only concepts name a collision test
        with pytest.raises(InputError, match="unknown collision test"):
            preset("default").with_(collision=name).validate()
