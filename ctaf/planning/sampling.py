"""Small helpers the joint-action and joint-goal samplers share."""

from __future__ import annotations

from bisect import bisect_right

from ctaf.memo import MISSING, Memo
from ctaf.seeding import uniform_list


class ModelMemo(Memo):
    """A :class:`ctaf.memo.Memo` emptied when the model it is asked for changes."""

    __slots__ = ("model",)

    def __init__(self, limit: int = 50_000):
        super().__init__(limit)
        self.model = None

    def get(self, model, key, compute, *args):
        """``compute(*args)`` for ``key``, computed once per model."""
        if self.model is not model:
            self.table.clear()
            self.model = model
        hit = self.table.get(key, MISSING)  # Memo.get inlined: the samplers' hot path
        if hit is MISSING:
            hit = self.store(key, compute(*args))
        return hit


def keep_weighted(items, cum, keep):
    """The items for which ``keep(item)`` holds, with their cumulative weights."""
    kept, weights = [], []
    total = prev = 0.0
    for item, c in zip(items, cum):
        if keep(item):
            total += c - prev
            kept.append(item)
            weights.append(total)
        prev = c
    return kept, weights


def pick_weighted(items, cum, u: float):
    """The item whose cumulative-weight interval holds ``u * total``, for u in [0, 1)."""
    return items[bisect_right(cum, u * cum[-1])]  # the first k with cum[k] > u * total


def robot_draws(n: int, rng) -> tuple[list[float], list[int] | range]:
    """The draws of one robot-by-robot sample of ``n`` robots: (uniforms, robot order).

    Robots are visited in a random order, robot ``i`` choosing with the uniform
    ``uniforms[n + i]``. All 2 n uniforms come from ``rng`` (a Generator or a
    ``BlockUniforms``, the same values either way), so a sampler using it is
    reproducible from ``rng``.
    """
    draws = uniform_list(rng, 2 * n)
    return draws, sorted(range(n), key=draws.__getitem__) if n > 1 else range(n)
