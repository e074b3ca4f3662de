"""Fuzzing with hypothesis: bad scenarios fail cleanly; random play never breaks the rules."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ctaf.errors import InputError
from ctaf.mission.actions import GUIDED, Action, respects_supervisor
from ctaf.world.scenario import parse_scenario
from ctaf.validation import tomllib

from conftest import MINIMAL

BASE = tomllib.loads(MINIMAL)
values = st.one_of(st.none(), st.booleans(), st.integers(-5, 5), st.floats(allow_nan=True),
                   st.text(max_size=4), st.lists(st.integers(-2, 2), max_size=4))


def _paths(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list) and node and isinstance(node[0], dict):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))
    yield prefix


PATHS = [p for p in _paths(BASE) if p]


def _mutate(data, path, value):
    import copy
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is None:
        node.pop(path[-1])
    else:
        node[path[-1]] = value
    return data


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(PATHS), values), min_size=1, max_size=3))
def test_mutated_scenarios_load_or_fail_with_one_clear_error(mutations):
    data = BASE
    for path, value in mutations:
        try:
            data = _mutate(data, path, value)
        except (KeyError, IndexError, TypeError, AttributeError):
            continue
    try:
        parse_scenario(data, "fuzz.toml")
    except InputError as err:
        assert str(err).startswith("fuzz.toml: ") and "\n" not in str(err)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 3))
def test_random_joint_actions_keep_supervisor_and_health_rules(urban_model_factory, seed, cap):
    model = urban_model_factory(cap)
    rng = np.random.default_rng(seed)
    state = model.initial_state(rng)
    for _ in range(30):
        if model.is_terminal(state):
            break
        busy = model.rules.busy_actions(state)
        joint = []
        guided = sum(1 for a in busy.values() if a.kind == GUIDED)
        for i in range(model.n_robots):
            options = model.robot_actions(state, i)
            a = options[int(rng.integers(len(options)))]
            if a.kind == GUIDED and i not in busy:
                guided += 1
                if guided > model.capacity:
                    a = Action(3)
            joint.append(a)
        joint = tuple(joint)
        assert respects_supervisor(joint, model.capacity) and model.is_legal(state, joint)
        nxt, reward, _ = model.step(state, joint, rng)
        assert nxt.time_s > state.time_s and reward >= 0
        assert nxt.failures >= state.failures
        # the supervisor is never shared beyond its capacity by tasks in progress
        assert sum(1 for t in nxt.tasks if t is not None and t.kind == GUIDED) <= model.capacity
        state = nxt
