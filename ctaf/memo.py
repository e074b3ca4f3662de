"""One memo helper for the caches of computed results."""

from __future__ import annotations

_MISSING = object()


class Memo:
    """Results computed once per key and forgotten all at once past ``limit`` entries.

    Each use states its key where it builds it: ``memo.get(key, compute, *args)``
    returns ``compute(*args)``, computed the first time ``key`` is asked for. A
    result may be anything, None included.
    """

    __slots__ = ("limit", "table")

    def __init__(self, limit: int = 100_000):
        self.limit = limit
        self.table: dict = {}

    def get(self, key, compute, *args):
        table = self.table
        hit = table.get(key, _MISSING)
        if hit is _MISSING:
            if len(table) >= self.limit:
                table.clear()
            hit = table[key] = compute(*args)
        return hit

    def clear(self) -> None:
        self.table.clear()

    def __len__(self) -> int:
        return len(self.table)
