"""Integer seeds from ``numpy.random.SeedSequence`` children: the one way a child becomes a seed.

A walker (``gait.Walker(subject, seed=...)``), the ceiling's search (:func:`learning.best_fixed`)
and its walkers take a plain non-negative integer. Whoever derives such seeds from a study or a
run seed (``protocols.design`` from ``SeedSequence(study.seed, spawn_key=...)``, ``kneestudy
train`` from ``SeedSequence(--seed).spawn(...)``, the ceiling from its own seed) takes the first
word of the child's state with :func:`seed_word`, so equal children give equal seeds everywhere.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

__all__ = ["seed_word"]


def seed_word(sequence: np.random.SeedSequence, *, bits: Literal[32, 64] = 64) -> int:
    """The first ``bits``-bit word of ``sequence``'s state, as a non-negative ``int``.

    ``generate_state`` does not advance the sequence: the same sequence always gives the same
    word, and drawing it spawns nothing.

    Args:
        sequence: the child sequence.
        bits: the word's width, 64 (``uint64``) or 32 (``uint32``).

    Returns:
        An integer in ``[0, 2**bits)``.

    Raises:
        ValueError: ``bits`` is neither 32 nor 64.
    """
    if bits not in (32, 64):
        raise ValueError(f"bits must be 32 or 64, got {bits!r}")
    dtype = np.uint64 if bits == 64 else np.uint32
    return int(sequence.generate_state(1, dtype=dtype)[0])
