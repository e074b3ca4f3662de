"""Monte Carlo Tree Search with double progressive widening (DPW) for the team.

The tree lives in flat, node-indexed lists (state nodes and action nodes), as in
MCTS.jl's DPW tree. Joint actions are never enumerated: action widening takes the
heuristic joint actions first, then samples feasible ones robot by robot
(:mod:`ctaf.planning.joint_actions`). Outcomes come from the mission model's
``step`` (the one set of rules).

Search, per iteration, from the root down to ``depth``:

* action widening: a new joint action while #children <= k_a N(s)^alpha_a;
* selection: UCB q + c sqrt(log N(s) / n(s,a));
* state widening: a fresh (s', r) while #outcomes <= k_s n(s,a)^alpha_s, else a
  stored one, weighted by how often it was drawn (reuses count unless
  ``count_reuses`` is off, as in MCTS.jl); identical states share one node;
  a fresh draw follows the action node's draw trie (:mod:`ctaf.planning.transitions`)
  and steps the model only when its draws leave the paths sampled so far
  (``replay_transitions``: the same search, draw for draw);
* leaf estimate: a rollout (naive by default) to the end of the horizon, or for
  ``rollout_depth`` steps when set;
* backup q(s,a) += (q - q(s,a)) / n(s,a).

The decision is argmax Q at the root (ties: more visits, then the smaller joint
action). A terminal root answers all-stay with ``info["terminal"] = True``.

The same tree also searches over *goal options* (:mod:`ctaf.planning.options`): the
option model takes the mission model's place and a :class:`GoalSampler` the joint
action sampler's; :class:`MCTSPolicy` turns the chosen goals into primitive actions.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Mapping

import numpy as np

from ctaf.mission.actions import (ACTION_NAMES, GUIDED, SEARCH_ACTION, STAY_ACTION, Action,
                                  JointAction)
from ctaf.mission.model import MissionModel
from ctaf.mission.state import MOBILE, PERCEIVING, MissionState
from ctaf.planning.belief import (BeliefModels, FrontierPrior, frontier_value_from_count,
                                  future_per_robot)
from ctaf.planning.config import DPWConfig
from ctaf.planning.joint_actions import JointActionSampler, count_joint_actions
from ctaf.planning.options import GOTO, HOLD, Goal, GoalSampler, OptionModel
from ctaf.planning.policy import Policy, fixed_actions
from ctaf.planning.transitions import Replay, insert, replay
from ctaf.planning.value import potential, potential_key
from ctaf.seeding import BlockUniforms

_INF = math.inf
_TABLES: dict[tuple, tuple[list, ...]] = {}  # widening and UCB tables per (k, alpha, c)


class DPWPlanner:
    """MCTS-DPW over the mission model.

    Args:
        model: the generative model (``step``, ``is_terminal``, ``robot_actions``).
        config: the solver configuration; ``config.depth`` None uses the scenario's
            planning horizon.
    """

    def __init__(self, model: MissionModel, config: DPWConfig | None = None,
                 sampler=None):
        self.config = config or DPWConfig()
        self.frontier_value = self.config.frontier_prior(model.n_robots, model.capacity)
        self.frontier_from_count = self.config.frontier_from_count(model.n_robots,
                                                                   model.capacity)
        self.safe_entry = self.config.frontier_safe_entry(model.n_robots, model.capacity)
        self.robot_value = self.config.robot_value
        self.robot_value_scale = self.config.robot_value_scale(model.n_robots, model.capacity)
        self.use_model(model)
        depth = self.config.depth
        if depth is None:
            depth = getattr(getattr(model, "scenario", None), "planning_horizon", 5)
        self.depth = int(depth)
        self.sampler = sampler or JointActionSampler(
            self.config.prior_weight, self.config.min_success, self.config.prune_dominated,
            self.config.autonomous_threshold(model.n_robots, model.capacity),
            self.config.no_idle_threshold(model.n_robots, model.capacity))
        key = (self.config.k_action, self.config.alpha_action, self.config.k_state,
               self.config.alpha_state, self.config.exploration_constant)
        tables = _TABLES.get(key)
        if tables is None:
            tables = _TABLES[key] = ([], [], [], [])
        self._wa, self._ws, self._inv_sqrt, self._c_log = tables
        self._grow_tables(256)
        self.last_info: dict = {}
        # Replaying transitions needs shared state nodes and a model whose every draw
        # goes through its rules' recording helpers (it says so); other models step.
        self._replay = (self.config.replay_transitions and self.config.check_repeat_state
                        and getattr(model, "draws_through_rules", False))
        self._steps = 0  # generative steps of the current search
        self._replayed = 0  # fresh draws answered by a draw trie instead of a step
        self._new_tree()

    def use_model(self, model) -> None:
        """Search ``model`` from now on (with the frontier prior when it is set)."""
        self.base_model = model
        self.model = FrontierPrior(model, self.frontier_value, self.safe_entry) \
            if self.frontier_value else model

    # -- tree storage ------------------------------------------------------------
    def _new_tree(self) -> None:
        self.s_state: list[MissionState] = []
        self.s_N: list[int] = []
        self.s_children: list[list[int]] = []
        self.s_tried: list[set | None] = []
        self.s_options: list = []
        self.s_space: list[int] = []           # feasible joint actions (capped count)
        self.s_stage: list[int] = []           # 0: naive next, 1: supervision next, 2: sample
        self.s_open: list[bool] = []           # another joint action may still be added
        self.s_terminal: list[bool] = []
        self.s_seed: list = []                 # (joint, draw trie) of its rollout's first step
        self.s_held: list = []                 # actions held fixed there (sampler.fixed_at)
        self.a_joint: list[JointAction] = []
        self.a_N: list[int] = []
        self.a_Q: list[float] = []
        self.a_out: list[list[int]] = []       # outcome state nodes
        self.a_out_r: list[list[float]] = []   # their rewards
        self.a_out_n: list[list[int]] = []     # its weight: how often it was drawn
        self.a_out_index: list[dict] = []      # state node -> position in a_out
        self.a_trie: list = []                 # draw trie of its sampled steps
        self.lookup: dict[MissionState, int] = {}
        self.root = -1
        self.root_fixed: dict[int, Action] = {}
        self.root_frontier = 0
        self._leaf_values: dict[tuple, float] = {}

    def _add_state(self, state: MissionState) -> int:
        node = self._new_state_node(state)
        if self.config.check_repeat_state:
            self.lookup[state] = node
        return node

    def _new_state_node(self, state: MissionState) -> int:
        """Append a node for ``state`` (not entered in ``lookup``)."""
        node = len(self.s_state)
        self.s_state.append(state)
        self.s_N.append(0)
        self.s_children.append([])
        self.s_tried.append(None)
        self.s_options.append(None)
        self.s_space.append(-1)
        self.s_stage.append(0)
        self.s_open.append(True)
        self.s_terminal.append(self.model.is_terminal(state))
        self.s_seed.append(None)
        self.s_held.append(None)
        return node

    def _add_action(self, snode: int, joint: JointAction) -> int:
        node = len(self.a_joint)
        self.a_joint.append(joint)
        self.a_N.append(0)
        self.a_Q.append(0.0)
        self.a_out.append([])
        self.a_out_r.append([])
        self.a_out_n.append([])
        self.a_out_index.append({})
        seed = self.s_seed[snode]  # the rollout from this state sampled this action once
        if seed is not None and seed[0] == joint:
            self.a_trie.append(seed[1])
            self.s_seed[snode] = None  # a trie belongs to one action node
        else:
            self.a_trie.append(None)
        self.s_children[snode].append(node)
        return node

    @property
    def n_state_nodes(self) -> int:
        return len(self.s_state)

    @property
    def n_action_nodes(self) -> int:
        return len(self.a_joint)

    # -- search ------------------------------------------------------------------
    def plan(self, state: MissionState, rng: np.random.Generator | None = None,
             fixed: Mapping[int, Action] | None = None) -> JointAction:
        """Search from ``state`` and return the best joint action.

        Args:
            state: the root (the team's belief).
            rng: the generator for every draw; ``None`` uses ``config.seed``.
            fixed: robots whose action is already decided (mid-action robots): the
                joint actions at the root keep them.

        Returns:
            The argmax-Q joint action; all-stay (with ``fixed`` kept) at a terminal root.
        """
        cfg = self.config
        rng = rng if rng is not None else np.random.default_rng(cfg.seed)
        draws = BlockUniforms.wrap(rng)  # the same draws, cheaper; rng ends as if used directly
        try:
            return self._plan(state, draws, fixed)
        finally:
            if draws is not rng:
                draws.sync()

    def _plan(self, state: MissionState, rng: np.random.Generator | BlockUniforms,
              fixed: Mapping[int, Action] | None) -> JointAction:
        cfg = self.config
        fixed = dict(fixed or {})
        t0 = time.perf_counter()
        self._set_root(state, fixed)
        root = self.root
        if self.s_terminal[root]:
            joint = tuple(fixed.get(i, self.sampler.idle) for i in range(self.model.n_robots))
            self.last_info = {"terminal": True, "iterations": 0, "time_s": 0.0,
                              "steps": 0, "best_q": 0.0, "tree_states": self.n_state_nodes}
            return joint
        self._steps = self._replayed = 0
        forced = self._forced_root()
        if forced is not None:
            self.last_info = {"terminal": False, "iterations": 0, "time_s": 0.0, "steps": 0,
                              "best_q": 0.0, "tree_states": self.n_state_nodes,
                              "forced": True}
            return forced
        deadline = t0 + cfg.time_limit
        n = 0
        limit = cfg.n_iterations
        clock = time.perf_counter
        simulate = self._simulate
        depth = self.depth
        while n < limit:
            simulate(root, depth, rng)
            n += 1
            if clock() >= deadline:
                break
        best = self.best_action_node()
        self.last_info = {"terminal": False, "iterations": n, "time_s": clock() - t0,
                          "steps": self._steps, "replayed_transitions": self._replayed,
                          "best_q": self.a_Q[best],
                          "tree_states": self.n_state_nodes}
        return self.a_joint[best]

    def _forced_root(self) -> JointAction | None:
        """The only feasible joint action at the root, if there is just one."""
        root = self.root
        if self.s_options[root] is None:
            fixed = self.sampler.fixed_at(self.model, self.s_state[root], self.root_fixed)
            self.s_options[root] = self.sampler.options(self.model, self.s_state[root], fixed)
            self.s_space[root] = count_joint_actions(self.s_options[root], fixed,
                                                     self.model.capacity)
        if self.s_space[root] != 1:
            return None
        joint = [STAY_ACTION] * self.model.n_robots
        fixed = self.sampler.fixed_at(self.model, self.s_state[root], self.root_fixed)
        guided = sum(1 for a in fixed.values() if a.kind == GUIDED)
        for i, opt in enumerate(self.s_options[root]):
            if opt is None:
                joint[i] = fixed[i]
                continue
            # the one feasible choice: a guided action only while the supervisor is free
            a = next(a for a in opt[0] if a.kind != GUIDED or guided < self.model.capacity)
            guided += a.kind == GUIDED
            joint[i] = a
        return tuple(joint)

    def _set_root(self, state: MissionState, fixed: dict[int, Action]) -> None:
        keep = self.config.keep_tree and state in self.lookup
        if self.frontier_from_count:
            value = frontier_value_from_count(self.base_model, state)
            if value != self.frontier_value:  # the stored returns hold the old bonus
                keep = False
                self.frontier_value = value
                self.use_model(self.base_model)
        if self.robot_value_scale:
            value = self.robot_value_scale * future_per_robot(self.base_model, state)
            if value != self.robot_value:  # the stored returns hold the old value
                keep = False
                self.robot_value = value
        if keep:
            self._reroot(self.lookup[state], fixed)
        else:
            self._new_tree()
            self.root = self._add_state(state)
        self.root_fixed = fixed
        rules = self.model.rules
        self.root_frontier = rules.map.known_mask(state.visited) & ~state.visited
        if self.safe_entry and self.frontier_value:  # the leaf's prior: safe entries only
            safe_for = self.model.safe_for
            self.root_frontier = sum(
                1 << k for k in range(rules.n_sectors) if self.root_frontier >> k & 1
                and any(safe_for(i, k) for i, r in enumerate(state.robots)
                        if r.status & MOBILE))
        self._leaf_values = {}  # leaf values depend on the root's frontier

    def best_action_node(self) -> int:
        """The root child with the best Q (ties: more visits, then smaller joint)."""
        children = [a for a in self.s_children[self.root] if self.a_N[a] > 0]
        if not children:
            children = self.s_children[self.root]
        if self.config.final_action == "visits":
            return max(children, key=lambda a: (self.a_N[a], self.a_Q[a], tuple(
                (-x.kind, -x.target) for x in self.a_joint[a])))
        return max(children, key=lambda a: (self.a_Q[a], self.a_N[a],
                                            tuple((-x.kind, -x.target) for x in self.a_joint[a])))

    def _widen_actions(self, snode: int, rng: np.random.Generator) -> None:
        """Add one new joint action; note whether another one may follow."""
        self._add_joint_action(snode, rng)
        space = self.s_space[snode]
        self.s_open[snode] = space < 0 or len(self.s_tried[snode]) < space

    def _add_joint_action(self, snode: int, rng: np.random.Generator) -> None:
        """The naive, supervision and hybrid joint actions first, then samples."""
        space = self.s_space[snode]
        tried = self.s_tried[snode]
        if space >= 0 and tried is not None and len(tried) >= space:
            return  # every joint action the prior can produce is a child already
        model = self.model
        state = self.s_state[snode]
        held = self.s_held[snode]
        if held is None:
            held = self.s_held[snode] = self.sampler.fixed_at(
                model, state, self.root_fixed if snode == self.root else {})
        repeat = self.config.check_repeat_action
        if tried is None:
            tried = self.s_tried[snode] = set()
        joint = None
        stage = self.s_stage[snode]
        stages = self.sampler.stages
        while stage < len(stages) and joint is None:
            kind = stages[stage]
            cand = self.sampler.heuristic(model, state, held, kind)
            stage += 1
            if not repeat or cand not in tried:
                joint = cand
        self.s_stage[snode] = stage
        if joint is None:
            options = self.s_options[snode]
            if options is None:
                options = self.s_options[snode] = self.sampler.options(model, state, held)
                space = self.s_space[snode] = count_joint_actions(options, held,
                                                                  model.capacity)
                if repeat and len(tried) >= space:
                    return
            for _ in range(4):
                cand = self.sampler.sample(options, held, model.capacity, rng)
                if not repeat or cand not in tried:
                    joint = cand
                    break
            if joint is None:
                self.s_space[snode] = len(tried)  # the prior's reachable set looks used up
                return
        tried.add(joint)
        self._add_action(snode, joint)

    def leaf(self, state: MissionState) -> float:
        """The weighted leaf value of a state where the search stops.

        Memoized per root on what it reads (``potential_key``: many leaves differ only
        in their clock, tasks or score).
        """
        key = potential_key(self.model, state)
        value = self._leaf_values.get(key)
        if value is None:
            value = self._leaf_values[key] = self._leaf_value(state)
        return value

    def _leaf_value(self, state: MissionState) -> float:
        cfg = self.config
        value = 0.0  # potential() is 0 at a terminal state; the robot term is not
        if self.robot_value:
            for r in state.robots:
                if r.status & MOBILE:
                    value += self.robot_value
        if cfg.leaf_value == "none":
            return value
        return value + cfg.leaf_weight * potential(self.model, state, self.root_frontier,
                                                   self.frontier_value)

    def _grow_tables(self, n: int) -> None:
        """Widening thresholds k N^alpha, 1/sqrt(n) and c sqrt(log N), up to ``n``."""
        cfg = self.config
        c = cfg.exploration_constant
        size = max(2 * n, 256)
        if len(self._wa) >= size:
            return
        start = len(self._wa)
        for v in range(start, size):
            self._wa.append(cfg.k_action * v ** cfg.alpha_action)
            self._ws.append(cfg.k_state * v ** cfg.alpha_state)
            self._inv_sqrt.append(1.0 / math.sqrt(v) if v else _INF)
            self._c_log.append(c * math.sqrt(math.log(v)) if v > 1 else 0.0)

    def _simulate(self, snode: int, depth: int, rng: np.random.Generator) -> float:
        """One simulation from ``snode`` down ``depth`` steps; returns its return.

        Iterative: descend (widen, select, sample an outcome) until a new state, a
        terminal state or the horizon; estimate the leaf; back the return up.
        """
        cfg = self.config
        gamma = cfg.discount
        robot_value = self.robot_value
        count_reuses = cfg.count_reuses
        s_terminal, s_children, s_N, s_state = (self.s_terminal, self.s_children, self.s_N,
                                                self.s_state)
        s_open = self.s_open
        a_N, a_Q, a_out, a_out_r, a_out_n = (self.a_N, self.a_Q, self.a_out, self.a_out_r,
                                             self.a_out_n)
        a_joint, a_trie = self.a_joint, self.a_trie
        step = self.model.step
        # Fresh draws follow the action node's draw trie (exact, see __init__).
        rules = self.model.rules if self._replay else None
        wa, ws, inv_sqrt, c_logs = self._wa, self._ws, self._inv_sqrt, self._c_log
        path: list[tuple[int, int, float]] = []  # (state node, action node, reward)
        leaf = 0.0
        while True:
            if s_terminal[snode]:
                if robot_value:
                    leaf = self.leaf(s_state[snode])
                break
            if depth == 0:
                leaf = self.leaf(s_state[snode])
                break
            children = s_children[snode]
            N = s_N[snode]
            if N >= len(wa):
                self._grow_tables(N)
            if len(children) <= wa[N] and s_open[snode]:
                self._widen_actions(snode, rng)
            # UCB selection: q + c sqrt(log N / n)
            c_log = c_logs[N]  # c sqrt(log N), 0 for N <= 1
            best = -1
            best_score = -_INF
            for a in children:
                n = a_N[a]
                if n == 0:
                    best = a
                    break
                score = a_Q[a] + c_log * inv_sqrt[n]
                if score > best_score:
                    best_score = score
                    best = a
            a = best
            # state widening
            outs = a_out[a]
            if len(outs) <= ws[a_N[a]]:
                if rules is not None:
                    found, drawn = replay(a_trie[a], rng)
                    if found is not None:  # a path sampled before: no step needed
                        pos, r = found[0], found[1]
                        self._replayed += 1
                        if pos >= 0:
                            spnode = outs[pos]
                            a_out_n[a][pos] += 1
                            new_node = False
                        else:  # sampled by the leaf's rollout, not yet an outcome here
                            spnode, new_node, found[0] = self._record_outcome(a, found[2], r)
                    else:
                        sp, r, trace = self._traced_step(s_state[snode], a_joint[a], drawn,
                                                         rng)
                        spnode, new_node, pos = self._record_outcome(a, sp, r)
                        a_trie[a] = insert(a_trie[a], trace, [pos, r, sp])
                else:
                    sp, r, _ = step(s_state[snode], a_joint[a], rng)
                    self._steps += 1
                    spnode, new_node, _ = self._record_outcome(a, sp, r)
            else:
                new_node = False
                counts = a_out_n[a]
                u = rng.random() * sum(counts)
                pos = 0
                acc = counts[0]
                while acc <= u:
                    pos += 1
                    acc += counts[pos]
                spnode = outs[pos]
                r = a_out_r[a][pos]
                if count_reuses:
                    counts[pos] += 1
            path.append((snode, a, r))
            snode = spnode
            depth -= 1
            if new_node:
                leaf = self._estimate(spnode, depth, rng)
                break
        q = leaf
        half_life = cfg.half_life_s
        child = snode
        for s, a, r in reversed(path):
            q = r + gamma * q
            if half_life is not None:  # the return fades over the step's model time
                q *= 0.5 ** ((s_state[child].time_s - s_state[s].time_s) / half_life)
            n = a_N[a] + 1
            a_N[a] = n
            a_Q[a] += (q - a_Q[a]) / n
            s_N[s] += 1
            child = s
        return q

    def _traced_step(self, state: MissionState, joint: JointAction, drawn: list,
                     rng: np.random.Generator) -> tuple[MissionState, float, list]:
        """``step`` with the raw values ``drawn`` served first; also its draws' record."""
        rules = self.model.rules
        trace = rules.trace = []
        try:
            sp, r, _ = self.model.step(state, joint, Replay(drawn, rng) if drawn else rng)
        finally:
            rules.trace = None
        self._steps += 1
        return sp, r, trace

    def _record_outcome(self, a: int, sp: MissionState, r: float) -> tuple[int, bool, int]:
        """Count the stepped outcome ``sp`` of action node ``a``: (node, is new, position)."""
        if self.config.check_repeat_state:
            fresh = len(self.s_state)
            spnode = self.lookup.setdefault(sp, fresh)  # one hash of sp
            new_node = spnode == fresh
            if new_node:
                self._new_state_node(sp)
        else:
            spnode, new_node = self._new_state_node(sp), True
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

    # -- leaf estimate ---------------------------------------------------------------
    def _estimate(self, snode: int, remaining: int, rng: np.random.Generator) -> float:
        cfg = self.config
        state = self.s_state[snode]
        if self.s_terminal[snode]:
            return self.leaf(state) if self.robot_value else 0.0
        if cfg.rollout == "none":
            return self.leaf(state)
        steps = remaining if cfg.rollout_depth is None else cfg.rollout_depth
        total, disc, last = self.rollout(state, steps, rng, snode if self._replay else None)
        return total + disc * self.leaf(last)

    def rollout(self, state: MissionState, steps: int, rng: np.random.Generator,
                seed_node: int | None = None) -> tuple[float, float, MissionState]:
        """Run the rollout policy for ``steps`` steps from ``state``.

        With ``seed_node`` (the tree node of ``state``), the first step's draws are
        recorded there: if that joint action becomes the node's child, its draw trie
        starts from this sample (exact, see :mod:`ctaf.planning.transitions`).

        Returns:
            (discounted return, discount reached, last state); a terminal last state
            has leaf value 0.
        """
        model = self.model
        cfg = self.config
        gamma = cfg.discount
        half_life = cfg.half_life_s
        total = 0.0
        disc = 1.0
        kind = cfg.rollout
        rollout_joint = self.sampler.rollout_joint
        live = seed_node is not None  # a tree node's state, known not to be terminal
        for _ in range(steps):
            if live:
                live = False
            elif model.is_terminal(state):
                break
            # the first step's joint may become a child (it must be whole); the rest
            # only go to step
            joint = rollout_joint(model, state, kind, rng, seed_node is None)
            before = state.time_s
            if seed_node is None:
                state, r, _ = model.step(state, joint, rng)
                self._steps += 1
            else:
                nxt, r, trace = self._traced_step(state, joint, [], rng)
                self.s_seed[seed_node] = (joint, insert(None, trace, [-1, r, nxt]))
                state, seed_node = nxt, None
            if half_life is not None:
                disc *= 0.5 ** ((state.time_s - before) / half_life)
            total += disc * r
            disc *= gamma
        return total, disc, state

    # -- tree reuse ------------------------------------------------------------------
    def _reroot(self, new_root: int, fixed: dict[int, Action]) -> None:
        """Keep only the subtree under ``new_root`` (pruned, renumbered)."""
        s_space, s_stage, s_open = self.s_space, self.s_stage, self.s_open
        old = (self.s_state, self.s_N, self.s_children, self.s_tried, self.s_options,
               self.s_terminal, self.s_seed, self.s_held, self.a_joint, self.a_N, self.a_Q,
               self.a_out, self.a_out_r, self.a_out_n, self.a_trie)
        (s_state, s_N, s_children, s_tried, s_options, s_terminal, s_seed, s_held, a_joint,
         a_N, a_Q, a_out, a_out_r, a_out_n, a_trie) = old
        smap = {new_root: 0}
        order = [new_root]
        amap: dict[int, int] = {}
        aorder: list[int] = []
        i = 0
        while i < len(order):
            s = order[i]
            i += 1
            for a in s_children[s]:
                if s == new_root and fixed and any(a_joint[a][j] != act
                                                   for j, act in fixed.items()):
                    continue
                amap[a] = len(aorder)
                aorder.append(a)
                for sp in a_out[a]:
                    if sp not in smap:
                        smap[sp] = len(order)
                        order.append(sp)
        self._new_tree()
        for s in order:
            node = len(self.s_state)
            self.s_state.append(s_state[s])
            self.s_N.append(s_N[s])
            self.s_children.append([amap[a] for a in s_children[s] if a in amap])
            self.s_tried.append(None if s_tried[s] is None else set(s_tried[s]))
            self.s_options.append(s_options[s] if s != new_root else None)
            self.s_space.append(s_space[s] if s != new_root else -1)
            self.s_stage.append(s_stage[s] if s != new_root else 0)
            self.s_open.append(s_open[s] if s != new_root else True)
            self.s_terminal.append(s_terminal[s])
            self.s_seed.append(s_seed[s] if s != new_root else None)
            self.s_held.append(s_held[s] if s != new_root else None)
            if self.config.check_repeat_state:
                self.lookup[s_state[s]] = node
        for a in aorder:
            self.a_joint.append(a_joint[a])
            self.a_N.append(a_N[a])
            self.a_Q.append(a_Q[a])
            outs = [smap[sp] for sp in a_out[a]]
            self.a_out.append(outs)
            self.a_out_r.append(list(a_out_r[a]))
            self.a_out_n.append(list(a_out_n[a]))
            self.a_out_index.append({sp: k for k, sp in enumerate(outs)})
            self.a_trie.append(a_trie[a])  # its leaves hold positions in a_out: unchanged
        root_children = self.s_children[0]
        if root_children:
            self.s_N[0] = sum(self.a_N[a] for a in root_children)
        self.s_tried[0] = {self.a_joint[a] for a in root_children}
        self.root = 0

    # -- inspection --------------------------------------------------------------------
    def root_summary(self) -> dict:
        """The root's visits and, per joint action, its visits, Q and outcome count."""
        names = [r.id for r in self.model.scenario.robots] \
            if hasattr(self.model, "scenario") else list(range(self.model.n_robots))
        sectors = [s.id for s in self.model.scenario.sectors] \
            if hasattr(self.model, "scenario") else None
        root = self.root
        children = []
        for a in sorted(self.s_children[root], key=lambda a: (-self.a_N[a], a)):
            joint = self.a_joint[a]
            children.append({
                "action": {str(names[i]): _action_label(x, sectors) for i, x in enumerate(joint)},
                "visits": self.a_N[a], "q": self.a_Q[a], "outcomes": len(self.a_out[a])})
        state = self.s_state[root]
        return {"visits": self.s_N[root], "time_s": state.time_s,
                "robots": [[r.location, r.status, r.unreported] for r in state.robots],
                "info": dict(self.last_info), "children": children}

    def dump_tree(self, path: str | Path) -> Path:
        """Write :meth:`root_summary` as JSON to ``path``."""
        path = Path(path)
        path.write_text(json.dumps(self.root_summary(), indent=2))
        return path


def _action_label(action: Action, sectors) -> str:
    if action.kind == GOTO:
        return f"goto->{sectors[action.target] if sectors else action.target}"
    if action.kind == HOLD:
        return "hold"
    if action.kind == GUIDED:
        target = sectors[action.target] if sectors else action.target
        return f"{ACTION_NAMES[GUIDED]}->{target}"
    return ACTION_NAMES[action.kind]


class MCTSPolicy(Policy):
    """Receding-horizon MCTS-DPW in the SimPy world.

    At each decision epoch it plans from the team's belief, over the horizon, on the
    mission model restricted to the map known so far (:mod:`ctaf.planning.belief`).
    Robots mid-action carry on: their task, with its finish time, is part of the
    state, so the model frees them when the world will. A robot still waiting for
    the supervisor keeps its guided action at the root. Events drop the kept tree.

    With goal options (``config.uses_goal_options`` for the team) the tree chooses a
    goal sector per robot; between plans an idle robot takes the next primitive
    action toward its goal, and the policy plans again when an idle robot's goal is
    done or gone, or after an event.

    Args:
        config: solver configuration (``depth`` None = the scenario's horizon).
        restrict_map: plan on the known map only (the documented default); False
            plans on the true adjacency (a leak, for ablations only).
    """

    name = "mcts"

    def __init__(self, config: DPWConfig | None = None, restrict_map: bool = True,
                 search_first: bool = False):
        self.config = config or DPWConfig()
        self.restrict_map = restrict_map
        self.search_first = search_first
        self.planner: DPWPlanner | None = None
        self.goal_options = False  # decided per team in reset()
        self._supervision = JointActionSampler()

    def reset(self, model: MissionModel, rng: np.random.Generator) -> None:
        self.model = model
        self.views = BeliefModels(model, self.restrict_map)
        cfg = self.config
        self.goal_options = cfg.uses_goal_options(model.n_robots, model.capacity)
        sampler = GoalSampler(cfg.prior_weight) if self.goal_options else None
        self.planner = DPWPlanner(model, cfg, sampler)
        self.rng = np.random.default_rng([int(cfg.seed), int(rng.integers(2 ** 32))])
        self.last_view = None
        self.option_model = None
        self.goals = None  # the last plan's goal per robot (goal options)
        self.plans = 0

    def _plan(self, state: MissionState, fixed: dict[int, Action]) -> JointAction:
        """A primitive joint action from a search (over goals with ``goal_options``)."""
        view = self.views(state.visited)
        planner = self.planner
        cfg = self.config
        if view is not self.last_view:
            if self.goal_options:
                self.option_model = OptionModel.for_config(view, cfg)
                planner.use_model(self.option_model)
            else:
                planner.use_model(view)
            planner._new_tree()  # a tree grown on another known map is stale
            self.last_view = view
        self.plans += 1
        if not self.goal_options:
            return planner.plan(state, self.rng, fixed)
        # a robot still queued for the supervisor keeps heading to its next sector
        goals_fixed = {i: Goal(GOTO, a.target) for i, a in fixed.items()
                       if a.kind == GUIDED and state.tasks[i] is None}
        self.goals = planner.plan(state, self.rng, goals_fixed)
        return self._translate(state, self.goals, fixed)

    def decide(self, state, idle, committed, rng):
        if self.search_first:
            # macro-action, as in both baselines: search where coverage can still rise
            out = {}
            searching = {state.robots[j].location for j, a in committed.items()
                         if a == SEARCH_ACTION}
            for i in idle:
                r = state.robots[i]
                if r.status & PERCEIVING and r.status & MOBILE \
                        and state.coverage[r.location] < 2 and r.location not in searching:
                    out[i] = SEARCH_ACTION
                    searching.add(r.location)
            if len(out) == len(idle):
                return out
        fixed = fixed_actions(self.model.n_robots, idle, committed)
        if self.goal_options and self._goals_hold(state, idle):
            joint = self._translate(state, self.goals, fixed)  # options run to their end
        else:
            joint = self._plan(state, fixed)
        return {i: joint[i] for i in idle}

    def _goals_hold(self, state: MissionState, idle) -> bool:
        """Whether every idle robot still has a live goal from the last plan."""
        goals = self.goals
        if goals is None:
            return False
        model = self.option_model
        for i in idle:
            g = goals[i]
            if g.kind == HOLD or model.done(state, i, g) or g not in model.goals(state, i):
                return False
        return True

    def _translate(self, state: MissionState, goals, fixed) -> JointAction:
        """Primitive actions toward ``goals``; robots queued for the supervisor keep theirs."""
        joint = list(self.option_model.joint(state, goals))
        for i, a in fixed.items():
            if state.tasks[i] is None:
                joint[i] = a
        return tuple(joint)

    def notify(self, event, state):
        if self.planner is not None:
            self.planner._new_tree()
        self.goals = None  # replan after an event

    def finished(self, state):
        """Nothing left: no robot has work, or the plan for a free team is all-stay."""
        rules = self.model.rules
        active = [i for i in range(self.model.n_robots) if rules.is_active(state, i)]
        if not active:
            return True
        view = self.views(state.visited)
        busy = False
        for i in active:
            robot = state.robots[i]
            if robot.status & PERCEIVING and state.coverage[robot.location] < 2:
                busy = True
                break
            if view.rules.has_frontier_target(state, i) \
                    or self._supervision.supervision_choice(view, state, i)[0] != STAY_ACTION:
                busy = True
                break
        if not busy:
            return True
        joint = self._plan(state, {})
        return all(joint[i] == STAY_ACTION for i in active)
