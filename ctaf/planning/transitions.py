"""Exact replay of sampled transitions from the random draws that decided them.

The rules make every random draw through three helpers and can record them
(``Rules.recorded``), so one ``step`` of the mission model is a deterministic
function of its draws' discrete results (a crossing succeeds or not, which
frontier neighbour, how many artifacts are found). A *draw trie* per (state,
action) stores the steps sampled so far as paths of such results. To sample the
transition again, :func:`replay` makes the draws ``step`` would make, from the
same generator and in the same order, and follows their results down the trie:

* if the path ends at a stored outcome, that outcome is what ``step`` would have
  returned, and the generator is left where ``step`` would have left it;
* if it leaves the stored paths, ``step`` runs on a :class:`Replay` generator
  that serves the draws made so far first, so the outcome is again the plain
  step's, and :func:`insert` adds its path.

Either way the sample is exactly the one a plain ``step`` call gives: the search
is the same, draw for draw; only fewer steps run. A trie is a leaf (any object
but a tuple; a transition that draws nothing has a leaf at its root) or an
internal node ``(kind, parameter, {result: child})``.
"""

from __future__ import annotations

from ctaf.mission.rules import BELOW, CHOICE, draw_result


class Replay:
    """A generator stand-in: the recorded raw values first, then ``rng``'s own draws."""

    __slots__ = ("values", "next", "rng")

    def __init__(self, values: list, rng):
        self.values = values
        self.next = 0
        self.rng = rng

    def random(self) -> float:
        k = self.next
        if k < len(self.values):
            self.next = k + 1
            return self.values[k]
        return self.rng.random()

    def binomial(self, n: int, q: float) -> int:
        k = self.next
        if k < len(self.values):
            self.next = k + 1
            return self.values[k]
        return self.rng.binomial(n, q)


def replay(trie, rng) -> tuple[object | None, list]:
    """Draw down ``trie`` from ``rng`` as ``step`` would.

    Returns:
        (the stored outcome, the raw values drawn) when the path ends at one;
        otherwise (None, the raw values drawn), and ``step`` must finish the
        sample from ``Replay(values, rng)``. A ``None`` trie draws nothing.
    """
    drawn: list = []
    node = trie
    while type(node) is tuple:
        kind, parameter, children = node
        if kind == BELOW:  # draw_result, inlined: this loop is the search's hot path
            value = rng.random()
            result = value < parameter
        elif kind == CHOICE:
            value = rng.random()
            result = int(value * parameter)
        else:
            value = result = int(rng.binomial(*parameter))
        drawn.append(value)
        node = children.get(result)
    return node, drawn


def insert(trie, trace: list[tuple], outcome):
    """``trie`` with the path of one recorded step (``Rules.recorded``) ending at ``outcome``.

    Raises:
        RuntimeError: the recorded draws disagree with the stored ones (a draw that
            bypassed the rules' helpers would do this).
    """
    if trie is None:  # a new trie: the one path, built from its end
        node = outcome
        for kind, parameter, value in reversed(trace):
            node = (kind, parameter, {draw_result(kind, parameter, value): node})
        return node
    if not trace:
        raise RuntimeError("a transition drew nothing once and something another time")
    node = trie
    last = len(trace) - 1
    for k, (kind, parameter, value) in enumerate(trace):
        if type(node) is not tuple or node[0] != kind or node[1] != parameter:
            raise RuntimeError("replayed draws are out of step with the rules")
        key = draw_result(kind, parameter, value)
        children = node[2]
        if k == last:
            children[key] = outcome
        else:
            child = children.get(key)
            if child is None:
                nxt = trace[k + 1]
                child = children[key] = (nxt[0], nxt[1], {})
            node = child
    return trie
