"""The legged proxy: leg IK and stair foothold rules (fast), real-physics trials (slow)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ctaf.physics.legged import LeggedProxy, TerrainModel, leg_ik
from ctaf.physics.pb import p, pybullet_data
from ctaf.physics.proxy import Course
from ctaf.physics.trial import run_trial

STAIRS = {"run_m": 0.30, "steps": 6}


def _stairs_course(edges, treads):
    return Course("stairs", {}, (0.0, 0.0, 0.0), (9.0, -1.0, 0.0), (10.0, 1.0, 2.0),
                  {"edges_x": edges, "tread_z": treads})


def test_leg_ik_matches_urdf_forward_kinematics():
    client = p.connect(p.DIRECT)
    try:
        robot = p.loadURDF(pybullet_data.getDataPath() + "/aliengo/aliengo.urdf", [0, 0, 1],
                           useFixedBase=True, physicsClientId=client)
        rng = np.random.default_rng(0)
        legs = {"FR": (1, 4, (0.2399, -0.051)), "RL": (13, 16, (-0.2399, 0.051))}
        for name, (first, toe, hip) in legs.items():
            side = 1.0 if name[1] == "L" else -1.0
            for _ in range(5):
                target = np.array([rng.uniform(-0.15, 0.15),
                                   side * 0.083 + rng.uniform(-0.05, 0.05),
                                   rng.uniform(-0.42, -0.2)])
                for k, q in enumerate(leg_ik(target, side, 0.083, 0.25)):
                    p.resetJointState(robot, first + k, q, physicsClientId=client)
                toe_xyz = np.array(p.getLinkState(robot, toe, physicsClientId=client)[0])
                np.testing.assert_allclose(toe_xyz - np.array([*hip, 1.0]), target, atol=1e-4)
    finally:
        p.disconnect(client)


def test_stair_footholds_keep_off_riser_edges():
    terrain = TerrainModel(_stairs_course([1.0, 1.3, 1.6], [0.15, 0.30, 0.45]))
    assert terrain.height(0.5) == 0.0 and terrain.height(1.1) == 0.15
    assert terrain.height(5.0) == 0.45
    for x in np.linspace(0.5, 2.0, 61):
        safe = terrain.safe_x(float(x), 0.08)
        assert np.min(np.abs(terrain.edges - safe)) >= 0.08 - 1e-9
    # A step never crosses two risers: the foothold is pulled back onto the next tread.
    assert terrain.limit_rise(0.9, 1.45, 0.08) == pytest.approx(1.3 - 0.08)
    assert terrain.limit_rise(0.9, 1.2, 0.08) == 1.2


def _reference_foothold(proxy, nominal, h):
    """The foothold rule scored one candidate at a time (the picker scores all at once)."""
    offsets, _, ring, back, near = proxy._foothold_pattern
    low = float(np.nanmin(h)) if np.any(~np.isnan(h)) else 0.0
    kc = 0.01 * proxy.scale
    best, best_score = nominal, math.inf
    for o, row, o_near in zip(offsets, h.tolist(), near.tolist()):
        if any(math.isnan(v) for v in row):
            continue
        foot = row[0]
        calf = sum(max(0.0, hb - (foot + 0.8 * d - kc)) for hb, d in zip(row[len(ring):], back))
        score = ((max(row[:len(ring)]) - min(row[:len(ring)]))
                 + proxy.FOOT_LOW_WEIGHT * (foot - low) + o_near + proxy.CALF_WEIGHT * calf)
        if score < best_score:
            best, best_score = nominal + np.array(o), score
    return best


@pytest.mark.parametrize("case", range(6))
def test_rubble_foothold_is_the_best_scored_candidate(case):
    rng = np.random.default_rng(case)
    proxy = LeggedProxy()
    proxy.scale, proxy.yaw_des, proxy._foothold_pattern = 1.0, float(rng.uniform(-1, 1)), None
    scans = []

    def scan(pts, z_ref):
        h = np.round(rng.uniform(0.0, 0.2, len(pts)), 2)
        if case % 2:  # flat ground with nominal blocked: symmetric candidates tie
            h[:] = 0.0
            h[:16] = np.nan
        h[rng.random(len(pts)) < (0.03 if case < 5 else 1.0)] = np.nan  # rays on the robot
        scans.append(h)
        return h

    proxy._scan = scan
    nominal = rng.uniform(-1.0, 1.0, 2)
    got = proxy._pick_foothold(nominal, 0.0)
    want = _reference_foothold(proxy, nominal, scans[0].reshape(35, -1))
    assert np.array_equal(got, want)
    if case == 5:  # every candidate hit the robot: stay at nominal
        assert np.array_equal(got, nominal)


def test_capability_parameters_are_explicit():
    cap = LeggedProxy().capability
    for key in ("leg_length_m", "step_height_m", "body_mass_kg", "speed_mps"):
        assert cap[key] > 0
    assert LeggedProxy.name == "legged"
    assert LeggedProxy({"step_height_m": 0.3}).capability["step_height_m"] == 0.3


def _rate(params, n, seed=1):
    outcomes = [run_trial("legged", "stairs", params, seed, i)["outcome"] for i in range(n)]
    return sum(o == "success" for o in outcomes) / n, outcomes


@pytest.mark.slow
def test_legged_climbs_the_reference_staircase_in_most_trials():
    rate, outcomes = _rate({**STAIRS, "rise_m": 0.15}, 6)
    assert rate >= 0.8, outcomes


@pytest.mark.slow
def test_legged_fails_on_a_very_high_rise():
    rate, outcomes = _rate({**STAIRS, "rise_m": 0.27}, 3)
    assert rate <= 1 / 3, outcomes
    assert "timeout" not in outcomes  # it fails physically, not by running out of time


@pytest.mark.slow
def test_legged_trial_is_deterministic():
    a = run_trial("legged", "stairs", {**STAIRS, "rise_m": 0.15}, 7, 0)
    b = run_trial("legged", "stairs", {**STAIRS, "rise_m": 0.15}, 7, 0)
    assert a == b
    c = run_trial("legged", "stairs", {**STAIRS, "rise_m": 0.15}, 7, 1)
    assert c["randomized"] != a["randomized"]
    assert math.isfinite(a["sim_time_s"])
