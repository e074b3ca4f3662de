"""The mission MDP: state, legal actions, step, and the rules it shares with the sim."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from ctaf.mission.actions import (GUIDED, SEARCH_ACTION, STAY_ACTION,
                                  Action, respects_supervisor)
from ctaf.mission.state import FAILED, MOBILE, UNKNOWN
from ctaf.planning.baselines import BASELINES
from ctaf.planning.policy import joint_action


def test_state_is_hashable_and_compact(urban_model):
    s = urban_model.initial_state(np.random.default_rng(0))
    assert hash(s) == hash(urban_model.initial_state(np.random.default_rng(0)))
    assert {s: 1}[s] == 1


def test_legal_joint_actions_respect_supervisor(urban_model):
    s = urban_model.initial_state(np.random.default_rng(0))
    m1 = urban_model.scenario.sector_index("m1")
    both = (Action(GUIDED, m1), Action(GUIDED, m1))
    assert not urban_model.is_legal(s, both)
    assert urban_model.is_legal(s, (Action(GUIDED, m1), SEARCH_ACTION))
    assert not urban_model.is_legal(s, (Action(GUIDED, 5), STAY_ACTION))  # not adjacent


@pytest.mark.parametrize("policy", ["naive", "supervision", "random"])
def test_mdp_invariants_over_random_episodes(urban_model, policy):
    rng = np.random.default_rng(3)
    pol = BASELINES[policy]()
    pol.reset(urban_model, rng)
    for _ in range(150):
        s = urban_model.initial_state(rng)
        total = sum(s.remaining)
        steps = 0
        while not urban_model.is_terminal(s) and steps < 200:
            joint = joint_action(pol, urban_model, urban_model.belief(s), rng)
            assert respects_supervisor(joint, urban_model.capacity)
            s2, reward, info = urban_model.step(s, joint, rng)
            assert reward == s2.reported - s.reported >= 0
            assert all(b >= a for a, b in zip(s.coverage, s2.coverage))  # coverage never drops
            # health is irreversible
            for r0, r1 in zip(s.robots, s2.robots):
                assert not (r1.status & MOBILE and not r0.status & MOBILE)
            s = s2
            steps += 1
        found = s.reported + s.unreported + s.lost
        assert s.reported <= found <= total
        assert s.failures <= urban_model.n_robots


class _CountingGenerator:
    """Counts the draws made from a numpy Generator (the rules use these two)."""

    def __init__(self, rng):
        self.rng, self.calls = rng, 0

    def random(self):
        self.calls += 1
        return self.rng.random()

    def binomial(self, n, q):
        self.calls += 1
        return self.rng.binomial(n, q)


@pytest.mark.parametrize("policy", ["random", "naive"])
def test_rules_record_every_random_draw(urban_model, policy):
    """``Rules.recorded`` records each draw a step makes, and the record decides the step.

    The planner replays transitions from these records, so an unrecorded draw would
    freeze or skew a random outcome: this fails if a draw bypasses the helpers, and
    replaying the recorded raw values must give the very same step.
    """
    from ctaf.planning.transitions import Replay

    model = urban_model
    rules = model.rules
    rng = np.random.default_rng(11)
    pol = BASELINES[policy]()
    pol.reset(model, rng)
    silent = drawing = 0
    for episode in range(60):
        s = model.initial_state(rng)
        if episode % 3 == 0:
            s = model.belief(s)  # hidden artifacts: prior draws on detection
        if episode % 4 == 1:
            s = s._replace(collapsed=1 << int(rng.integers(len(model.scenario.passages))))
        while not model.is_terminal(s):
            joint = joint_action(pol, model, model.belief(s), rng)
            counting = _CountingGenerator(np.random.default_rng(int(rng.integers(2 ** 32))))
            before_state = counting.rng.bit_generator.state
            (s2, r, info), trace = rules.recorded(model.step, s, joint, counting)
            assert len(trace) == counting.calls
            if not trace:
                silent += 1
                assert counting.rng.bit_generator.state == before_state
            else:
                drawing += 1
            unused = np.random.default_rng(episode)  # would give other numbers
            again = model.step(s, joint, Replay([v for _, _, v in trace], unused))
            assert again == (s2, r, info)
            assert unused.bit_generator.state == np.random.default_rng(episode).bit_generator.state
            s = s2
    assert silent > 50 and drawing > 50


def test_traversal_frequency_matches_capability_model(urban_model):
    rules = urban_model.rules
    rng = np.random.default_rng(11)
    m1, m4 = (urban_model.scenario.sector_index(x) for x in ("m1", "m4"))
    e = rules.passage_between[(m1, m4)]
    s0 = urban_model.initial_state(rng)
    s0 = s0._replace(robots=tuple(r._replace(location=m1) for r in s0.robots),
                     visited=s0.visited | 1 << m1)
    n = 4000
    for robot, supervised in [(0, False), (0, True), (1, False)]:
        p = rules.p_cross[robot][e][int(supervised)]
        ok = sum(not rules.cross(s0, robot, m4, e, supervised, rng).robots[robot].status & FAILED
                 for _ in range(n))
        assert stats.binomtest(ok, n, p).pvalue > 1e-3
    assert rules.p_cross[0][e][1] > rules.p_cross[0][e][0]  # supervision is safer
    assert rules.p_cross[0][e][0] > 0.5 > rules.p_cross[1][e][1]  # legged climbs, wheeled not


def test_coverage_two_levels_and_detection(urban_model):
    rules = urban_model.rules
    rng = np.random.default_rng(5)
    s = urban_model.initial_state(rng)
    m1 = urban_model.scenario.sector_index("m1")
    s = s._replace(remaining=tuple(3 if i == m1 else r for i, r in enumerate(s.remaining)))
    e = rules.passage_between[(0, m1)]
    found_pass, found_search = [], []
    for _ in range(2000):
        s1 = rules.cross(s, 0, m1, e, True, rng)
        if s1.robots[0].status & FAILED:
            continue
        assert s1.coverage[m1] == 1
        s2 = rules.search(s1, 0, rng)
        assert s2.coverage[m1] == 2
        found_pass.append(s1.robots[0].unreported)
        found_search.append(s2.robots[0].unreported - s1.robots[0].unreported)
        assert rules.search(s2, 0, rng).robots[0].unreported == s2.robots[0].unreported
    q = rules.perception[0]
    assert np.mean(found_pass) == pytest.approx(3 * rules.pass_detection * q, rel=0.08)
    expected_search = (3 - np.mean(found_pass)) * rules.search_detection * q
    assert np.mean(found_search) == pytest.approx(expected_search, rel=0.08)


def test_no_perception_no_coverage(urban_model):
    rules = urban_model.rules
    s = urban_model.initial_state(np.random.default_rng(0))
    s = rules.fail_perception(s, 0)
    assert rules.search(s, 0, np.random.default_rng(0)).coverage == s.coverage


def test_reports_only_in_comms(urban_model):
    rules = urban_model.rules
    sc = urban_model.scenario
    m5, m6 = sc.sector_index("m5"), sc.sector_index("m6")
    s = urban_model.initial_state(np.random.default_rng(0))
    far = s._replace(robots=(s.robots[0]._replace(location=m6, unreported=2), s.robots[1]))
    assert rules.report(far)[1] == 0
    relayed = far._replace(robots=(far.robots[0], far.robots[1]._replace(location=m5)))
    assert rules.report(relayed)[1] == 2
    dead_relay = relayed._replace(robots=(relayed.robots[0],
                                          relayed.robots[1]._replace(status=FAILED)))
    assert rules.report(dead_relay)[1] == 0


def test_belief_masks_hidden_artifacts(urban_model):
    s = urban_model.initial_state(np.random.default_rng(0))
    b = urban_model.belief(s)
    probabilistic = [i for i, sec in enumerate(urban_model.scenario.sectors)
                     if sec.artifact_probability is not None]
    assert all(b.remaining[i] == UNKNOWN for i in probabilistic)


def test_frontier_seeking_ignores_hazards_supervision_avoids_them(urban_model):
    """Naive wheeled robots attempt the stairs; supervised ones are never sent down."""
    rules = urban_model.rules
    sc = urban_model.scenario
    m1 = sc.sector_index("m1")
    rng = np.random.default_rng(2)
    s = urban_model.initial_state(rng)
    s = s._replace(robots=(s.robots[0], s.robots[1]._replace(location=m1)),
                   visited=s.visited | 1 << m1)
    targets = {rules.frontier_target(s, 1, rng)[0] for _ in range(200)}
    assert sc.sector_index("m4") in targets
    sup = BASELINES["supervision"]()
    sup.reset(urban_model, rng)
    for _ in range(50):
        t = sup.choose_target(urban_model.belief(s), 1, set())
        assert t is not None and t[0] != sc.sector_index("m4")


def test_truth_and_belief_graphs(urban_model):
    """networkx views: the truth holds every passage; the belief only what visits revealed."""
    sc = urban_model.scenario
    mmap = urban_model.rules.map
    truth = mmap.truth_graph()
    assert truth.number_of_nodes() == 7 and truth.number_of_edges() == 6
    assert truth.edges[sc.sector_index("m1"), sc.sector_index("m4")]["hazard"] == "stairs"
    m0, m1 = sc.sector_index("m0"), sc.sector_index("m1")
    start = mmap.belief_graph(visited=1 << m0)
    assert set(start.nodes) == {m0, m1} and start.number_of_edges() == 1
    later = mmap.belief_graph(visited=(1 << m0) | (1 << m1))
    assert set(later.nodes) == {m0, m1} | {sc.sector_index(x) for x in ("m2", "m3", "m4")}
    cut = mmap.belief_graph(visited=(1 << m0) | (1 << m1),
                            collapsed=1 << urban_model.rules.passage_between[(m1, sc.sector_index("m4"))])
    assert not cut.has_edge(m1, sc.sector_index("m4"))


def test_known_routes_follow_visited_sectors(urban_model):
    """route_toward: a shortest route over known passages through visited sectors only."""
    import networkx as nx
    rules = urban_model.rules
    sc = urban_model.scenario
    m0, m1, m2, m4, m5, m6 = (sc.sector_index(x) for x in ("m0", "m1", "m2", "m4", "m5", "m6"))
    every = (1 << rules.n_sectors) - 1
    route = rules.map.route_toward(m6, 1 << m0, every, 0)
    assert [v for v, _ in route] == nx.shortest_path(rules.map.truth_graph(), m6, m0)[1:]
    assert [e for _, e in route] == [rules.passage_between[p] for p in
                                     ((m6, m5), (m5, m4), (m4, m1), (m1, m0))]
    assert rules.map.first_step_toward(m6, 1 << m0, every, 0) == route[0]
    # m4 unvisited: no way through it; the goal itself need not be visited
    assert rules.map.route_toward(m6, 1 << m0, every & ~(1 << m4), 0) is None
    assert rules.map.route_toward(m1, 1 << m2, 1 << m0 | 1 << m1, 0) == \
        [(m2, rules.passage_between[(m1, m2)])]
    assert rules.map.route_toward(m0, 1 << m0, every, 0) is None  # already there


@pytest.mark.parametrize("margin", [0.0, 1.5])
def test_a_carrier_heads_for_radio_range_when_time_runs_short(tmp_path, prior_model, margin):
    """Homing: frontier-seeking turns back once the time left is margin x the way home."""
    from conftest import MINIMAL, SECTOR_D, write_toml
    from ctaf.mission.model import MissionModel
    from ctaf.planning.value import cargo_credit
    from ctaf.world.scenario import load_scenario
    text = MINIMAL.replace("time_limit_s = 2000.0",
                           f"time_limit_s = 2000.0\nhoming_margin = {margin}") \
        + "[supervisor]\ncommand_time_s = 60.0\n" + SECTOR_D
    model = MissionModel(load_scenario(write_toml(tmp_path, text)), prior_model)
    rules = model.rules
    a, b, c, d = range(4)
    base_mask = rules.comms.tables(0)[1]
    assert base_mask >> b & 1 and not base_mask >> c & 1  # b in radio range, c out
    s = model.initial_state(np.random.default_rng(0))
    s = s._replace(robots=(s.robots[0]._replace(location=c, unreported=1),),
                   visited=1 << a | 1 << b | 1 << c)
    to_d, to_b = (d, rules.passage_between[(c, d)]), (b, rules.passage_between[(c, b)])
    travel = rules.travel_time[0][to_b[1]]
    assert rules.way_home(s, 0) == ([to_b], pytest.approx(travel))
    early = s._replace(time_s=rules.time_limit - margin * travel - 1.0)
    late = s._replace(time_s=rules.time_limit - margin * travel + 1.0)
    assert rules.frontier_moves(early, 0) == [to_d]
    assert rules.frontier_moves(late, 0) == ([to_b] if margin else [to_d])
    empty = late._replace(robots=(late.robots[0]._replace(unreported=0),))
    assert rules.frontier_moves(empty, 0) == [to_d]  # nothing to bring home
    # the planner's leaf credits cargo by the same way back (homing's travel, else one
    # guided hop: travel plus the supervisor's command): in full outside homing's
    # window, falling linearly to 0 inside it, 0 once the way back ends too late
    def credit(left):
        return cargo_credit(model, s._replace(time_s=rules.time_limit - left))[0]
    assert credit(travel - 1.0) == 0.0
    if margin:
        assert credit(margin * travel + 1.0) == 1.0
        assert credit(1.25 * travel) == pytest.approx(0.5)
        assert 0.0 < credit(travel + 1.0) < credit(travel + 2.0) < 1.0
    else:
        assert credit(travel + 1.0) == 0.0  # the guided hop's command does not fit
        assert credit(travel + 61.0) == 1.0
