"""Real-physics checks of the proxies (few trials each; marked slow)."""

from __future__ import annotations

import pytest

from ctaf.physics.registry import ProxyUnavailable, proxy_class
from ctaf.physics.trial import OUTCOMES, run_trial
from ctaf.terrain import levels

STAIRS = {"run_m": 0.30, "steps": 6}
SHAFT = {"height_m": 4.0, "roughness_m": 0.02}
RUBBLE = {"density": 0.3}


def _rate(proxy, hazard, params, n, seed=1):
    outcomes = [run_trial(proxy, hazard, params, seed, i)["outcome"] for i in range(n)]
    assert all(o in OUTCOMES for o in outcomes)
    return sum(o == "success" for o in outcomes) / n, outcomes


def _need_legged():
    try:
        proxy_class("legged")
    except ProxyUnavailable as exc:
        pytest.skip(str(exc))


@pytest.mark.slow
def test_trial_is_deterministic():
    a = run_trial("flying", "shaft", {**SHAFT, "width_m": 0.55}, 3, 2)
    b = run_trial("flying", "shaft", {**SHAFT, "width_m": 0.55}, 3, 2)
    assert a == b
    c = run_trial("flying", "shaft", {**SHAFT, "width_m": 0.55}, 3, 3)
    assert c["randomized"] != a["randomized"]


@pytest.mark.slow
def test_wheeled_success_falls_with_rise_and_fails_reference_stairs():
    low, _ = _rate("wheeled", "stairs", {**STAIRS, "rise_m": 0.05}, 5)
    mid, _ = _rate("wheeled", "stairs", {**STAIRS, "rise_m": 0.10}, 5)
    ref, outcomes = _rate("wheeled", "stairs", {**STAIRS, "rise_m": 0.15}, 6)
    assert low >= 0.8 and mid >= 0.6
    assert ref <= 0.2 and low > ref
    assert all(o != "timeout" for o in outcomes)  # it fails for a physical reason


@pytest.mark.slow
def test_legged_climbs_reference_stairs():
    _need_legged()
    ref, outcomes = _rate("legged", "stairs", {**STAIRS, "rise_m": 0.15}, 5)
    assert ref >= 0.6, outcomes


@pytest.mark.slow
@pytest.mark.parametrize("proxy", ["wheeled", "legged"])
def test_no_ground_proxy_gets_through_a_shaft(proxy):
    if proxy == "legged":
        _need_legged()
    p, outcomes = _rate(proxy, "shaft", {**SHAFT, "width_m": 1.5}, 3)
    assert p == 0.0, outcomes


@pytest.mark.slow
def test_flyer_success_falls_as_shaft_narrows_to_span():
    wide, _ = _rate("flying", "shaft", {**SHAFT, "width_m": 1.5}, 6)
    narrow, _ = _rate("flying", "shaft", {**SHAFT, "width_m": 0.45}, 6)
    tight, outcomes = _rate("flying", "shaft", {**SHAFT, "width_m": 0.30}, 4)
    assert wide >= 0.8 and wide > narrow >= tight
    assert tight == 0.0 and "collision" in outcomes


@pytest.mark.slow
def test_thrust_to_weight_below_one_cannot_climb():
    r = run_trial("flying", "shaft", {**SHAFT, "width_m": 1.5}, 1, 0,
                  capability={"thrust_to_weight": 0.9})
    assert r["outcome"] != "success" and r["final_xyz"][2] < 0.5


@pytest.mark.slow
def test_rubble_stops_wheeled_but_not_the_flyer():
    high = {**RUBBLE, "height_m": 0.30}
    wheeled, _ = _rate("wheeled", "rubble", high, 4)
    flyer, _ = _rate("flying", "rubble", high, 4)
    low_wheeled, _ = _rate("wheeled", "rubble", {**RUBBLE, "height_m": 0.05}, 3)
    assert wheeled <= 0.25 and low_wheeled >= 2 / 3
    assert flyer >= 0.75


@pytest.mark.slow
def test_rubble_hurts_wheeled_more_than_legged():
    # Same trial seeds (same debris) for both; docs/legged-gait.md has the 40-trial
    # comparison per level.
    _need_legged()
    legged, outcomes = _rate("legged", "rubble", {**RUBBLE, "height_m": 0.2375}, 4)
    wheeled_mid, _ = _rate("wheeled", "rubble", {**RUBBLE, "height_m": 0.2375}, 4)
    assert legged > wheeled_mid, outcomes


def test_levels_cover_reference_stairs():
    assert any(lv["rise_m"] == 0.15 and lv["run_m"] == 0.30 and lv["steps"] == 6
               for lv in levels("stairs", 5))


@pytest.mark.slow
def test_recording_writes_gif_and_does_not_change_the_trial(tmp_path):
    from PIL import Image

    params = {"width_m": 1.5, "height_m": 1.2}
    plain = run_trial("flying", "passage", params, 4, 0)
    recorded = run_trial("flying", "passage", params, 4, 0, record=tmp_path / "f.gif")
    assert recorded == plain
    im = Image.open(tmp_path / "f.gif")
    assert im.n_frames > 5 and im.size == (240, 180)


def test_applied_wrench_holds_over_the_substeps_of_one_call():
    """The flyer holds its wrench over ``substeps`` physics steps of one stepSimulation:
    pybullet must keep an applied force/torque across the internal substeps (and clear
    it after the call)."""
    from ctaf.physics.pb import p

    def run(sub, calls, every_call):
        c = p.connect(p.DIRECT)
        try:
            p.setGravity(0, 0, 0, physicsClientId=c)
            p.setTimeStep(1 / 240, physicsClientId=c)
            if sub > 1:
                p.setPhysicsEngineParameter(fixedTimeStep=sub / 240, numSubSteps=sub,
                                            physicsClientId=c)
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.1] * 3, physicsClientId=c)
            b = p.createMultiBody(1.0, col, -1, [0, 0, 5], physicsClientId=c)
            p.changeDynamics(b, -1, linearDamping=0, angularDamping=0, physicsClientId=c)
            for k in range(calls):
                if every_call or k == 0:
                    p.applyExternalForce(b, -1, [1.0, 0, 0], [0, 0, 0], p.WORLD_FRAME,
                                         physicsClientId=c)
                    p.applyExternalTorque(b, -1, [0, 0, 0.01], p.WORLD_FRAME,
                                          physicsClientId=c)
                p.stepSimulation(physicsClientId=c)
            v, w = p.getBaseVelocity(b, physicsClientId=c)
            return v[0], w[2]
        finally:
            p.disconnect(c)

    single = run(1, 4, True)                      # 4 steps, wrench applied before each
    assert single[0] == pytest.approx(4 / 240)    # F = 1 N on 1 kg for 4/240 s
    assert run(4, 1, True) == pytest.approx(single)   # held over all 4 substeps
    assert run(4, 2, False) == pytest.approx(single)  # and cleared after the call
