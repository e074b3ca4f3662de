"""One memo helper for the caches of computed results."""

from __future__ import annotations

MISSING = object()  # what ``Memo.table.get(key, MISSING)`` gives for a key not stored


class Memo:
    """Results computed once per key and forgotten all at once past ``limit`` entries.

    Each use states its key where it builds it: ``memo.get(key, compute, *args)``
    returns ``compute(*args)``, computed the first time ``key`` is asked for. A
    result may be anything, None included. ``limit=None`` never forgets (for
    tables with few keys, or results that must stay once made).

    The fast path, for the planner's hottest memos, spells ``get`` out without a
    call: ``hit = memo.table.get(key, MISSING)``, then on a miss
    ``hit = memo.store(key, value)``.
    """

    __slots__ = ("limit", "table")

    def __init__(self, limit: int | None = 100_000):
        self.limit = limit
        self.table: dict = {}

    def get(self, key, compute, *args):
        hit = self.table.get(key, MISSING)
        if hit is MISSING:
            hit = self.store(key, compute(*args))
        return hit

    def store(self, key, value):
        """Keep ``value`` for ``key`` (after forgetting everything, past ``limit``)."""
        table = self.table
        if self.limit is not None and len(table) >= self.limit:
            table.clear()
        table[key] = value
        return value

    def clear(self) -> None:
        self.table.clear()

    def __len__(self) -> int:
        return len(self.table)
