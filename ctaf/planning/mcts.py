"""Monte Carlo Tree Search with double progressive widening (DPW) for the team.

Read it beside MCTS.jl's ``dpw.jl``: :class:`DPWPlanner` keeps a
:class:`ctaf.planning.tree.DPWTree` and runs, per iteration, this simulation
(``_simulate``, iterative: descend, then back up), with the stages named as in
the code::

    simulate(s, d):
        if terminal(s):  return leaf(s) if robot_value else 0
        if d == 0:       return leaf(s)
        if |children(s)| <= k_a N(s)^alpha_a:   a = widen_actions(s)     # new joint action
        if no new a:                            a = select_ucb(s)  # argmax q + c sqrt(log N / n)
        if |outcomes(a)| <= k_s n(a)^alpha_s:   s', r, new = outcomes.fresh(s, a)
        else:                                   s', r = reuse_outcome(a)  # by weight
        if new: q = r + gamma * estimate(s', d - 1)                       # rollout + leaf
        else:   q = r + gamma * simulate(s', d - 1)
        backup(s, a, q)                         # n(a) += 1; q(a) += (q - q(a)) / n(a)
        return q

A child just added is the one unvisited child, the one UCB would pick, so it is
taken without scoring the others. Widening takes the sampler's heuristic joint
actions first (for primitive actions: naive, supervision, hybrid;
:mod:`ctaf.planning.joint_actions`), then samples
feasible ones robot by robot; joint actions are never enumerated. A stored outcome
is reused in proportion to its weight, which counts reuses too unless
``count_reuses`` is off (MCTS.jl draws from its list of generated transitions).
Identical states share one node (``check_repeat_state``). A fresh outcome comes
from the outcome sampler (:mod:`ctaf.planning.outcomes`): a plain ``step``, or the
draw-trie replay that gives the same sample with fewer steps. The leaf estimate is
a rollout (naive by default) to the end of the horizon, or for ``rollout_depth``
steps, plus the leaf value. With ``half_life_s`` the return also fades over each
step's mission time.

The decision is the root child with the most visits (``final_action="visits"``,
ties: higher Q) or the best Q (``"q"``, MCTS.jl's; ties: more visits); remaining
ties go to the smaller joint action. A terminal root answers all-stay with
``info["terminal"] = True``; a root with one feasible joint action answers it
without searching (``info["forced"]``).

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

from ctaf.memo import MISSING, Memo
from ctaf.mission.actions import (ACTION_NAMES, GUIDED, SEARCH_ACTION, STAY_ACTION, Action,
                                  JointAction)
from ctaf.mission.model import MissionModel
from ctaf.mission.state import MOBILE, PERCEIVING, MissionState
from ctaf.planning.belief import (BeliefModels, FrontierPrior, frontier_value_from_count,
                                  future_per_robot)
from ctaf.planning.config import DPWConfig
from ctaf.planning.joint_actions import JointActionSampler, count_joint_actions
from ctaf.planning.options import GOTO, HOLD, Goal, GoalSampler, OptionModel
from ctaf.planning.outcomes import outcome_sampler
from ctaf.planning.policy import Policy, fixed_actions
from ctaf.planning.protocols import GenerativeModel, Sampler
from ctaf.planning.tree import DPWTree
from ctaf.planning.value import potential, potential_key
from ctaf.seeding import BlockUniforms

_INF = math.inf
# widening and UCB tables (grown on demand), keyed by the parameters they are made of
_TABLES = Memo(limit=None)


class DPWPlanner:
    """MCTS-DPW over a generative model.

    Args:
        model: the generative model (``step``, ``is_terminal``, ``rules``, ...).
        config: the solver configuration; ``config.depth`` None uses the scenario's
            planning horizon.
        sampler: the joint action sampler (default: primitive joint actions).
    """

    def __init__(self, model: GenerativeModel, config: DPWConfig | None = None,
                 sampler: Sampler | None = None):
        cfg = self.config = (config or DPWConfig()).for_team(model.n_robots, model.capacity)
        self.frontier_value = cfg.frontier_value
        self.frontier_from_count = cfg.frontier_from_count
        self.safe_entry = cfg.frontier_safe_entry
        self.robot_value = cfg.robot_value
        self.robot_value_scale = cfg.robot_value_from_count
        self.use_model(model)
        depth = cfg.depth
        if depth is None:
            depth = getattr(getattr(model, "scenario", None), "planning_horizon", 5)
        self.depth = int(depth)
        self.sampler = sampler or JointActionSampler(
            cfg.prior_weight, cfg.min_success, cfg.prune_dominated,
            cfg.min_autonomous_success, cfg.no_idle_success)
        key = (cfg.k_action, cfg.alpha_action, cfg.k_state, cfg.alpha_state,
               cfg.exploration_constant)
        self._wa, self._ws, self._inv_sqrt, self._c_log = _TABLES.get(key, _empty_tables)
        self._grow_tables(256)
        self.last_info: dict = {}
        self.new_tree()

    def use_model(self, model) -> None:
        """Search ``model`` from now on (with the frontier prior when it is set)."""
        self.plain_model = model  # the model given, without the frontier prior
        self.model = FrontierPrior(model, self.frontier_value, self.safe_entry) \
            if self.frontier_value else model
        cfg = self.config
        self.outcomes = outcome_sampler(self.model, cfg.replay_transitions,
                                        cfg.check_repeat_state)

    def new_tree(self) -> None:
        """Drop the tree (the next search starts from an empty one)."""
        self.tree = DPWTree(self.config.check_repeat_state)
        self.root = -1
        self.root_fixed: dict[int, Action] = {}
        self.root_frontier = 0
        self._leaf_values = Memo()  # keyed by potential_key (what the leaf reads)

    @property
    def n_state_nodes(self) -> int:
        return self.tree.n_state_nodes

    @property
    def n_action_nodes(self) -> int:
        return self.tree.n_action_nodes

    # -- search ------------------------------------------------------------------
    def plan(self, state: MissionState, rng: np.random.Generator | None = None,
             fixed: Mapping[int, Action] | None = None) -> JointAction:
        """Search from ``state`` and return the chosen joint action.

        Args:
            state: the root (the team's belief).
            rng: the generator for every draw; ``None`` uses ``config.seed``.
            fixed: robots whose action is already decided (mid-action robots): the
                joint actions at the root keep them.

        Returns:
            The root child :meth:`best_action_node` picks; all-stay (with ``fixed``
            kept) at a terminal root.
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
        tree, root = self.tree, self.root
        if tree.s_terminal[root]:
            joint = tuple(fixed.get(i, self.sampler.idle) for i in range(self.model.n_robots))
            self.last_info = {"terminal": True, "iterations": 0, "time_s": 0.0,
                              "steps": 0, "best_q": 0.0, "tree_states": self.n_state_nodes}
            return joint
        outcomes = self.outcomes
        outcomes.steps = outcomes.replayed = 0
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
                          "steps": outcomes.steps, "replayed_transitions": outcomes.replayed,
                          "best_q": tree.a_Q[best], "tree_states": self.n_state_nodes}
        return tree.a_joint[best]

    def _forced_root(self) -> JointAction | None:
        """The only feasible joint action at the root, if there is just one."""
        tree, root = self.tree, self.root
        if tree.s_options[root] is None:
            fixed = self.sampler.fixed_at(self.model, tree.s_state[root], self.root_fixed)
            tree.s_options[root] = self.sampler.options(self.model, tree.s_state[root], fixed)
            tree.s_space[root] = count_joint_actions(tree.s_options[root], fixed,
                                                     self.model.capacity)
        if tree.s_space[root] != 1:
            return None
        joint = [STAY_ACTION] * self.model.n_robots
        fixed = self.sampler.fixed_at(self.model, tree.s_state[root], self.root_fixed)
        guided = sum(1 for a in fixed.values() if a.kind == GUIDED)
        for i, opt in enumerate(tree.s_options[root]):
            if opt is None:
                joint[i] = fixed[i]
                continue
            # the one feasible choice: a guided action only while the supervisor is free
            a = next(a for a in opt[0] if a.kind != GUIDED or guided < self.model.capacity)
            guided += a.kind == GUIDED
            joint[i] = a
        return tuple(joint)

    def _set_root(self, state: MissionState, fixed: dict[int, Action]) -> None:
        keep = self.config.keep_tree and state in self.tree.lookup
        if self.frontier_from_count:
            value = frontier_value_from_count(self.plain_model, state)
            if value != self.frontier_value:  # the stored returns hold the old bonus
                keep = False
                self.frontier_value = value
                self.use_model(self.plain_model)
        if self.robot_value_scale:
            value = self.robot_value_scale * future_per_robot(self.plain_model, state)
            if value != self.robot_value:  # the stored returns hold the old value
                keep = False
                self.robot_value = value
        if keep:
            self.tree = self.tree.reroot(self.tree.lookup[state], lambda joint: all(
                joint[j] == act for j, act in fixed.items()))
            self.root = 0
        else:
            self.new_tree()
            self.root = self.tree.add_state_node(state, self.model.is_terminal(state))
        self.root_fixed = fixed
        rules = self.model.rules
        self.root_frontier = rules.map.known_mask(state.visited) & ~state.visited
        if self.safe_entry and self.frontier_value:  # the leaf's prior: safe entries only
            safe_for = self.model.safe_for
            self.root_frontier = sum(
                1 << k for k in range(rules.n_sectors) if self.root_frontier >> k & 1
                and any(safe_for(i, k) for i, r in enumerate(state.robots)
                        if r.status & MOBILE))
        self._leaf_values = Memo()  # leaf values depend on the root's frontier

    def best_action_node(self) -> int:
        """The root child ``final_action`` picks (ties: the other count, then the
        smaller joint action)."""
        tree = self.tree
        a_N, a_Q, a_joint = tree.a_N, tree.a_Q, tree.a_joint
        children = [a for a in tree.s_children[self.root] if a_N[a] > 0]
        if not children:
            children = tree.s_children[self.root]
        if self.config.final_action == "visits":
            return max(children, key=lambda a: (a_N[a], a_Q[a], tuple(
                (-x.kind, -x.target) for x in a_joint[a])))
        return max(children, key=lambda a: (a_Q[a], a_N[a],
                                            tuple((-x.kind, -x.target) for x in a_joint[a])))

    # -- the simulation's stages ----------------------------------------------------
    def _simulate(self, snode: int, depth: int, rng) -> float:
        """One simulation from ``snode`` down ``depth`` steps (the module's pseudocode);
        returns its return."""
        tree = self.tree
        s_terminal, s_children, s_N, s_open = (tree.s_terminal, tree.s_children, tree.s_N,
                                               tree.s_open)
        a_N, a_out = tree.a_N, tree.a_out
        wa, ws = self._wa, self._ws
        select_ucb, reuse_outcome, fresh = self._select_ucb, self._reuse_outcome, \
            self.outcomes.fresh
        widen_actions = self._widen_actions
        path: list[tuple[int, int, float]] = []  # (state node, action node, reward)
        while True:
            if s_terminal[snode]:
                leaf = self.leaf(tree.s_state[snode]) if self.robot_value else 0.0
                break
            if depth == 0:
                leaf = self.leaf(tree.s_state[snode])
                break
            N = s_N[snode]
            if N >= len(wa):
                self._grow_tables(N)
            children = s_children[snode]
            if len(children) <= wa[N] and s_open[snode]:
                a = widen_actions(snode, rng)
                if a < 0:  # nothing new: select among the children there are
                    a = select_ucb(children, N)
            else:
                a = select_ucb(children, N)
            if len(a_out[a]) <= ws[a_N[a]]:
                spnode, new_node, r = fresh(tree, snode, a, rng)
            else:
                spnode, r = reuse_outcome(a, rng)
                new_node = False
            path.append((snode, a, r))
            snode = spnode
            depth -= 1
            if new_node:
                leaf = self._estimate(spnode, depth, rng)
                break
        return self._backup(path, snode, leaf)

    def _select_ucb(self, children: list[int], N: int) -> int:
        """The child with the best q + c sqrt(log N / n); an unvisited child first."""
        a_N, a_Q = self.tree.a_N, self.tree.a_Q
        c_log = self._c_log[N]  # c sqrt(log N), 0 for N <= 1
        inv_sqrt = self._inv_sqrt
        best = -1
        best_score = -_INF
        for a in children:
            n = a_N[a]
            if n == 0:
                return a
            score = a_Q[a] + c_log * inv_sqrt[n]
            if score > best_score:
                best_score = score
                best = a
        return best

    def _reuse_outcome(self, a: int, rng) -> tuple[int, float]:
        """A stored outcome of ``a``, drawn in proportion to its weight: (node, r)."""
        tree = self.tree
        counts = tree.a_out_n[a]
        u = rng.random() * sum(counts)
        pos = 0
        acc = counts[0]
        while acc <= u:
            pos += 1
            acc += counts[pos]
        if self.config.count_reuses:
            counts[pos] += 1
        return tree.a_out[a][pos], tree.a_out_r[a][pos]

    def _backup(self, path: list[tuple[int, int, float]], last: int, leaf: float) -> float:
        """Back the return up ``path`` (ending at state node ``last``): running means."""
        tree = self.tree
        a_N, a_Q, s_N, s_state = tree.a_N, tree.a_Q, tree.s_N, tree.s_state
        gamma = self.config.discount
        half_life = self.config.half_life_s
        q = leaf
        child = last
        for s, a, r in reversed(path):
            q = r + gamma * q
            if half_life is not None:  # the return fades over the step's model time
                q *= 0.5 ** ((s_state[child].time_s - s_state[s].time_s) / half_life)
                child = s
            n = a_N[a] + 1
            a_N[a] = n
            Q = a_Q[a]
            a_Q[a] = Q + (q - Q) / n
            s_N[s] += 1
        return q

    def _widen_actions(self, snode: int, rng) -> int:
        """Add one new joint action and note whether another one may follow.

        Returns the new action node, or -1 if none was added. A new child is the one
        unvisited child (each child is selected in the simulation that adds it), so
        UCB selection would pick it: the caller takes it without scoring.
        """
        a = self._add_joint_action(snode, rng)
        tree = self.tree
        space = tree.s_space[snode]
        tree.s_open[snode] = space < 0 or len(tree.s_tried[snode]) < space
        return a

    def _add_joint_action(self, snode: int, rng) -> int:
        """The sampler's heuristic joint actions first, then samples: the new action
        node, or -1."""
        tree = self.tree
        space = tree.s_space[snode]
        tried = tree.s_tried[snode]
        if space >= 0 and tried is not None and len(tried) >= space:
            return -1  # every joint action the prior can produce is a child already
        model = self.model
        sampler = self.sampler
        state = tree.s_state[snode]
        held = tree.s_held[snode]
        if held is None:
            held = tree.s_held[snode] = sampler.fixed_at(
                model, state, self.root_fixed if snode == self.root else {})
        repeat = self.config.check_repeat_action
        if tried is None:
            tried = tree.s_tried[snode] = set()
        joint = None
        stage = tree.s_stage[snode]
        stages = sampler.stages
        while stage < len(stages) and joint is None:
            cand = sampler.heuristic(model, state, held, stages[stage])
            stage += 1
            if not repeat or cand not in tried:
                joint = cand
        tree.s_stage[snode] = stage
        if joint is None:
            options = tree.s_options[snode]
            if options is None:
                options = tree.s_options[snode] = sampler.options(model, state, held)
                space = tree.s_space[snode] = count_joint_actions(options, held,
                                                                  model.capacity)
                if repeat and len(tried) >= space:
                    return -1
            for _ in range(4):
                cand = sampler.sample(options, held, model.capacity, rng)
                if not repeat or cand not in tried:
                    joint = cand
                    break
            if joint is None:
                tree.s_space[snode] = len(tried)  # the prior's reachable set looks used up
                return -1
        tried.add(joint)
        return tree.add_action_node(snode, joint)

    # -- leaf estimate ---------------------------------------------------------------
    def leaf(self, state: MissionState) -> float:
        """The weighted leaf value of a state where the search stops.

        Memoized per root on what it reads (``potential_key``: many leaves differ only
        in their clock, tasks or score).
        """
        key = potential_key(self.model, state)
        value = self._leaf_values.table.get(key, MISSING)  # Memo.get inlined: hot
        if value is MISSING:
            value = self._leaf_values.store(key, self._leaf_value(state))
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

    def _estimate(self, snode: int, remaining: int, rng) -> float:
        """Leaf estimate at a new state node: rollout return plus the leaf value."""
        tree = self.tree
        state = tree.s_state[snode]
        if tree.s_terminal[snode]:
            return self.leaf(state) if self.robot_value else 0.0
        cfg = self.config
        if cfg.rollout == "none":
            return self.leaf(state)
        steps = remaining if cfg.rollout_depth is None else cfg.rollout_depth
        total, disc, last = self.rollout(state, steps, rng, snode)
        return total + disc * self.leaf(last)

    def rollout(self, state: MissionState, steps: int, rng,
                from_node: int | None = None) -> tuple[float, float, MissionState]:
        """Run the rollout policy for ``steps`` steps from ``state``.

        With ``from_node`` (the tree node of ``state``, not terminal), the first step
        goes through the outcome sampler's ``first_rollout_step``, which may keep its
        draws for the action node of that joint action should it become a child.

        Returns:
            (discounted return, discount reached, last state); a terminal last state
            has leaf value 0.
        """
        model = self.model
        cfg = self.config
        gamma = cfg.discount
        half_life = cfg.half_life_s
        kind = cfg.rollout
        rollout_joint = self.sampler.rollout_joint
        outcomes = self.outcomes
        step = outcomes.step
        total = 0.0
        disc = 1.0
        for _ in range(steps):
            before = state.time_s
            if from_node is not None:  # its joint may become a child: it must be whole
                joint = rollout_joint(model, state, kind, rng, False)
                state, r = outcomes.first_rollout_step(self.tree, from_node, joint, rng)
                from_node = None
            elif model.is_terminal(state):
                break
            else:  # the joint only goes to step
                state, r = step(state, rollout_joint(model, state, kind, rng, True), rng)
            if half_life is not None:
                disc *= 0.5 ** ((state.time_s - before) / half_life)
            total += disc * r
            disc *= gamma
        return total, disc, state

    # -- inspection --------------------------------------------------------------------
    def root_summary(self) -> dict:
        """The root's visits and, per joint action, its visits, Q and outcome count."""
        names = [r.id for r in self.model.scenario.robots] \
            if hasattr(self.model, "scenario") else list(range(self.model.n_robots))
        sectors = [s.id for s in self.model.scenario.sectors] \
            if hasattr(self.model, "scenario") else None
        tree, root = self.tree, self.root
        children = []
        for a in sorted(tree.s_children[root], key=lambda a: (-tree.a_N[a], a)):
            joint = tree.a_joint[a]
            children.append({
                "action": {str(names[i]): _action_label(x, sectors) for i, x in enumerate(joint)},
                "visits": tree.a_N[a], "q": tree.a_Q[a], "outcomes": len(tree.a_out[a])})
        state = tree.s_state[root]
        return {"visits": tree.s_N[root], "time_s": state.time_s,
                "robots": [[r.location, r.status, r.unreported] for r in state.robots],
                "info": dict(self.last_info), "children": children}

    def dump_tree(self, path: str | Path) -> Path:
        """Write :meth:`root_summary` as JSON to ``path``."""
        path = Path(path)
        path.write_text(json.dumps(self.root_summary(), indent=2))
        return path


def _empty_tables() -> tuple[list, list, list, list]:
    return [], [], [], []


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

    With goal options (``goal_options`` on for the team, :meth:`DPWConfig.for_team`)
    the tree chooses a goal sector per robot; between plans an idle robot takes the next primitive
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
        cfg = self.config.for_team(model.n_robots, model.capacity)
        self.goal_options = cfg.goal_options == "on"
        sampler = GoalSampler(cfg.prior_weight) if self.goal_options else None
        self.planner = DPWPlanner(model, cfg, sampler)
        self.rng = np.random.default_rng([int(cfg.seed), int(rng.integers(2 ** 32))])
        self.last_view = None
        self.option_model = None
        self.goals = None  # the last plan's goal per robot (goal options)

    def _plan(self, state: MissionState, fixed: dict[int, Action]) -> JointAction:
        """A primitive joint action from a search (over goals with ``goal_options``)."""
        view = self.views(state.visited)
        planner = self.planner
        if view is not self.last_view:
            if self.goal_options:
                self.option_model = OptionModel.for_config(view, planner.config)
                planner.use_model(self.option_model)
            else:
                planner.use_model(view)
            planner.new_tree()  # a tree grown on another known map is stale
            self.last_view = view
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
            self.planner.new_tree()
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
