"""Outcome samplers: how the search draws a fresh (s', r) for an action node.

The tree calls one interface (:class:`OutcomeSampler`) and never asks which one
runs:

* :class:`StepOutcomes` steps the generative model every time;
* :class:`ReplayOutcomes` follows the action node's draw trie
  (:mod:`ctaf.planning.transitions`) and steps only when the draws leave the paths
  sampled so far. The sample is the plain step's, draw for draw, so the search is
  the same; only fewer steps run. It needs a model whose every draw goes through
  its rules' recording helpers (``draws_through_rules``).

Both count the generative ``steps`` they run and the transitions ``replayed``
instead of stepped.
"""

from __future__ import annotations

from typing import Protocol

from ctaf.planning.transitions import Replay, insert, replay
from ctaf.planning.tree import DPWTree


class OutcomeSampler(Protocol):
    """What the search asks of an outcome sampler."""

    steps: int
    replayed: int

    def fresh(self, tree: DPWTree, snode: int, a: int, rng) -> tuple[int, bool, float]:
        """A fresh outcome of action node ``a`` from state node ``snode``, counted
        there: (outcome state node, whether that node is new, reward)."""

    def first_rollout_step(self, tree: DPWTree, snode: int, joint, rng) -> tuple[object, float]:
        """The first step of the leaf rollout from tree node ``snode``: (s', r)."""

    def step(self, state, joint, rng) -> tuple[object, float]:
        """A plain step (the rest of a rollout): (s', r)."""


class StepOutcomes:
    """Every fresh outcome is a ``step`` of ``model``."""

    def __init__(self, model):
        self.model = model
        self.is_terminal = model.is_terminal
        self.steps = 0
        self.replayed = 0

    def step(self, state, joint, rng):
        sp, r, _ = self.model.step(state, joint, rng)
        self.steps += 1
        return sp, r

    def first_rollout_step(self, tree, snode, joint, rng):
        return self.step(tree.s_state[snode], joint, rng)

    def fresh(self, tree, snode, a, rng):
        sp, r, _ = self.model.step(tree.s_state[snode], tree.a_joint[a], rng)
        self.steps += 1
        spnode, new_node, _ = tree.record_outcome(a, sp, r, self.is_terminal)
        return spnode, new_node, r


class ReplayOutcomes(StepOutcomes):
    """Fresh outcomes down each action node's draw trie; ``step`` only off its paths.

    A trie leaf is ``[position in the node's outcomes, r, s']``; position -1 marks
    a step the leaf rollout sampled (:meth:`first_rollout_step`) that is no outcome
    of the node yet.
    """

    def __init__(self, model):
        super().__init__(model)
        self.rules = model.rules

    def _traced_step(self, state, joint, drawn: list, rng):
        """``step`` with the raw values ``drawn`` served first; also its draws' record."""
        (sp, r, _), trace = self.rules.recorded(
            self.model.step, state, joint, Replay(drawn, rng) if drawn else rng)
        self.steps += 1
        return sp, r, trace

    def first_rollout_step(self, tree, snode, joint, rng):
        sp, r, trace = self._traced_step(tree.s_state[snode], joint, [], rng)
        tree.s_first_step[snode] = (joint, trace, [-1, r, sp])  # a trie if it is needed
        return sp, r

    def fresh(self, tree, snode, a, rng):
        found, drawn = replay(tree.a_trie[a], rng)
        if found is None:  # off the sampled paths: step, and add the path
            sp, r, trace = self._traced_step(tree.s_state[snode], tree.a_joint[a], drawn, rng)
            spnode, new_node, pos = tree.record_outcome(a, sp, r, self.is_terminal)
            tree.a_trie[a] = insert(tree.a_trie[a], trace, [pos, r, sp])
            return spnode, new_node, r
        self.replayed += 1
        pos, r = found[0], found[1]
        if pos >= 0:  # a stored outcome: no step needed
            tree.a_out_n[a][pos] += 1
            return tree.a_out[a][pos], False, r
        # sampled by the leaf's rollout, not yet an outcome here
        spnode, new_node, found[0] = tree.record_outcome(a, found[2], r, self.is_terminal)
        return spnode, new_node, r


def outcome_sampler(model, replay_transitions: bool, merge_states: bool) -> OutcomeSampler:
    """Replay when asked, when states merge and ``model`` draws only through its rules."""
    if replay_transitions and merge_states and getattr(model, "draws_through_rules", False):
        return ReplayOutcomes(model)
    return StepOutcomes(model)
