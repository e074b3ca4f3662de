"""pomdp_py's POUCT on the ctaf mission MDP, for side-by-side benchmarks.

The adapter wraps the *same* generative model (``MissionModel.step`` on the same
restricted belief model as :class:`MCTSPolicy`): the observation is the next
state itself (a fully observed MDP), the transition draws ``step`` and the reward
model hands back the reward of that very draw. POUCT enumerates the joint actions
at each node through ``get_all_actions``; for a large team the adapter offers a
fixed sample of joint actions from the same prior the DPW sampler uses, since
pomdp_py has no action widening. Needs the ``bench`` extra (``pip install -e .[bench]``).
"""

from __future__ import annotations

import itertools
import random
import time

import numpy as np
import pomdp_py

from ctaf.mission.actions import GUIDED, STAY_ACTION
from ctaf.mission.model import MissionModel
from ctaf.planning.belief import BeliefModels
from ctaf.planning.joint_actions import JointActionSampler, naive_joint
from ctaf.planning.policy import Policy, fixed_actions


class _Wrapped:
    """pomdp_py wants its own State/Observation/Action types: one hashable value each,
    equal to another of the same type around an equal value."""

    __slots__ = ()

    def __init__(self, value):
        self.value = value

    def __hash__(self):
        return hash(self.value)

    def __eq__(self, other):
        return type(other) is type(self) and self.value == other.value


class _State(_Wrapped, pomdp_py.State):
    __slots__ = ("value",)  # a MissionState


class _Obs(_Wrapped, pomdp_py.Observation):
    __slots__ = ("value",)  # the next MissionState (a fully observed MDP)


class _Action(_Wrapped, pomdp_py.Action):
    __slots__ = ("value",)  # a joint action


class MissionPOMDP:
    """The pomdp_py models around one ctaf ``MissionModel``.

    Args:
        model: the (restricted) mission model.
        rng: the generator every draw of ``step`` uses.
        max_actions: cap on joint actions offered per node (sampled beyond it).
    """

    def __init__(self, model: MissionModel, rng: np.random.Generator, max_actions: int = 64):
        self.model = model
        self.rng = rng
        self.max_actions = max_actions
        self.fixed: dict = {}
        self.root = None
        self.steps = 0
        self._last = None
        self._actions: dict = {}
        self.sampler = JointActionSampler()
        outer = self

        class T(pomdp_py.TransitionModel):
            def sample(self, state, action):
                sp, r, _ = outer.model.step(state.value, action.value, outer.rng)
                outer.steps += 1
                nxt = _State(sp)
                outer._last = (state, action, nxt, r)
                return nxt

        class O(pomdp_py.ObservationModel):  # noqa: E742 - pomdp_py names the model O
            def sample(self, next_state, action):
                return _Obs(next_state.value)

        class R(pomdp_py.RewardModel):
            def sample(self, state, action, next_state):
                last = outer._last
                if last is not None and last[0] is state and last[2] is next_state:
                    return last[3]
                return 0.0

        class P(pomdp_py.RolloutPolicy):
            def get_all_actions(self, state=None, history=None):
                return outer.actions(state.value if state is not None else outer.root,
                                     not history)

            def rollout(self, state, history=None):
                return _Action(naive_joint(outer.model, state.value))

            def sample(self, state):
                return self.rollout(state)

        self.transition, self.observation, self.reward, self.policy = T(), O(), R(), P()

    def actions(self, s, at_root: bool):
        """All legal joint actions of ``s`` (capacity kept), or a prior sample of them."""
        key = (s, at_root)
        cached = self._actions.get(key)
        if cached is not None:
            return cached
        model = self.model
        fixed = self.fixed if at_root else {}
        per = [[fixed[i]] if i in fixed else model.robot_actions(s, i)
               for i in range(model.n_robots)]
        size = 1
        for p in per:
            size *= len(p)
        if size <= self.max_actions:
            joints = [j for j in itertools.product(*per)
                      if sum(1 for a in j if a.kind == GUIDED) <= model.capacity]
        else:
            options = self.sampler.options(model, s, fixed)
            seen = {naive_joint(model, s, fixed)}
            for _ in range(4 * self.max_actions):
                if len(seen) >= self.max_actions:
                    break
                seen.add(self.sampler.sample(options, fixed, model.capacity, self.rng))
            joints = sorted(seen)
        out = [_Action(j) for j in joints]
        if len(self._actions) > 200000:
            self._actions.clear()
        self._actions[key] = out
        return out

    def agent(self, state) -> pomdp_py.Agent:
        self.root = state
        return pomdp_py.Agent(pomdp_py.Particles([_State(state)]), self.policy,
                              self.transition, self.observation, self.reward)


def pouct(depth: int, num_sims: int = -1, planning_time: float = -1.0,
          exploration: float = 1.0, policy=None) -> pomdp_py.POUCT:
    """A POUCT with the same depth, discount 1 and a naive rollout to the horizon."""
    return pomdp_py.POUCT(max_depth=depth, num_sims=num_sims, planning_time=planning_time,
                          discount_factor=1.0, exploration_const=exploration,
                          rollout_policy=policy)


class POUCTPolicy(Policy):
    """pomdp_py's POUCT as a receding-horizon policy (same belief model as MCTSPolicy).

    Args:
        max_time: planning seconds per decision.
        num_sims: simulations per decision (-1: time only).
        depth: horizon (None: the scenario's).
        exploration: UCB constant.
        seed: seed of python ``random`` (pomdp_py's own draws) and of the model's rng.
    """

    name = "pomdp_py"

    def __init__(self, max_time: float = 0.02, num_sims: int = -1, depth: int | None = None,
                 exploration: float = 1.0, seed: int = 0):
        self.max_time = max_time
        self.num_sims = num_sims
        self.depth = depth
        self.exploration = exploration
        self.seed = seed

    def reset(self, model, rng):
        self.model = model
        self.views = BeliefModels(model)
        draw = int(rng.integers(2 ** 32))
        self.rng = np.random.default_rng([self.seed, draw])
        random.seed(draw)
        self.depth_ = self.depth or model.scenario.planning_horizon

    def _plan(self, state, fixed):
        adapter = MissionPOMDP(self.views(state.visited), self.rng)
        adapter.fixed = fixed
        if self.model.rules.is_terminal(state):
            return tuple(fixed.get(i, STAY_ACTION) for i in range(self.model.n_robots))
        planner = pouct(self.depth_, self.num_sims, self.max_time if self.num_sims < 0
                        else -1.0, self.exploration, adapter.policy)
        return planner.plan(adapter.agent(state)).value

    def decide(self, state, idle, committed, rng):
        joint = self._plan(state, fixed_actions(self.model.n_robots, idle, committed))
        return {i: joint[i] for i in idle}

    def finished(self, state):
        rules = self.model.rules
        active = [i for i in range(self.model.n_robots) if rules.is_active(state, i)]
        if not active:
            return True
        joint = self._plan(state, {})
        return all(joint[i] == STAY_ACTION for i in active)


def time_pouct(model: MissionModel, state, depth: int, num_sims: int,
               rng: np.random.Generator, exploration: float = 1.0) -> dict:
    """Plan once with POUCT; wall time, simulations and generative steps."""
    adapter = MissionPOMDP(model, rng)
    planner = pouct(depth, num_sims, -1.0, exploration, adapter.policy)
    t0 = time.perf_counter()
    planner.plan(adapter.agent(state))
    dt = time.perf_counter() - t0
    return {"time_s": dt, "sims": planner.last_num_sims, "steps": adapter.steps}
