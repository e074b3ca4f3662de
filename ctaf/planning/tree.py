"""The DPW search tree: state and action nodes in flat, node-indexed arrays.

As MCTS.jl's ``DPWTree``: node ``s`` is a state node, node ``a`` an action node,
and every field is one list indexed by node number, so a field is added in one
place (:meth:`DPWTree.add_state_node` / :meth:`DPWTree.add_action_node`) and
:meth:`DPWTree.reroot` copies every field it lists in ``STATE_FIELDS`` and
``ACTION_FIELDS``.

State node fields: ``state``, ``N`` (visits), ``children`` (action nodes),
``terminal``, and the widening bookkeeping the planner's action widening keeps
there: ``tried`` (joint actions added), ``options`` (the sampler's per-robot
choices), ``space`` (feasible joint actions, capped count; -1 unknown), ``stage``
(next heuristic stage of the sampler), ``open`` (another joint action may still be
added), ``held`` (actions held fixed there) and ``first_step`` (the joint action of
its leaf rollout's first step, that step's record of draws and its trie leaf: the
action node for that joint, if it is ever added, starts its draw trie from them;
most nodes never get one, so no trie is built before).

Action node fields: ``joint``, ``N``, ``Q``, its outcomes ``out`` (state nodes)
with their rewards ``out_r`` and weights ``out_n`` (how often each was drawn),
``out_index`` (state node -> position in ``out``) and ``trie`` (the draw trie of
its sampled steps, :mod:`ctaf.planning.transitions`).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable

from ctaf.planning.transitions import insert

STATE_FIELDS = ("s_state", "s_N", "s_children", "s_tried", "s_options", "s_space", "s_stage",
                "s_open", "s_terminal", "s_first_step", "s_held")
ACTION_FIELDS = ("a_joint", "a_N", "a_Q", "a_out", "a_out_r", "a_out_n", "a_out_index",
                 "a_trie")


class DPWTree:
    """State and action nodes of one search; ``lookup`` maps a state to its node
    when identical states share one node (``merge_states``)."""

    __slots__ = STATE_FIELDS + ACTION_FIELDS + ("lookup", "merge_states")

    def __init__(self, merge_states: bool = True):
        self.merge_states = merge_states
        self.lookup: dict[Hashable, int] = {}
        for name in STATE_FIELDS + ACTION_FIELDS:
            setattr(self, name, [])

    @property
    def n_state_nodes(self) -> int:
        return len(self.s_state)

    @property
    def n_action_nodes(self) -> int:
        return len(self.a_joint)

    def add_state_node(self, state, terminal: bool, enter: bool = True) -> int:
        """A new state node for ``state``, entered in ``lookup`` when states merge
        (``enter`` False: the caller has entered it)."""
        node = len(self.s_state)
        self.s_state.append(state)
        self.s_N.append(0)
        self.s_children.append([])
        self.s_tried.append(None)
        self.s_options.append(None)
        self.s_space.append(-1)
        self.s_stage.append(0)
        self.s_open.append(True)
        self.s_terminal.append(terminal)
        self.s_first_step.append(None)
        self.s_held.append(None)
        if enter and self.merge_states:
            self.lookup[state] = node
        return node

    def add_action_node(self, snode: int, joint) -> int:
        """A new child of state node ``snode`` for ``joint``; its draw trie starts
        from ``snode``'s first rollout step when that step played ``joint``."""
        node = len(self.a_joint)
        self.a_joint.append(joint)
        self.a_N.append(0)
        self.a_Q.append(0.0)
        self.a_out.append([])
        self.a_out_r.append([])
        self.a_out_n.append([])
        self.a_out_index.append({})
        first = self.s_first_step[snode]
        if first is not None and first[0] == joint:
            self.a_trie.append(insert(None, first[1], first[2]))
            self.s_first_step[snode] = None  # a trie belongs to one action node
        else:
            self.a_trie.append(None)
        self.s_children[snode].append(node)
        return node

    def record_outcome(self, a: int, sp, r: float, is_terminal: Callable) -> tuple[int, bool, int]:
        """Count the sampled outcome ``sp`` (reward ``r``) of action node ``a``.

        Returns:
            (its state node, whether that node is new, its position among ``a``'s
            outcomes). A new node is made unless states merge and ``sp`` has one.
        """
        if self.merge_states:
            fresh = len(self.s_state)
            spnode = self.lookup.setdefault(sp, fresh)  # one hash of sp
            new_node = spnode == fresh
            if new_node:
                self.add_state_node(sp, is_terminal(sp), False)
        else:
            spnode, new_node = self.add_state_node(sp, is_terminal(sp)), True
        index = self.a_out_index[a]
        pos = None if new_node else index.get(spnode)  # a new node is no outcome yet
        if pos is None:
            outs = self.a_out[a]
            pos = index[spnode] = len(outs)
            outs.append(spnode)
            self.a_out_r[a].append(r)
            self.a_out_n[a].append(1)
        else:
            self.a_out_n[a][pos] += 1
        return spnode, new_node, pos

    def reroot(self, new_root: int, keep_child: Callable[[object], bool]) -> DPWTree:
        """The subtree under ``new_root`` as a new tree (renumbered, root 0).

        Root children whose joint action fails ``keep_child`` are pruned; the root's
        widening starts afresh, its visits are its kept children's.
        """
        smap, order, amap, aorder = self._subtree(new_root, keep_child)
        tree = DPWTree(self.merge_states)
        for name in STATE_FIELDS:
            old = getattr(self, name)
            setattr(tree, name, [old[s] for s in order])
        for name in ACTION_FIELDS:
            old = getattr(self, name)
            setattr(tree, name, [old[a] for a in aorder])
        tree.s_children = [[amap[a] for a in c if a in amap] for c in tree.s_children]
        tree.s_tried = [None if t is None else set(t) for t in tree.s_tried]
        tree.a_out = [[smap[sp] for sp in outs] for outs in tree.a_out]
        tree.a_out_r = [list(r) for r in tree.a_out_r]
        tree.a_out_n = [list(n) for n in tree.a_out_n]
        tree.a_out_index = [{sp: k for k, sp in enumerate(outs)} for outs in tree.a_out]
        # a trie's leaves hold positions in a_out: unchanged
        if self.merge_states:
            tree.lookup = {state: node for node, state in enumerate(tree.s_state)}
        tree.s_options[0], tree.s_space[0], tree.s_stage[0] = None, -1, 0
        tree.s_open[0], tree.s_first_step[0], tree.s_held[0] = True, None, None
        children = tree.s_children[0]
        if children:
            tree.s_N[0] = sum(tree.a_N[a] for a in children)
        tree.s_tried[0] = {tree.a_joint[a] for a in children}
        return tree

    def _subtree(self, new_root: int, keep_child):
        """Breadth-first numbering of the nodes under ``new_root``."""
        smap = {new_root: 0}
        order = [new_root]
        amap: dict[int, int] = {}
        aorder: list[int] = []
        i = 0
        while i < len(order):
            s = order[i]
            i += 1
            for a in self.s_children[s]:
                if s == new_root and not keep_child(self.a_joint[a]):
                    continue
                amap[a] = len(aorder)
                aorder.append(a)
                for sp in self.a_out[a]:
                    if sp not in smap:
                        smap[sp] = len(order)
                        order.append(sp)
        return smap, order, amap, aorder
