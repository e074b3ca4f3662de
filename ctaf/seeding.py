"""Seeding helpers: every random draw comes from a Generator derived from a root seed."""

from __future__ import annotations

import numpy as np


def root_sequence(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    """Return a SeedSequence for ``seed`` (passing a SeedSequence through)."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    return np.random.SeedSequence(int(seed))


def spawn_generators(seed: int | np.random.SeedSequence, n: int) -> list[np.random.Generator]:
    """Return ``n`` independent generators, child ``i`` depending only on (seed, i)."""
    return [np.random.default_rng(s) for s in root_sequence(seed).spawn(n)]


def episode_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """The SeedSequence of episode ``index`` of a run seeded with ``seed``.

    Equal to ``SeedSequence(seed).spawn(index + 1)[index]`` but without spawning the
    earlier children, so workers can derive their own episodes independently.
    """
    return np.random.SeedSequence(int(seed), spawn_key=(int(index),))


def episode_rng(seed: int, index: int) -> np.random.Generator:
    """The Generator of episode ``index`` of a run seeded with ``seed``."""
    return np.random.default_rng(episode_sequence(seed, index))
