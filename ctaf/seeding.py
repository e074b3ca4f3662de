"""Seeding helpers: every random draw comes from a Generator derived from a root seed."""

from __future__ import annotations

import itertools
import operator
import zlib

import numpy as np


def root_sequence(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    """Return a SeedSequence for ``seed`` (passing a SeedSequence through)."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    return np.random.SeedSequence(int(seed))


def episode_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """The SeedSequence of episode ``index`` of a run seeded with ``seed``.

    Equal to ``SeedSequence(seed).spawn(index + 1)[index]`` but without spawning the
    earlier children, so workers can derive their own episodes independently.
    """
    return np.random.SeedSequence(int(seed), spawn_key=(int(index),))


def episode_rng(seed: int, index: int) -> np.random.Generator:
    """The Generator of episode ``index`` of a run seeded with ``seed``."""
    return np.random.default_rng(episode_sequence(seed, index))


def stream_rng(rng: np.random.Generator, *key: int | str) -> np.random.Generator:
    """A Generator for one named stream of the run that made ``rng``.

    Its SeedSequence is ``rng``'s own, with ``key`` appended to the spawn key (a
    string key, such as a robot id, enters as its CRC-32), so a stream depends on
    the episode and its key only: not on draws made elsewhere, nor on the position
    of a robot in the team list.
    """
    seq = rng.bit_generator.seed_seq
    parts = tuple(zlib.crc32(k.encode()) if isinstance(k, str) else int(k) for k in key)
    return np.random.default_rng(np.random.SeedSequence(
        seq.entropy, spawn_key=tuple(seq.spawn_key) + parts, pool_size=seq.pool_size))


_TWO_TO_MINUS_53 = 1.0 / 9007199254740992.0
_BLOCK_DOUBLE_GENERATORS = ("PCG64", "PCG64DXSM")  # next double = (next uint64 >> 11) * 2^-53


class BlockUniforms:
    """A Generator's uniform doubles drawn in blocks, served one by one, exactly.

    numpy makes ``Generator.random()`` from one 64-bit output of the bit generator
    (its top 53 bits), so a block of raw outputs converted the same way is the very
    sequence one-by-one calls would give, at a fraction of the per-call cost.
    ``random()`` takes no size here; :func:`uniform_list` draws several. Any other
    draw (``binomial``, ``integers``, ...) first puts the bit generator back where
    one-by-one draws would have left it, and :meth:`sync` does so at the end: the
    caller's generator ends exactly as if it had been used directly. Use
    :meth:`wrap`, which returns the generator itself for bit generators whose
    doubles are made otherwise.
    """

    __slots__ = ("rng", "random", "stream", "_bits", "_anchor", "_progress")
    BLOCK = 1024

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self._bits = rng.bit_generator
        self._start()

    @classmethod
    def wrap(cls, rng):
        """``BlockUniforms(rng)``, or ``rng`` itself if its doubles are not made by blocks."""
        if type(rng) is np.random.Generator \
                and type(rng.bit_generator).__name__ in _BLOCK_DOUBLE_GENERATORS:
            return cls(rng)
        return rng

    def _start(self) -> None:
        self._anchor = self._bits.state  # where the doubles served so far began
        self._progress = [0, iter(())]   # blocks drawn, the current block's iterator
        self.stream = _doubles(self._bits, self.BLOCK, self._progress)  # endless
        self.random = self.stream.__next__

    def _served(self) -> int:
        """Doubles handed out since the last synchronisation."""
        blocks, block = self._progress
        return blocks * self.BLOCK - operator.length_hint(block)

    def sync(self) -> None:
        """Put the bit generator where one-by-one draws would have left it."""
        if self._progress[0]:
            served = self._served()
            self._bits.state = self._anchor
            if served:
                self._bits.random_raw(served)
        self._start()

    def __getattr__(self, name: str):
        """Any other draw of the generator, made at the one-by-one position."""
        attr = getattr(self.rng, name)
        if not callable(attr):
            self.sync()  # e.g. bit_generator: its state must be the one-by-one one
            return attr

        def draw(*args, **kwargs):
            self.sync()
            try:
                return attr(*args, **kwargs)
            finally:
                self._start()
        return draw


def _doubles(bits, block: int, progress: list):
    """Doubles from blocks of ``bits``' raw outputs; ``progress`` tracks how many."""
    while True:
        raw = bits.random_raw(block)
        progress[1] = current = iter(((raw >> np.uint64(11)) * _TWO_TO_MINUS_53).tolist())
        progress[0] += 1
        yield from current


def uniform_list(rng, n: int) -> list[float]:
    """``rng.random(n).tolist()`` for a Generator or a :class:`BlockUniforms`."""
    if type(rng) is BlockUniforms:
        return list(itertools.islice(rng.stream, n))
    return rng.random(n).tolist()
