"""Tests of learning/seeds.py: the seed word of a SeedSequence child."""

from __future__ import annotations

import numpy as np
import pytest

from kneestudy.learning.seeds import seed_word


def test_the_word_is_the_first_of_the_childs_state_and_draws_nothing():
    child = np.random.SeedSequence(3).spawn(2)[1]
    assert seed_word(child) == int(child.generate_state(1, dtype=np.uint64)[0])
    assert seed_word(child, bits=32) == int(child.generate_state(1, dtype=np.uint32)[0])
    assert seed_word(child) == seed_word(child) and child.n_children_spawned == 0
    assert 0 <= seed_word(child, bits=32) < 2**32 <= seed_word(child) < 2**64


def test_other_widths_are_refused():
    with pytest.raises(ValueError, match="bits must be 32 or 64, got 16"):
        seed_word(np.random.SeedSequence(0), bits=16)
