"""The declared protocols: every model the planner searches and every sampler meet them."""

from __future__ import annotations

from ctaf.planning.belief import FrontierPrior, restricted_model
from ctaf.planning.joint_actions import JointActionSampler
from ctaf.planning.options import GoalSampler, OptionModel
from ctaf.planning.protocols import GenerativeModel, ModelWrapper, Sampler


def test_models_and_wrappers_are_generative_models(urban_model):
    view = restricted_model(urban_model, 1)
    options = OptionModel(view, 0.9, 0.5)
    prior = FrontierPrior(options, 1.0)
    for model in (urban_model, view, options, prior):
        assert isinstance(model, GenerativeModel)
    for wrapper, inner in ((options, view), (prior, options)):
        assert isinstance(wrapper, ModelWrapper) and wrapper.unwrapped is inner
        assert wrapper.rules is inner.rules and wrapper.n_robots == inner.n_robots


def test_both_samplers_are_samplers():
    assert isinstance(JointActionSampler(), Sampler) and isinstance(GoalSampler(), Sampler)


def test_a_restricted_view_has_its_own_map_memos(urban_model):
    truth = urban_model.rules.map
    base = urban_model.rules.base
    view = restricted_model(urban_model, 1 << base).rules.map
    k = next(j for j, _ in truth.adjacency[base])  # a frontier sector of the view
    both = 1 << base | 1 << k
    truth_known = truth.known_mask(both)  # memoized by the truth map first
    own = both | view.neighbor_mask[base] | view.neighbor_mask[k]
    assert view.known_mask(both) == own != truth_known


def test_memo_computes_once_per_key_keeps_none_and_forgets_past_its_limit():
    from ctaf.memo import Memo
    calls = []
    memo = Memo(limit=2)

    def compute(x):
        calls.append(x)
        return None if x == "none" else x * 2

    assert memo.get(("a",), compute, 3) == 6 and memo.get(("a",), compute, 99) == 6
    assert memo.get("n", compute, "none") is None and memo.get("n", compute, "none") is None
    assert calls == [3, "none"]  # a None result is kept too
    memo.get("c", compute, 1)  # past the limit: forgotten all at once, then stored
    assert len(memo) == 1 and calls == [3, "none", 1]


def test_memo_without_a_limit_never_forgets():
    from ctaf.memo import Memo
    memo = Memo(limit=None)
    for k in range(1000):
        memo.get(k, int, k)
    assert len(memo) == 1000 and memo.get(0, lambda: "recomputed") == 0


def test_rules_memos_are_memo_helpers_and_views_start_empty(urban_model):
    from ctaf.memo import Memo
    from ctaf.mission.model import MissionModel
    from ctaf.planning.belief import restricted_model
    model = MissionModel(urban_model.scenario, urban_model.rules.capability)  # fresh memos
    rules = model.rules
    state = model.initial_state()
    rules.robot_actions(state, 0)
    assert isinstance(rules._actions, Memo) and len(rules._actions) == 1
    assert isinstance(rules.memo("routes"), Memo) and rules.memo("routes") is rules.memo("routes")
    view = restricted_model(model, state.visited).rules
    assert len(view._actions) == 0 and view.memo("routes") is not rules.memo("routes")
